//! The finger-mechanics part of `cargo xtask validate`: the extensor mechanism's
//! moment arms against their literature targets, the passive joint moments against their
//! source, the index finger's fingertip force capacity, the paper's claims on hand42, and
//! whether the thumb can meet the index in the pinch (`crate::pinch_reach`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use manus::anatomy::{builtin_spec, compile, default_model, Model, PassiveElastic};
use manus::output::plot::{styled_xy_svg, Dash, Styled};

use crate::model::tables::targets_table;

/// "The influence of wrist position on individual finger forces during forceful grip", J Hand
/// Surg 27A(5):886-896 (2002), read in its abstract (its authors were not read here): nine
/// healthy subjects' mean maximal grip force [N] at 20 deg wrist extension and 5 deg ulnar
/// deviation, and the index finger's share of it.
const GRIP_2002_N: f64 = 114.9;
const GRIP_2002_INDEX_SHARE: f64 = 0.322;

type Result<T> = std::result::Result<T, String>;

/// Kamper et al. 2002 table 2 as transcribed (index; N m, rad), for the passive figures.
const KAMPER: [(&str, [f64; 4]); 3] = [
    ("MCP", crate::model::passive::KAMPER_MCP.0),
    ("PIP", crate::model::passive::KAMPER_PIP.0),
    ("DIP", crate::model::passive::KAMPER_DIP.0),
];

pub fn section(
    out: &Path,
    report: &mut String,
    metrics: &mut BTreeMap<String, f64>,
    simulate_claims: &dyn Fn(&Model) -> Result<[f64; 5]>,
) -> Result<()> {
    let model = default_model();
    let _ = writeln!(report, "## Finger mechanics\n");

    // Moment arms against the targets.
    let _ = writeln!(
        report,
        "The extensor mechanism's moment arms (muscle arm per unit of the force into the finger, \
         by central differences; at neutral and as the mean over the joint's range) against the \
         published means (SD); LU1 is hand42's.\n"
    );
    let h42 = compile(&builtin_spec("hand42").ok_or("no hand42")?).map_err(|e| e.to_string())?;
    let (table, within, with_sd) = targets_table(&model, &h42)?;
    report.push_str(&table);
    let _ = writeln!(
        report,
        "\n{within} of the {with_sd} targets with an SD are met at neutral and over the range.\n"
    );
    metrics.insert("hood_targets_within_sd".into(), within as f64);

    // Passive curves.
    let _ = writeln!(
        report,
        "Passive joint moments: `passive_mcp.svg`, `passive_pip.svg`, `passive_dip.svg` show \
         Kamper et al. 2002's index cubic as transcribed (dotted, drawn raw over the whole range to \
         show where it turns beyond its -10 to 60 deg validity), and the elements the model uses \
         for the middle finger (Kamper continued monotonically; for the DIP with the constant set \
         to the stated 7 deg rest angle) and for the index (less hand38's own passive muscle \
         moment there), and the index's whole passive moment in the model, its element plus its \
         muscles' passive force (a = 0), which lies on Kamper's curve within his valid range \
         (for the DIP, the curve with its constant set to the rest angle; to the refit's \
         residual): passive muscle force is not counted twice.\n"
    );
    let deg: Vec<f64> = (0..=100).map(|k| -10.0 + k as f64).collect();
    for (label, c) in KAMPER {
        let prefix = match label {
            "MCP" => "mcp",
            "PIP" => "pm",
            _ => "md",
        };
        let element = |finger: u8| -> Result<Vec<f64>> {
            let j = model
                .joint_id(&format!("{prefix}{finger}_flexion"))
                .ok_or("no joint")?
                .index();
            let p = model.joint_passive()[j]
                .as_ref()
                .ok_or(format!("{label}{finger} has no passive element"))?;
            if !matches!(p.elastic, PassiveElastic::Polynomial { .. }) {
                return Err(format!("{label}{finger}: not Kamper's polynomial"));
            }
            // The joint's element and any band across it, along Kamper's sweep (the other
            // joints at 0, as he measured).
            Ok(deg
                .iter()
                .map(|&d| crate::model::passive::sweep_moment(&model, j, d) * 1e3)
                .collect())
        };
        let raw: Vec<f64> = deg
            .iter()
            .map(|d| {
                let q = d.to_radians();
                c.iter()
                    .enumerate()
                    .map(|(k, ck)| ck * q.powi(k as i32))
                    .sum::<f64>()
                    * 1e3
            })
            .collect();
        let (middle, index) = (element(3)?, element(2)?);
        let j2 = model
            .joint_id(&format!("{prefix}2_flexion"))
            .ok_or("no joint")?
            .index();
        let index_total = deg
            .iter()
            .map(|&d| Ok(crate::model::passive::sweep_total_moment(&model, j2, d)? * 1e3))
            .collect::<Result<Vec<f64>>>()?;
        let series = [
            Styled {
                name: "Kamper 2002 cubic as transcribed (raw)",
                values: &raw,
                colour: 0,
                dash: Dash::Dotted,
            },
            Styled {
                name: "model, middle finger",
                values: &middle,
                colour: 1,
                dash: Dash::Solid,
            },
            Styled {
                name: "model, index (less its passive muscle moment)",
                values: &index,
                colour: 2,
                dash: Dash::Dashed,
            },
            Styled {
                name: "model, index: element + its muscles' passive force",
                values: &index_total,
                colour: 3,
                dash: Dash::Solid,
            },
        ];
        let svg = styled_xy_svg(
            &format!("{label} passive moment (+ flexion)"),
            "joint angle [deg] (Kamper's fit valid -10 to 60)",
            "passive moment [mN m]",
            &deg,
            &series,
        )
        .map_err(|e| e.to_string())?;
        let file = format!("passive_{}.svg", label.to_lowercase());
        std::fs::write(out.join(&file), svg).map_err(|e| e.to_string())?;
    }

    // Fingertip force capacity of the index.
    let mut q = crate::model::posture::open_posture(&model);
    for (name, d) in [
        ("mcp2_flexion", 30.0),
        ("pm2_flexion", 45.0),
        ("md2_flexion", 20.0),
    ] {
        q[model.joint_id(name).ok_or("no DoF")?.index()] = f64::to_radians(d);
    }
    let fs = manus::sim::force_set::force_set(
        &model,
        &q,
        2,
        manus::kinematics::DEFAULT_GRAVITY,
        &manus::muscle::MuscleConstants::PAPER,
    )
    .map_err(|e| e.to_string())?;
    let svg = manus::output::plot::force_set_svg(
        "index fingertip force sets, hand38 (MCP 30, PIP 45, DIP 20 deg)",
        &fs.planes,
    )
    .map_err(|e| e.to_string())?;
    std::fs::write(out.join("force_set_index.svg"), svg).map_err(|e| e.to_string())?;
    let palmar = fs
        .directions
        .iter()
        .find(|d| d.direction == "palmar")
        .and_then(|d| d.force.clone().ok());
    // The one published figure found: the index's share of a maximal grip (J Hand Surg 2002).
    let published = GRIP_2002_N * GRIP_2002_INDEX_SHARE;
    let comparison = match palmar {
        Some(p) => format!(
            "the model's palmar {p:.1} N is {:.0} % of it",
            100.0 * p / published
        ),
        None => "the model's palmar force could not be computed".into(),
    };
    let _ = writeln!(
        report,
        "Index fingertip force capacity at MCP 30, PIP 45, DIP 20 deg, elbow 90 deg \
         (`manus model force-set --finger 2`; `force_set_index.svg`; the finger's four DoF \
         balanced, the rest braced):\n\n```\n{}```\n\nAgainst measured strength, the one \
         published figure found (J Hand Surg 27A:886, 2002, \"The influence of wrist position on \
         individual finger forces during forceful grip\", read in its abstract): in a \
         maximal grip of an instrumented handle, at the best wrist posture (20 deg extension, 5 \
         deg ulnar), the index made {:.1} % of {GRIP_2002_N} N, about {published:.0} N, \
         palmar; {comparison}. A grip is not one finger pushing alone, and the postures differ: \
         an order-of-magnitude check, not a validation. Maximal forces in the other five \
         directions (e.g. Valero-Cuevas et al. 1998) could not be read here.\n",
        manus::sim::force_set::force_set_text(&model, &fs),
        100.0 * GRIP_2002_INDEX_SHARE
    );
    if let Some(p) = palmar {
        metrics.insert("index_palmar_force_n".into(), p);
    }

    // The paper's claims on hand42.
    let [edc_open, edc_close, eip_oc, eip_pinch, edc_pinch] = simulate_claims(&h42)?;
    let _ = writeln!(
        report,
        "The paper's claims on hand42 (hand38 and the lumbricals): open-close EDC mean opening \
         {edc_open:.3}, closing {edc_close:.3}, EIP max {eip_oc:.3}; pinch EIP max {eip_pinch:.3}, \
         EDC max {edc_pinch:.3}.\n"
    );
    metrics.insert("hand42_open_close_eip_max".into(), eip_oc);
    metrics.insert("hand42_pinch_edc_max".into(), edc_pinch);

    // The pinch's contact geometry: the frame at 1.0 s, the tips together.
    let pinch = manus::input::motions::load("pinch", &model, Default::default())
        .map_err(|e| e.to_string())?;
    let frame = pinch
        .time
        .iter()
        .position(|&t| t >= 1.0 - 1e-9)
        .ok_or("the pinch is shorter than 1 s")?;
    crate::validate::pinch_reach::report(&model, &pinch.q[frame], report, metrics)?;
    Ok(())
}
