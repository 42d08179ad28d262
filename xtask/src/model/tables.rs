//! The model README's tables for the finger mechanics: the extensor mechanism's moment arms
//! against the literature, the force-sharing models compared, the passive joint moments and
//! how much of them the model's own muscles make, the FDP recalibration and hand42's
//! lumbricals. Every model number is computed here from the built models.

use std::fmt::Write as _;

use manus_anatomy::Model;
use manus_kinematics::{kinematics_at, KinematicsData};

use crate::model::assembled::Assembled;
use crate::model::hood::{Fractions, HOOD_ARMS, LONG_EXTENSOR, LUMBRICAL};
use crate::model::posture::neutral;

type Result<T> = std::result::Result<T, String>;

/// A published moment arm [mm, + flexion]: (source, muscle in the model, finger, joint, mean,
/// SD if given).
type Target = (
    &'static str,
    &'static str,
    u8,
    &'static str,
    f64,
    Option<f64>,
);

/// ../shared/data/finger_mechanics/moment_arms_index_an1983.csv and moment_arms_lee2015.csv
/// (An et al. 1983 table 3, mean over the range, tag S; Lee et al. 2008b table 4, mean of 9
/// postures, tag S). An's UI of the index is PI1, its LU is LU1 (hand42).
const TARGETS: [Target; 16] = [
    ("An 1983", "EDC", 2, "PIP", -2.8, Some(1.1)),
    ("An 1983", "EDC", 2, "DIP", -2.2, Some(0.4)),
    ("An 1983", "EIP", 2, "PIP", -2.6, Some(1.1)),
    ("An 1983", "EIP", 2, "DIP", -1.9, Some(0.5)),
    ("An 1983", "PI1", 2, "PIP", -2.6, Some(0.8)),
    ("An 1983", "PI1", 2, "DIP", -1.6, Some(0.5)),
    ("An 1983", "LU1", 2, "PIP", -1.8, Some(1.3)),
    ("An 1983", "LU1", 2, "DIP", -0.7, Some(0.6)),
    ("An 1983", "LU1", 2, "MCP", 9.3, Some(2.1)),
    ("An 1983", "LU1", 2, "MCP abduction", 4.8, Some(1.6)),
    ("Lee 2008b", "EDC", 2, "PIP", -3.10, Some(1.18)),
    ("Lee 2008b", "EDC", 2, "DIP", -2.26, Some(1.08)),
    ("Lee 2008b", "EIP", 2, "PIP", -3.42, None),
    ("Lee 2008b", "EIP", 2, "DIP", -2.41, None),
    ("Lee 2008b", "PI1", 2, "PIP", -0.13, None),
    ("Lee 2008b", "PI1", 2, "DIP", -0.90, None),
];

pub(crate) fn dof(finger: u8, joint: &str) -> String {
    match joint {
        "PIP" => format!("pm{finger}_flexion"),
        "DIP" => format!("md{finger}_flexion"),
        "MCP" => format!("mcp{finger}_flexion"),
        _ => format!("mcp{finger}_abduction"),
    }
}

/// The branches of `muscle` that carry force into finger `finger`: for EDC those named
/// `finger N ...`, for every other muscle all of its branches.
fn finger_branches(model: &Model, muscle: &str, finger: u8) -> Option<Vec<usize>> {
    let m = model.muscle_id(muscle)?;
    Some(
        model
            .muscle_branches(m)
            .map(|k| k.index())
            .filter(|&k| {
                muscle != "EDC"
                    || model.branch_slip()[k]
                        .as_deref()
                        .is_some_and(|s| s.starts_with(&format!("finger {finger} ")))
            })
            .collect(),
    )
}

/// The moment arm at DoF `j` per unit of the force the `branches` carry (share-weighted), by
/// central differences of their lengths [m], at posture `q`.
fn branches_arm(model: &Model, branches: &[usize], j: usize, q: &[f64]) -> Option<f64> {
    let mut data = KinematicsData::new(model);
    let h = 1e-6;
    let mut length = |dq: f64| {
        let mut q = q.to_vec();
        q[j] += dq;
        kinematics_at(model, &mut data, &q).ok()?;
        Some(
            branches
                .iter()
                .map(|&k| model.branch_share()[k] * data.branch_length()[k])
                .sum::<f64>(),
        )
    };
    let share: f64 = branches.iter().map(|&k| model.branch_share()[k]).sum();
    let (a, b) = (length(h)?, length(-h)?);
    Some(-(a - b) / (2.0 * h) / share)
}

/// A muscle's moment arm at DoF `j` per unit of the force that goes to finger `finger`, at
/// posture `q` [m].
fn finger_arm(model: &Model, muscle: &str, finger: u8, j: usize, q: &[f64]) -> Option<f64> {
    branches_arm(model, &finger_branches(model, muscle, finger)?, j, q)
}

/// The `branches`' arm at DoF `j` at neutral, and its mean over 9 evenly spaced angles of the
/// DoF's range (others neutral) [m]; the range ends are kept 1e-4 rad inside, where the
/// differences would be one-sided.
fn neutral_and_mean(model: &Model, branches: &[usize], j: usize) -> Option<(f64, f64)> {
    let q0 = neutral(model);
    let at0 = branches_arm(model, branches, j, &q0)?;
    let [lo, hi] = model.joint_range()[j];
    let (lo, hi) = (lo + 1e-4, hi - 1e-4);
    let mut sum = 0.0;
    for k in 0..9 {
        let mut q = q0.clone();
        q[j] = lo + (hi - lo) * k as f64 / 8.0;
        sum += branches_arm(model, branches, j, &q)?;
    }
    Some((at0, sum / 9.0))
}

/// [`neutral_and_mean`] of a muscle's force into finger `finger`.
fn arm_neutral_and_mean(model: &Model, muscle: &str, finger: u8, j: usize) -> Option<(f64, f64)> {
    neutral_and_mean(model, &finger_branches(model, muscle, finger)?, j)
}

/// Effective (PIP, DIP) arms of a tendon with fractions `f` over branches of the given arms.
fn effective(f: Fractions, cs: f64, lb: f64, te: f64) -> (f64, f64) {
    (
        f.central * cs + (f.radial + f.ulnar) * lb,
        (f.radial + f.ulnar) * te,
    )
}

/// The markdown table of every [`TARGETS`] entry against the model's arm at neutral and over
/// the range (LU1 from `h42`, the rest from `h38`), and how many of the targets with an SD are
/// met at both.
pub(crate) fn targets_table(h38: &Model, h42: &Model) -> Result<(String, usize, usize)> {
    let mut w = String::new();
    let _ = writeln!(w, "| muscle | finger | joint | published [mm] | source | model at neutral [mm] | model mean [mm] | within SD |");
    let _ = writeln!(w, "|---|---|---|---|---|---|---|---|");
    let (mut within, mut with_sd) = (0, 0);
    for &(source, muscle, n, joint, mean, sd) in &TARGETS {
        let m = if muscle.starts_with("LU") { h42 } else { h38 };
        let j = m.joint_id(&dof(n, joint)).ok_or("no DoF")?.index();
        let (at0, avg) =
            arm_neutral_and_mean(m, muscle, n, j).ok_or(format!("{muscle} at {joint}"))?;
        let ok = sd.map(|sd| (at0 * 1e3 - mean).abs() <= sd && (avg * 1e3 - mean).abs() <= sd);
        if let Some(ok) = ok {
            with_sd += 1;
            within += usize::from(ok);
        }
        let _ = writeln!(
            w,
            "| {muscle} | {n} | {joint} | {mean:.2}{} | {source} | {:.2} | {:.2} | {} |",
            sd.map_or(String::new(), |v| format!(" ({v:.1})")),
            at0 * 1e3,
            avg * 1e3,
            match ok {
                Some(true) => "yes",
                Some(false) => "no",
                None => "(no SD)",
            }
        );
    }
    Ok((w, within, with_sd))
}

pub fn readme_tables(h38: &Assembled, h42: &Assembled) -> Result<String> {
    let mut s = String::new();
    let w = &mut s;

    // --- Extensor mechanism ----------------------------------------------------------------
    let _ = writeln!(w, "\n### Extensor mechanism: branch moment arms\n");
    let _ = writeln!(w, "Each branch crosses its joint over a dorsal wrap cylinder centred on the joint axis whose radius is the published branch arm (xtask/src/model/hood.rs). The model column is the branch's moment arm computed by manus (central differences of the branch length) at neutral and as the mean over the joint's range.\n");
    let _ = writeln!(w, "| finger | branch | joint | target [mm] | source | hand38 at neutral [mm] | hand38 mean over range [mm] |");
    let _ = writeln!(w, "|---|---|---|---|---|---|---|");
    let model = &h38.model;
    for &(n, cs, lb, te, source) in &HOOD_ARMS {
        for (branch, joint, target, slip) in [
            ("central slip", "PIP", cs, "central slip"),
            ("lateral band", "PIP", lb, "radial band"),
            ("terminal tendon", "DIP", te, "radial band"),
        ] {
            // EIP and EDM have one finger; the branch of EDC for this finger.
            let m = model.muscle_id("EDC").ok_or("no EDC")?;
            let k = model
                .muscle_branches(m)
                .map(|k| k.index())
                .find(|&k| model.branch_slip()[k].as_deref() == Some(&format!("finger {n} {slip}")))
                .ok_or(format!("EDC has no finger {n} {slip}"))?;
            let j = model.joint_id(&dof(n, joint)).ok_or("no DoF")?.index();
            let (at0, mean) =
                neutral_and_mean(model, &[k], j).ok_or(format!("finger {n} {slip} arm"))?;
            let _ = writeln!(
                w,
                "| {n} | {branch} | {joint} | -{:.1} | {source} | {:.2} | {:.2} |",
                target * 1e3,
                at0 * 1e3,
                mean * 1e3
            );
        }
    }

    let _ = writeln!(
        w,
        "\n### Extensor mechanism: muscle moment arms against the literature\n"
    );
    let _ = writeln!(w, "The muscle's moment arm per unit of its force into the finger (EDC: that finger's branches), by central differences, at neutral and as the mean over the joint's range (9 angles), beside the published mean (SD). An 1983 reports the mean over the range of motion; Lee 2008b the mean of 9 postures. LU1 is hand42's.\n");
    let (table, _, _) = targets_table(&h38.model, &h42.model)?;
    w.push_str(&table);
    let _ = writeln!(
        w,
        "\nThe other hood muscles (no published target for these fingers):\n"
    );
    let _ = writeln!(
        w,
        "| muscle | finger | PIP at neutral [mm] | DIP at neutral [mm] |"
    );
    let _ = writeln!(w, "|---|---|---|---|");
    for (muscle, fingers) in [
        ("EDC", &[3u8, 4, 5][..]),
        ("EDM", &[5][..]),
        ("DI2", &[3][..]),
        ("DI3", &[3][..]),
        ("DI4", &[4][..]),
        ("PI2", &[4][..]),
        ("PI3", &[5][..]),
    ] {
        for &n in fingers {
            let q0 = neutral(model);
            let pip = model.joint_id(&dof(n, "PIP")).ok_or("no PIP")?.index();
            let dip = model.joint_id(&dof(n, "DIP")).ok_or("no DIP")?.index();
            let p = finger_arm(model, muscle, n, pip, &q0).ok_or("arm")?;
            let d = finger_arm(model, muscle, n, dip, &q0).ok_or("arm")?;
            let _ = writeln!(w, "| {muscle} | {n} | {:.2} | {:.2} |", p * 1e3, d * 1e3);
        }
    }

    // --- Force-sharing models ---------------------------------------------------------------
    let _ = writeln!(
        w,
        "\n### Why the fit to An 1983 shares the long extensors' force\n"
    );
    let _ = writeln!(w, "The index EDC's effective PIP and DIP arms that each constant-coefficient model of ../shared/data/finger_mechanics/extensor_distribution.csv gives with the index branch arms above (central slip 3.6, lateral bands 2.6, terminal tendon 3.1 mm), against An 1983 (PIP -2.8 (1.1), DIP -2.2 (0.4) mm). Only the fit to An 1983 reaches the DIP.\n");
    let _ = writeln!(
        w,
        "| model | central : bands : bone | PIP [mm] | DIP [mm] |"
    );
    let _ = writeln!(w, "|---|---|---|---|");
    let (cs, lb, te) = (
        HOOD_ARMS[0].1 * 1e3,
        HOOD_ARMS[0].2 * 1e3,
        HOOD_ARMS[0].3 * 1e3,
    );
    for (name, f) in [
        (
            "Chao & An 1978 (Brook 1995)",
            Fractions {
                central: 1.0 / 6.0,
                radial: 1.0 / 6.0,
                ulnar: 1.0 / 6.0,
                bone: 0.5,
            },
        ),
        (
            "Lee et al. 2008a (r 0.63, c 0.39)",
            Fractions {
                central: 0.1443,
                radial: 0.1229,
                ulnar: 0.1229,
                bone: 0.61,
            },
        ),
        (
            "Synek & Pahr 2016",
            Fractions {
                central: 0.6,
                radial: 0.2,
                ulnar: 0.2,
                bone: 0.0,
            },
        ),
        ("fit to An 1983 (used)", LONG_EXTENSOR),
    ] {
        let (p, d) = effective(f, cs, lb, te);
        let _ = writeln!(
            w,
            "| {name} | {:.3} : {:.3} : {:.3} | {:.2} | {:.2} |",
            f.central,
            f.radial + f.ulnar,
            f.bone,
            -p,
            -d
        );
    }
    let (p, d) = effective(LUMBRICAL, cs, lb, te);
    let _ = writeln!(w, "\nThe lumbrical's fractions (hand42) give PIP {:.2} and DIP {:.2} mm with the same arms (An 1983: -1.8 (1.3) and -0.7 (0.6)).", -p, -d);

    // --- Passive moments --------------------------------------------------------------------
    let _ = writeln!(w, "\n### Passive joint moments\n");
    let _ = writeln!(w, "Each finger joint's passive moment (N m, + flexion) at the angles shown, as the model evaluates it (xtask/src/model/passive.rs has the sources; Kamper's cubic is continued beyond its -10 to 60 deg range along its tangent, held flat where the tangent rises).\n");
    let _ = writeln!(w, "| joint | element | -10 deg | 0 | 30 | 60 | 90 |");
    let _ = writeln!(w, "|---|---|---|---|---|---|---|");
    for joint in [
        "mcp2_flexion",
        "pm2_flexion",
        "md2_flexion",
        "pm3_flexion",
        "md3_flexion",
    ] {
        let j = model.joint_id(joint).ok_or("no joint")?.index();
        let Some(p) = &model.joint_passive()[j] else {
            continue;
        };
        let v = |deg: f64| crate::model::passive::sweep_moment(model, j, deg);
        let bands: Vec<&str> = model
            .passive_bands()
            .iter()
            .filter(|b| b.joints.iter().any(|&(k, _)| k == j))
            .map(|b| b.name.as_str())
            .collect();
        let band = if bands.is_empty() {
            String::new()
        } else {
            format!(" + band {}", bands.join(", "))
        };
        let kind = match &p.elastic {
            manus_anatomy::PassiveElastic::Polynomial { .. } => "cubic (Kamper 2002)",
            manus_anatomy::PassiveElastic::DoubleExponential { .. } => {
                "double exponential (Knutson 2000)"
            }
            manus_anatomy::PassiveElastic::Linear { .. } => "linear",
            manus_anatomy::PassiveElastic::Expression { .. } => "expression",
        };
        let _ = writeln!(
            w,
            "| {joint} | {kind}{band}, B = {:.4} N m s/rad | {:+.4} | {:+.4} | {:+.4} | {:+.4} | {:+.4} |",
            p.damping,
            v(-10.0),
            v(0.0),
            v(30.0),
            v(60.0),
            v(90.0)
        );
    }
    // Digits 3-5 scaled from the index; the MCP's ab/adduction element.
    let _ = writeln!(w, "\nEach finger's curves are the index's scaled by the cube of its proximal + middle phalanx length over the index's (xtask/src/model/passive.rs, `size_scale`: geometric similarity, an assumption), and each MCP's ab/adduction element is linear about 0 deg (an assumption: the stiffness of Kamper's MCP flexion curve where it crosses zero, scaled the same way):\n");
    let _ = writeln!(w, "| finger | scale | PIP moment at 30 deg [N m] | MCP ab/adduction stiffness [N m/rad] | its damping [N m s/rad] |");
    let _ = writeln!(w, "|---|---|---|---|---|");
    for n in 2u8..=5 {
        let pip = model
            .joint_id(&format!("pm{n}_flexion"))
            .ok_or("no PIP")?
            .index();
        let abd = model
            .joint_id(&format!("mcp{n}_abduction"))
            .ok_or("no MCP abduction")?
            .index();
        let Some(p) = &model.joint_passive()[abd] else {
            return Err(format!("mcp{n}_abduction has no passive element"));
        };
        let manus_anatomy::PassiveElastic::Linear { k_positive, .. } = p.elastic else {
            return Err(format!("mcp{n}_abduction's element is not linear"));
        };
        let _ = writeln!(
            w,
            "| {n} | {:.3} | {:+.4} | {k_positive:.4} | {:.4} |",
            crate::model::passive::size_scale(&h38.spec, n)?,
            crate::model::passive::sweep_moment(model, pip, 30.0),
            p.damping
        );
    }
    // The dorsal band: the DIP's moment at DIP 30 and 60 deg as the PIP flexes.
    if let (Some(dip), Some(pip)) = (model.joint_id("md3_flexion"), model.joint_id("pm3_flexion")) {
        let (dip, pip) = (dip.index(), pip.index());
        let _ = writeln!(w, "\nThe middle finger's DIP and PIP passive moments (N m) with the DIP flexed and the PIP at 0, 45 and 90 deg (elbow 90 deg, the other joints at 0): the DIP's resistance to flexion is the band `dorsal_apparatus3`'s, which slackens as the PIP flexes (xtask/src/model/passive.rs, `split_dip`).\n");
        let _ = writeln!(w, "| DIP | PIP | DIP moment | PIP moment |");
        let _ = writeln!(w, "|---|---|---|---|");
        for d in [30.0f64, 60.0] {
            for p in [0.0f64, 45.0, 90.0] {
                let mut q = crate::model::posture::open_posture(model);
                q[dip] = d.to_radians();
                q[pip] = p.to_radians();
                let zeros = vec![0.0; q.len()];
                let mut out = vec![0.0; q.len()];
                manus_kinematics::passive_torques(model, &q, &zeros, &mut out);
                let _ = writeln!(
                    w,
                    "| {d:.0} | {p:.0} | {:+.4} | {:+.4} |",
                    out[dip], out[pip]
                );
            }
        }
    }
    let worst = h38
        .double_count
        .iter()
        .map(|r| {
            (
                (r.5 + r.4 - r.3).abs(),
                format!("finger {} {} at {} deg", r.0, r.1, r.2),
            )
        })
        .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a });
    let _ = writeln!(w, "\nKamper measured the whole passive moment in vivo, passive muscle force included, and the default model (bounds `muscle`) makes its own muscles' passive force as well. So each finger's MCP, PIP and DIP element is Kamper's curve less hand38's own passive muscle moment (a = 0) along the same sweep (elbow 90 deg, the other joints at 0), refitted as a cubic (xtask/src/model/passive.rs, `make_joint_only`); where the muscles make none, Kamper's curve as it is. Along the sweep, the joint element plus the muscles' passive moment is Kamper's curve to the cubic's residual, at most {:.1} mN m ({}; the muscles' moment is exponential in the angle, the element a cubic). Leaving a joint's muscles out of this would count their passive force twice (at the index MCP 22.6 mN m at 0 deg, on top of Kamper's 29; fixtures/models/README.md, \"The index MCP's passive moment counted twice\"). Moments in N m at -10, 0, 15, 30, 45, 60 deg:\n",
        worst.0 * 1e3, worst.1
    );
    let _ = writeln!(
        w,
        "| finger | joint | in vivo (Kamper 2002; digits 3-5 scaled) | hand38 passive muscle | joint element used |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|");
    let shown = [-10.0, 0.0, 15.0, 30.0, 45.0, 60.0];
    let mut keys: Vec<(u8, &str)> = h38.double_count.iter().map(|r| (r.0, r.1)).collect();
    keys.dedup();
    for (n, joint) in keys {
        let pick = |get: &dyn Fn(&crate::model::passive::DoubleCountRow) -> f64| {
            h38.double_count
                .iter()
                .filter(|r| r.0 == n && r.1 == joint && shown.contains(&r.2))
                .map(|r| format!("{:+.4}", get(r)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            w,
            "| {n} | {joint} | {} | {} | {} |",
            pick(&|r| r.3),
            pick(&|r| r.4),
            pick(&|r| r.5)
        );
    }

    // --- FDP recalibration ------------------------------------------------------------------
    let _ = writeln!(w, "\n### FDP4 and FDP5\n");
    let _ = writeln!(w, "Normalised fibre length (at full activation) in the open hand (elbow 90 deg, everything else 0) and tendon slack length, before and after (xtask/src/model/build.rs, `recalibrate_fdp`).\n");
    let _ = writeln!(w, "| muscle | l/l0 Holzbaur lts | l/l0 recalibrated | lts Holzbaur [mm] | lts recalibrated [mm] |");
    let _ = writeln!(w, "|---|---|---|---|---|");
    for (m, a, b, c, d) in &h38.fdp_rows {
        let _ = writeln!(
            w,
            "| {m} | {a:.3} | {b:.3} | {:.1} | {:.1} |",
            c * 1e3,
            d * 1e3
        );
    }

    // --- hand42 -----------------------------------------------------------------------------
    let _ = writeln!(w, "\n### hand42: the lumbricals\n");
    let _ = writeln!(w, "| muscle | PCSA [cm^2] | f_max [N] | l0 [mm] | lts [mm] | pennation [deg] | L neutral [mm] | MCP [mm] | MCP abduction [mm] | PIP [mm] | DIP [mm] |");
    let _ = writeln!(w, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (k, (m, pcsa, f, l0, lts, pen, l)) in h42.lumbrical_rows.iter().enumerate() {
        let n = k as u8 + 2;
        let q0 = neutral(&h42.model);
        let mut arms = Vec::new();
        for joint in ["MCP", "MCP abduction", "PIP", "DIP"] {
            let j = h42.model.joint_id(&dof(n, joint)).ok_or("no DoF")?.index();
            arms.push(finger_arm(&h42.model, m, n, j, &q0).ok_or("arm")? * 1e3);
        }
        let _ = writeln!(
            w,
            "| {m} | {pcsa} | {f:.2} | {:.1} | {:.1} | {pen:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} |",
            l0 * 1e3,
            lts * 1e3,
            l * 1e3,
            arms[0],
            arms[1],
            arms[2],
            arms[3]
        );
    }
    Ok(s)
}
