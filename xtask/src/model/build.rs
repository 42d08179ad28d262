//! `cargo xtask build-model`: builds the hand38 default model from cited sources.
//!
//! - Bodies, joints (the mission's 24 DoF, humerus fixed) and extrinsic muscle paths: MyoArm
//!   v0.01 (fixtures/mjcf/myoarm/, MyoSuite 3.0.0), imported with the humerus as the fixed root.
//! - Thenar, hypothenar and interosseous paths and forces: MS-Human-700 (Zuo et al. 2024;
//!   ../shared/data/ms_human_700/), mapped onto the MyoArm bones in bone-local coordinates
//!   (the 4th and 5th metacarpals' sites anchored on the MCP centre: see `ray_shift`).
//! - Extrinsic parameters: Holzbaur et al. 2005 (../shared/data/params/).
//! - Segment inertia: de Leva 1996 (../shared/data/anthropometry/), 75 kg male.
//! - Intrinsic optimal fibre and tendon slack lengths: one calibration rule (below).
//!
//! Writes fixtures/models/hand38.ron and the hand38 section of fixtures/models/README.md.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use manus_anatomy::mjcf::{import_file, MjcfOptions};
use manus_anatomy::{
    compile, AnatomySpec, Inertial, Model, MuscleSpec, PathElement, SiteSpec, SlipSpec, SurfaceSpec,
};
use manus_kinematics::{forward, kinematics_at, KinematicsData};

use crate::model::assembled::{
    ArmRow, Assembled, CalibrationRow, FdpRow, InertiaRow, LumbricalRow, StrainRow,
};
use crate::model::posture::{neutral, open_posture};
use crate::model::{hood, passive};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

pub const HAND24: [&str; 24] = manus_anatomy::HAND24_DOFS;

/// Forearm muscles taken from MyoArm with Holzbaur 2005 parameters (EDC is built from its four
/// bellies separately).
const EXTRINSIC: [(&str, &str); 25] = [
    ("BRD", "elbow flexor"),
    ("ANC", "elbow extensor"),
    ("PT", "pronator"),
    ("PQ", "pronator"),
    ("SUP", "supinator"),
    ("FCR", "wrist flexor"),
    ("PL", "wrist flexor"),
    ("FCU", "wrist flexor"),
    ("ECRL", "wrist extensor"),
    ("ECRB", "wrist extensor"),
    ("ECU", "wrist extensor"),
    ("FDS2", "finger flexor"),
    ("FDS3", "finger flexor"),
    ("FDS4", "finger flexor"),
    ("FDS5", "finger flexor"),
    ("FDP2", "finger flexor"),
    ("FDP3", "finger flexor"),
    ("FDP4", "finger flexor"),
    ("FDP5", "finger flexor"),
    ("EDM", "little finger extensor"),
    ("EIP", "index extensor"),
    ("FPL", "thumb flexor"),
    ("APL", "thumb abductor"),
    ("EPB", "thumb extensor"),
    ("EPL", "thumb extensor"),
];

/// (slip name, MS-Human-700 actuator) of an intrinsic muscle.
type Parts = &'static [(&'static str, &'static str)];

/// Intrinsic muscles: (name, role, MS-Human-700 actuators as slips).
const INTRINSIC: [(&str, &str, Parts); 12] = [
    ("APB", "thenar", &[("APB", "APB")]),
    ("FPB", "thenar", &[("FPB", "FPB")]),
    ("OPP", "thenar", &[("OPP", "OPP")]),
    (
        "ADP",
        "thenar",
        &[("transverse head", "ADPt"), ("oblique head", "ADPo")],
    ),
    ("ADM", "hypothenar", &[("ADM", "ADM")]),
    (
        "DI1",
        "dorsal interosseous",
        &[
            ("first metacarpal head", "1stDI_MC1"),
            ("second metacarpal head", "1stDI_MC2"),
        ],
    ),
    ("DI2", "dorsal interosseous", &[("DI2", "2ndDI")]),
    ("DI3", "dorsal interosseous", &[("DI3", "3rdDI")]),
    ("DI4", "dorsal interosseous", &[("DI4", "4thDI")]),
    ("PI1", "palmar interosseous", &[("PI1", "1stPI")]),
    ("PI2", "palmar interosseous", &[("PI2", "2ndPI")]),
    ("PI3", "palmar interosseous", &[("PI3", "3rdPI")]),
];

/// The lumbricals (hand42 only): MS-Human-700's paths (origin on the metacarpal beside the FDP
/// tendon, insertion on the radial side of the proximal phalanx), continued into the extensor
/// mechanism (hood.rs).
const LUMBRICALS: [(&str, &str, Parts); 4] = [
    ("LU1", "lumbrical", &[("LU1", "LUMI")]),
    ("LU2", "lumbrical", &[("LU2", "LUMM")]),
    ("LU3", "lumbrical", &[("LU3", "LUMR")]),
    ("LU4", "lumbrical", &[("LU4", "LUML")]),
];

/// MyoArm sites that motions use (fingertips, the palm grasp site).
const KEEP_SITES: [&str; 6] = ["THtip", "IFtip", "MFtip", "RFtip", "LFtip", "S_grasp"];

/// Reference subject for de Leva's fractions: a 75 kg male.
const BODY_MASS_KG: f64 = 75.0;

/// Strain bound the intrinsic calibration aims for over the single-DoF sweeps (a margin inside
/// the paper's operating range of +-0.5).
const CALIBRATION_STRAIN: f64 = 0.4;
/// Shortest tendon the calibration allows, as a fraction of the musculotendon length at neutral.
const MIN_TENDON_FRACTION: f64 = 0.1;
/// Shortest fibre the calibration allows, as a fraction of the musculotendon length at neutral:
/// intrinsic hand muscles are mostly muscle belly (short tendons), so a small excursion must not
/// produce a stub of a fibre on a long tendon.
const MIN_FIBER_FRACTION: f64 = 0.5;

type Result<T> = std::result::Result<T, String>;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Builds hand38 and writes fixtures/models/hand38.ron and the README's hand38 section.
pub fn run() -> Result<()> {
    let repo = repo();
    let built = build(&repo)?;
    for (file, text) in [
        ("fixtures/models/hand38.ron", &built.hand38),
        ("fixtures/models/hand42.ron", &built.hand42),
        ("fixtures/models/README.md", &built.readme),
    ] {
        std::fs::write(repo.join(file), text).map_err(|e| format!("{file}: {e}"))?;
    }
    eprintln!(
        "wrote fixtures/models/hand38.ron, hand42.ron and README.md: {}",
        built.summary
    );
    Ok(())
}

/// The generated files: hand38.ron, hand42.ron, the README with its generated sections, and a
/// one-line summary.
pub struct Built {
    pub hand38: String,
    pub hand42: String,
    pub readme: String,
    pub summary: String,
}

const HEADER: &str =
    "// {name}: GENERATED by `cargo xtask build-model` (xtask/src/model/build.rs); edit the\n\
                      // builder, not this file. Sources and tables: fixtures/models/README.md.\n";

/// Builds hand38 and hand42 and their README tables.
pub fn build(repo: &Path) -> Result<Built> {
    let h38 = assemble(repo, false)?;
    let h42 = assemble(repo, true)?;
    let ron = |a: &Assembled| {
        format!(
            "{}{}\n",
            HEADER.replace("{name}", &a.spec.name),
            a.spec.to_ron()
        )
    };
    let readme = readme_with_tables(repo, &h38, &h42)?;
    let summary = format!(
        "hand38: {} bodies, {} DoF, {} muscles, {} sites, {} surfaces; hand42: {} muscles",
        h38.model.n_bodies(),
        h38.model.n_dof(),
        h38.model.n_muscles(),
        h38.model.n_sites(),
        h38.model.n_surfaces(),
        h42.model.n_muscles()
    );
    Ok(Built {
        hand38: ron(&h38),
        hand42: ron(&h42),
        readme,
        summary,
    })
}

/// Assembles hand38, or with `lumbricals` hand42 (hand38 and the four lumbricals).
fn assemble(repo: &Path, lumbricals: bool) -> Result<Assembled> {
    let shared = repo.join("../shared/data");
    if !shared.is_dir() {
        return Err(format!(
            "{} is not there: build-model reads MS-Human-700, Holzbaur 2005 and de Leva 1996 from \
             ../shared/data beside the checkout. The committed fixtures/models/hand38.ron needs no rebuild.",
            shared.display()
        ));
    }
    let myo_opts = MjcfOptions {
        root: Some("humerus".into()),
        keep_joints: Some(HAND24.iter().map(|s| s.to_string()).collect()),
        ..MjcfOptions::default()
    };
    let myo = import_file(
        &repo.join("fixtures/mjcf/myoarm/myoarm_manus.xml"),
        &myo_opts,
    )
    .map_err(|e| e.to_string())?
    .spec;
    let ms = import_ms_human(repo, &shared)?;
    let holzbaur = read_holzbaur(&shared.join("params/holzbaur2005_extrinsic.csv"))?;

    let mut notes = Vec::new();
    let mut spec = AnatomySpec {
        operations: Vec::new(),
        coupled_joints: Vec::new(),
        passive_bands: Vec::new(),
        name: if lumbricals { "hand42" } else { "hand38" }.into(),
        description: format!(
            "{}: the mission's 24-DoF hand and forearm (humerus fixed) with {} muscles{}. \
             Bones, joints and extrinsic paths from MyoArm (MyoSuite); intrinsic paths and forces from \
             MS-Human-700; extrinsic parameters from Holzbaur 2005; an extensor mechanism on fingers \
             2-5 (Lee 2015 arms, force shares fitted to An 1983, Salsbury 1937); passive finger joint \
             moments (Kamper 2002; the DIP's flexion side as a band across the PIP); segment inertia from de Leva 1996 (75 kg male). \
             Generated by `cargo xtask build-model`; see fixtures/models/README.md.",
            if lumbricals { "hand42" } else { "hand38" },
            if lumbricals { 42 } else { 38 },
            if lumbricals {
                " (hand38 and the four lumbricals)"
            } else {
                " (the paper's roster, no lumbricals)"
            }
        ),
        bodies: myo.bodies.clone(),
        // MyoArm's joint damping (0.05-0.75 N m s/rad) is a setting for MuJoCo's forward
        // simulation, not a measured joint property; with no physiological source for it,
        // hand38 has none.
        joints: myo
            .joints
            .iter()
            .cloned()
            .map(|j| manus_anatomy::JointSpec {
                damping: None,
                // MyoSuite's armature (1e-4 kg m^2) is a numerical stabiliser, not anatomy.
                armature: None,
                ..j
            })
            .collect(),
        sites: Vec::new(),
        surfaces: Vec::new(),
        muscles: Vec::new(),
    };
    let mut roles = BTreeMap::new();

    // Extrinsic muscles.
    for (name, role) in EXTRINSIC {
        let m = find(&myo.muscles, name)?;
        let p = holzbaur
            .get(name)
            .ok_or(format!("Holzbaur 2005 has no {name}"))?;
        spec.muscles.push(MuscleSpec {
            name: name.into(),
            f_max: p.0,
            optimal_fiber_length: p.1,
            tendon_slack_length: p.2,
            pennation: p.3.to_radians(),
            ia: 1.0,
            path: m.path.clone(),
            slips: Vec::new(),
            path_wraps: Vec::new(),
            source: "path: MyoArm v0.01 (MyoSuite 3.0.0); f_max, l0, lts, pennation: Holzbaur et al. 2005 \
                     (MoBL-ARMS); ia = 1 (no source gives Walter's constant)"
                .into(),
        });
        roles.insert(name.to_string(), role.to_string());
    }
    // EDC: one muscle, four slips with shares in proportion to the belly forces.
    let bellies = ["EDC2", "EDC3", "EDC4", "EDC5"];
    let forces: Vec<f64> = bellies.iter().map(|b| holzbaur[*b].0).collect();
    let total: f64 = forces.iter().sum();
    let mut slips = Vec::new();
    let (mut l0, mut lts, mut pen) = (0.0, 0.0, 0.0);
    for (b, f) in bellies.iter().zip(&forces) {
        let share = f / total;
        let p = holzbaur[*b];
        l0 += share * p.1;
        lts += share * p.2;
        pen += share * p.3.to_radians();
        slips.push(SlipSpec {
            name: format!("to finger {}", &b[3..]),
            share,
            path: find(&myo.muscles, b)?.path.clone(),
        });
    }
    spec.muscles.push(MuscleSpec {
        name: "EDC".into(),
        f_max: total,
        optimal_fiber_length: l0,
        tendon_slack_length: lts,
        pennation: pen,
        ia: 1.0,
        path: Vec::new(),
        slips,
        path_wraps: Vec::new(),
        source: "paths: MyoArm v0.01 EDC2-EDC5 as four slips; f_max = sum of the four Holzbaur 2005 bellies; \
                 shares in proportion to the belly forces; l0, lts, pennation: share-weighted Holzbaur 2005 values"
            .into(),
    });
    roles.insert("EDC".into(), "finger extensor (4 slips)".into());
    fix_edc_order(&mut spec);

    // Intrinsic muscles from MS-Human-700, sites mapped onto MyoArm's bones (`map_site`).
    let myo_site_names: HashSet<&str> = myo.sites.iter().map(|s| s.name.as_str()).collect();
    let mut ms_sites: Vec<SiteSpec> = Vec::new();
    let mut ms_surfaces: Vec<SurfaceSpec> = Vec::new();
    for &(name, role, parts) in INTRINSIC
        .iter()
        .chain(LUMBRICALS.iter().filter(|_| lumbricals))
    {
        let mut slips = Vec::new();
        let mut f_total = 0.0;
        for (slip, actuator) in parts.iter() {
            let m = find(&ms.muscles, actuator)?;
            f_total += m.f_max;
            let mut path = Vec::new();
            for e in &m.path {
                path.push(match e {
                    PathElement::Site(s) => {
                        PathElement::Site(map_site(&ms, &myo, s, &myo_site_names, &mut ms_sites)?)
                    }
                    PathElement::Conditional { .. } => {
                        return Err(format!(
                            "{actuator}: MS-Human-700 paths have no conditional sites"
                        ))
                    }
                    PathElement::Wrap { surface, side } => {
                        let sf = ms
                            .surfaces
                            .iter()
                            .find(|x| &x.name == surface)
                            .ok_or(format!("no surface {surface}"))?;
                        if !ms_surfaces.iter().any(|x| x.name == sf.name) {
                            let mut copy = sf.clone();
                            let shift = ray_shift(&ms, &myo, &sf.body)?;
                            copy.body = map_body(&sf.body)?;
                            copy.pos = std::array::from_fn(|k| sf.pos[k] + shift[k]);
                            ms_surfaces.push(copy);
                        }
                        PathElement::Wrap {
                            surface: surface.clone(),
                            side: side
                                .as_ref()
                                .map(|s| map_site(&ms, &myo, s, &myo_site_names, &mut ms_sites))
                                .transpose()?,
                        }
                    }
                });
            }
            slips.push((slip.to_string(), m.f_max, path));
        }
        let (path, slips) = if slips.len() == 1 {
            (slips.pop().expect("one").2, Vec::new())
        } else {
            (
                Vec::new(),
                slips
                    .into_iter()
                    .map(|(n, f, p)| SlipSpec {
                        name: n,
                        share: f / f_total,
                        path: p,
                    })
                    .collect(),
            )
        };
        let actuators: Vec<&str> = parts.iter().map(|p| p.1).collect();
        spec.muscles.push(MuscleSpec {
            name: name.into(),
            f_max: f_total,
            // Placeholders replaced by the calibration below (it needs the assembled paths).
            optimal_fiber_length: 0.05,
            tendon_slack_length: 0.05,
            pennation: 0.0,
            ia: 1.0,
            path,
            slips,
            path_wraps: Vec::new(),
            source: format!(
                "path and f_max (gainprm[2]): MS-Human-700 {} (Zuo et al. 2024), sites mapped onto \
                 MyoArm bones (fixtures/models/README.md); l0, lts: manus calibration rule (fixtures/models/README.md); ia = 1",
                actuators.join(" + ")
            ),
        });
        roles.insert(name.to_string(), role.to_string());
    }

    // Sites and surfaces the paths use, and the tip sites motions use.
    let (used_sites, used_surfaces) = used_names(&spec);
    spec.sites = myo
        .sites
        .iter()
        .filter(|s| used_sites.contains(&s.name) || KEEP_SITES.contains(&s.name.as_str()))
        .cloned()
        .chain(ms_sites)
        .collect();
    spec.surfaces = myo
        .surfaces
        .iter()
        .filter(|s| used_surfaces.contains(&s.name))
        .cloned()
        .chain(ms_surfaces)
        .collect();

    // The extensor mechanism (hood.rs): new distal paths for the long extensors and the
    // interossei, and FDP3's DIP segment. The extrinsic muscles keep their fibre strain at
    // neutral: the tendon slack length takes the change of the musculotendon length there.
    let before = neutral_lengths(&spec)?;
    hood::apply(&mut spec)?;
    hood::fdp3_dip_pulley(&mut spec)?;
    hood::fdp_dip_pulley(
        &mut spec,
        4,
        (3.3e-3, "Lee et al. 2015 tables 3-5, digit 4, FDP DIP"),
    )?;
    let (used_sites, used_surfaces) = used_names(&spec);
    spec.sites
        .retain(|s| used_sites.contains(&s.name) || KEEP_SITES.contains(&s.name.as_str()));
    spec.surfaces.retain(|s| used_surfaces.contains(&s.name));
    let after = neutral_lengths(&spec)?;
    for m in spec.muscles.iter_mut() {
        if ["EDC", "EIP", "EDM", "FDP3", "FDP4"].contains(&m.name.as_str()) {
            m.tendon_slack_length += after[&m.name] - before[&m.name];
        }
    }

    // FDP4 and FDP5 on MyoArm's paths (see `recalibrate_fdp`).
    let fdp_rows = recalibrate_fdp(&mut spec)?;

    // Passive moments of the finger joints (passive.rs).
    passive::apply(&mut spec)?;

    // Segment inertia.
    let inertia_rows = set_inertia(&mut spec, &shared, &mut notes)?;

    // Intrinsic calibration (and the lumbricals' Jacobson 1992 architecture), then the strain
    // check of every muscle over the sweeps.
    let calibration = calibrate_intrinsics(&mut spec)?;
    let lumbrical_rows = if lumbricals {
        set_lumbricals(&mut spec, &shared)?
    } else {
        Vec::new()
    };
    let double_count = passive::make_joint_only(&mut spec)?;
    passive::split_dip(&mut spec)?;
    passive::add_stops(&mut spec)?;
    passive::add_settles(&mut spec)?;
    let model = compile(&spec).map_err(|e| e.to_string())?;
    let (spans, strain_rows) = sweep_report(&model);
    let intrinsic_arms = intrinsic_moment_arms(&model, &ms)?;
    Ok(Assembled {
        spec,
        model,
        roles,
        spans,
        calibration,
        strain_rows,
        intrinsic_arms,
        inertia_rows,
        notes,
        fdp_rows,
        double_count,
        lumbrical_rows,
    })
}

/// The specific tension [N/cm^2] that turns Jacobson et al. 1992's PCSA into MS-Human-700's
/// f_max for the muscles both give (the interossei, ADM, OPP and the lumbricals): one value
/// within 1 %, which hand42's lumbricals use so that their forces are on the scale of hand38's
/// other intrinsics.
fn specific_tension(
    shared: &Path,
    ms_f_max: &HashMap<String, f64>,
) -> Result<(f64, Vec<(String, f64)>)> {
    let text = std::fs::read_to_string(shared.join("finger_mechanics/lumbricals_jacobson1992.csv"))
        .map_err(|e| e.to_string())?;
    let mut ratios = Vec::new();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let (name, pcsa) = (c[0], c[1].parse::<f64>().map_err(|e| e.to_string())?);
        if let Some(f) = ms_f_max.get(name) {
            ratios.push((name.to_string(), f / pcsa));
        }
    }
    if ratios.is_empty() {
        return Err("no muscle in both Jacobson 1992 and MS-Human-700".into());
    }
    let mean = ratios.iter().map(|r| r.1).sum::<f64>() / ratios.len() as f64;
    if let Some(r) = ratios.iter().find(|r| (r.1 - mean).abs() > 0.01 * mean) {
        return Err(format!(
            "{}: MS-Human-700 f_max / Jacobson PCSA = {:.1} N/cm^2, not the common {mean:.1}",
            r.0, r.1
        ));
    }
    Ok((mean, ratios))
}

/// The lumbricals' architecture from Jacobson et al. 1992 (table I, n = 9; transcribed, tag S):
/// l0 and pennation as measured, f_max = PCSA x the specific tension of `specific_tension`, and
/// the tendon slack length that puts the fibre at its optimal length at the neutral posture (no
/// source gives lumbrical tendon slack lengths).
fn set_lumbricals(spec: &mut AnatomySpec, shared: &Path) -> Result<Vec<LumbricalRow>> {
    let text = std::fs::read_to_string(shared.join("finger_mechanics/lumbricals_jacobson1992.csv"))
        .map_err(|e| e.to_string())?;
    let ms_names = [
        ("LU1", "LUMI"),
        ("LU2", "LUMM"),
        ("LU3", "LUMR"),
        ("LU4", "LUML"),
    ];
    // MS-Human-700's f_max by Jacobson's names (LUMI is LU1, ...; the interossei share names).
    let ms_f_max: HashMap<String, f64> = spec
        .muscles
        .iter()
        .map(|m| (m.name.clone(), m.f_max))
        .collect();
    let (tension, _) = specific_tension(shared, &ms_f_max)?;
    let lengths = neutral_lengths(spec)?;
    let mut rows = Vec::new();
    for (name, ms) in ms_names {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{name},")))
            .ok_or(format!("Jacobson 1992 has no {name}"))?;
        let c: Vec<f64> = line
            .split(',')
            .skip(1)
            .take(3)
            .map(|x| x.parse::<f64>().map_err(|e| e.to_string()))
            .collect::<Result<_>>()?;
        let (pcsa, l0, pennation_deg) = (c[0], c[1] * 1e-3, c[2]);
        let m = spec
            .muscles
            .iter_mut()
            .find(|m| m.name == name)
            .ok_or(format!("no {name}"))?;
        let l = lengths[name];
        let params = manus::muscle::MuscleParams {
            f_max: pcsa * tension,
            optimal_fiber_length: l0,
            tendon_slack_length: 0.0,
            pennation: pennation_deg.to_radians(),
            ia: 1.0,
        };
        let lts = params.tendon_slack_for_strain(l, 0.0).ok_or(format!(
            "{name}: the path ({:.1} mm) is shorter than the fibre",
            l * 1e3
        ))?;
        m.f_max = pcsa * tension;
        m.optimal_fiber_length = l0;
        m.pennation = pennation_deg.to_radians();
        m.tendon_slack_length = lts;
        m.source = format!(
            "path: MS-Human-700 {ms} (Zuo et al. 2024), sites mapped onto MyoArm bones, origin fixed on the \
             metacarpal beside the FDP tendon (its excursion with FDP is not modelled), continued into the \
             extensor mechanism (bone / central slip / radial band 0.4045 / 0.3678 / 0.2277, the fit to An 1983); \
             PCSA {pcsa} cm^2, l0 and pennation: Jacobson et al. 1992 table I; f_max = PCSA x {tension:.1} N/cm^2 \
             (the specific tension of MS-Human-700's intrinsics against Jacobson's PCSA); lts: fibre at l0 at neutral; ia = 1"
        );
        rows.push((
            name.to_string(),
            pcsa,
            pcsa * tension,
            l0,
            lts,
            pennation_deg,
            l,
        ));
    }
    Ok(rows)
}

fn find<'a>(muscles: &'a [MuscleSpec], name: &str) -> Result<&'a MuscleSpec> {
    muscles
        .iter()
        .find(|m| m.name == name)
        .ok_or(format!("muscle {name} not in the source model"))
}

/// EDC sits after the other extrinsics; keep the paper-like order: EDC before EDM.
fn fix_edc_order(spec: &mut AnatomySpec) {
    if let (Some(edc), Some(edm)) = (
        spec.muscles.iter().position(|m| m.name == "EDC"),
        spec.muscles.iter().position(|m| m.name == "EDM"),
    ) {
        let m = spec.muscles.remove(edc);
        spec.muscles.insert(edm, m);
    }
}

/// MS-Human-700 body name -> MyoArm body name. Relative to the humerus at neutral the frames
/// coincide (to 8 um, same orientation) for every bone but the 4th and 5th rays: MS-Human puts the
/// frames of its 4th and 5th metacarpals at CMC joints of its own, 26 and 23 mm proximal of
/// MyoArm's (which sit near mid-bone), so those two bones need `ray_shift` as well.
fn map_body(ms: &str) -> Result<String> {
    let name = ms.trim_end_matches("_r");
    if name == "proximal_row" {
        return Ok("lunate".into());
    }
    for (suffix, myo) in [
        ("proxph", "proxph"),
        ("midph", "midph"),
        ("distph", "distph"),
    ] {
        if let Some(digit) = name.strip_suffix(suffix) {
            return Ok(format!("{myo}{digit}"));
        }
    }
    match name {
        "firstmc1" => Err("a site on MS-Human's firstmc1 has no MyoArm bone frame".into()),
        other => Ok(other.to_string()),
    }
}

/// Offset [m] that carries a point from an MS-Human-700 bone frame into the same-named MyoArm
/// frame: zero where the frames coincide; for the 4th and 5th metacarpals, whose MS-Human frames
/// sit at the CMC joint, the offset that makes the MCP centre (the proximal phalanx's origin)
/// coincide. Anchoring on the MCP keeps each interosseous site where MS-Human-700 has it relative
/// to the joint it acts on, which is what sets its moment arms; copying the coordinates unchanged
/// put those sites 23-26 mm distal, past the MCP, and turned DI4, PI2 and PI3 into MCP extensors.
fn ray_shift(ms: &AnatomySpec, myo: &AnatomySpec, ms_body: &str) -> Result<[f64; 3]> {
    let child = match ms_body.trim_end_matches("_r") {
        "fourthmc" => "4proxph",
        "fifthmc" => "5proxph",
        _ => return Ok([0.0; 3]),
    };
    let body = |spec: &AnatomySpec, name: &str| {
        spec.bodies
            .iter()
            .find(|b| b.name.trim_end_matches("_r") == name)
            .cloned()
            .ok_or(format!("{} has no body {name}", spec.name))
    };
    let ms_child = body(ms, child)?;
    let myo_child = body(myo, &map_body(child)?)?;
    // The offset is applied in the metacarpal frame, which is only right if the phalanx frames
    // sit in their metacarpal frames with the same orientation in both models.
    let (a, b) = (ms_child.quat, myo_child.quat);
    let dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    if 1.0 - dot.abs() > 1e-9 {
        return Err(format!(
            "{child}: MS-Human-700 and MyoArm orient it differently in its metacarpal; the MCP-anchored site mapping assumes they agree"
        ));
    }
    Ok(std::array::from_fn(|k| myo_child.pos[k] - ms_child.pos[k]))
}

fn map_site(
    ms: &AnatomySpec,
    myo: &AnatomySpec,
    name: &str,
    taken: &HashSet<&str>,
    out: &mut Vec<SiteSpec>,
) -> Result<String> {
    let new_name = if taken.contains(name) {
        format!("ms_{name}")
    } else {
        name.to_string()
    };
    if !out.iter().any(|s| s.name == new_name) {
        let s = ms
            .sites
            .iter()
            .find(|s| s.name == name)
            .ok_or(format!("MS-Human site {name} missing"))?;
        let shift = ray_shift(ms, myo, &s.body)?;
        out.push(SiteSpec {
            name: new_name.clone(),
            body: map_body(&s.body)?,
            pos: std::array::from_fn(|k| s.pos[k] + shift[k]),
            moves: None,
        });
    }
    Ok(new_name)
}

/// Imports MS-Human-700's arm and hand (body, tendon and muscle files) with the humerus fixed.
/// The files are fragments of a larger model whose `muscle` default class is not shipped; the
/// wrapper defines the one attribute the import needs from it (gaintype muscle).
fn import_ms_human(repo: &Path, shared: &Path) -> Result<AnatomySpec> {
    let dir = repo.join("target/xtask-ms-human");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    for f in [
        "Body_Arm_Hand_r.xml",
        "Tendon_Arm_Hand_r.xml",
        "Muscle_Arm_Hand_r.xml",
    ] {
        let text = std::fs::read_to_string(shared.join("ms_human_700").join(f))
            .map_err(|e| format!("{f}: {e}"))?;
        std::fs::write(dir.join(f), text.replace('\r', "")).map_err(|e| e.to_string())?;
    }
    let wrapper = r#"<mujoco model="ms_human_700_arm_hand">
  <compiler angle="radian"/>
  <default><default class="muscle"><general gaintype="muscle" biastype="muscle"/></default></default>
  <worldbody><include file="Body_Arm_Hand_r.xml"/></worldbody>
  <include file="Tendon_Arm_Hand_r.xml"/>
  <include file="Muscle_Arm_Hand_r.xml"/>
</mujoco>"#;
    std::fs::write(dir.join("wrapper.xml"), wrapper).map_err(|e| e.to_string())?;
    let opts = MjcfOptions {
        root: Some("humerus_r".into()),
        ..MjcfOptions::default()
    };
    Ok(import_file(&dir.join("wrapper.xml"), &opts)
        .map_err(|e| e.to_string())?
        .spec)
}

/// muscle -> (f_max [N], l0 [m], lts [m], pennation [deg]).
fn read_holzbaur(path: &Path) -> Result<HashMap<String, (f64, f64, f64, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = HashMap::new();
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let c: Vec<&str> = line.split(',').collect();
        let num = |i: usize| {
            c[i].trim()
                .parse::<f64>()
                .map_err(|_| format!("{}: bad number in `{line}`", path.display()))
        };
        out.insert(c[0].to_string(), (num(1)?, num(2)?, num(3)?, num(4)?));
    }
    Ok(out)
}

/// FDP bellies whose Holzbaur 2005 tendon slack length, on MyoArm's longer paths, leaves the
/// fibre far beyond its optimal length in the open hand (1.38 and 1.31 l0 at the movements'
/// base posture, against 1.17 and 1.01 for FDP2 and FDP3): there they pull 16 and 9 N of passive
/// force and flex the ring and little fingers' PIP by 117 and 59 mN m, eight and four times the
/// whole in-vivo passive moment of an index PIP (Kamper et al. 2002: 15 mN m at 0 deg).
const RECALIBRATED_FDP: [&str; 2] = ["FDP4", "FDP5"];
/// The bellies they are matched to: FDP is one muscle with a common origin, whose four bellies
/// work at one fibre length.
const REFERENCE_FDP: [&str; 2] = ["FDP2", "FDP3"];

/// Sets FDP4's and FDP5's tendon slack lengths so that in the open hand their fibres are at the
/// mean normalised length of FDP2's and FDP3's (at full activation; with pennation as the
/// muscle model has it).
fn recalibrate_fdp(spec: &mut AnatomySpec) -> Result<Vec<FdpRow>> {
    let model = compile(spec).map_err(|e| e.to_string())?;
    let mut data = KinematicsData::new(&model);
    kinematics_at(&model, &mut data, &open_posture(&model)).map_err(|e| e.to_string())?;
    let params = manus::sim::muscle_params(&model);
    let constants = manus::muscle::MuscleConstants::PAPER;
    let index = |name: &str| {
        model
            .muscle_id(name)
            .map(|m| m.index())
            .ok_or(format!("no {name}"))
    };
    let strain = |i: usize| {
        params[i]
            .state(1.0, data.muscle_length()[i], &constants)
            .strain
    };
    let mut target = 0.0;
    for name in REFERENCE_FDP {
        target += strain(index(name)?) / REFERENCE_FDP.len() as f64;
    }
    let mut rows = Vec::new();
    for name in RECALIBRATED_FDP {
        let i = index(name)?;
        let before = strain(i);
        let lts = params[i]
            .tendon_slack_for_strain(data.muscle_length()[i], target)
            .ok_or(format!(
                "{name}: no tendon slack length gives strain {target}"
            ))?;
        let m = spec
            .muscles
            .iter_mut()
            .find(|m| m.name == name)
            .ok_or(format!("no {name}"))?;
        rows.push((
            name.to_string(),
            1.0 + before,
            1.0 + target,
            m.tendon_slack_length,
            lts,
        ));
        m.tendon_slack_length = lts;
        m.source.push_str(&format!(
            "; tendon slack length recalibrated on MyoArm's path (fixtures/models/README.md, \"FDP4 and FDP5\"): Holzbaur's {:.1} mm -> {:.1} mm",
            rows.last().map_or(0.0, |r| r.3) * 1e3,
            lts * 1e3
        ));
    }
    Ok(rows)
}

/// The sites (with side sites) and surfaces the muscle paths of `spec` use.
fn used_names(spec: &AnatomySpec) -> (HashSet<String>, HashSet<String>) {
    let mut sites = HashSet::new();
    let mut surfaces = HashSet::new();
    for m in &spec.muscles {
        for e in m
            .path
            .iter()
            .chain(m.slips.iter().flat_map(|s| s.path.iter()))
        {
            match e {
                PathElement::Site(s) | PathElement::Conditional { site: s, .. } => {
                    sites.insert(s.clone());
                }
                PathElement::Wrap { surface, side } => {
                    surfaces.insert(surface.clone());
                    if let Some(s) = side {
                        sites.insert(s.clone());
                    }
                }
            }
        }
    }
    (sites, surfaces)
}

/// Each muscle's musculotendon length at the neutral posture [m].
fn neutral_lengths(spec: &AnatomySpec) -> Result<HashMap<String, f64>> {
    let model = compile(spec).map_err(|e| e.to_string())?;
    let mut data = KinematicsData::new(&model);
    kinematics_at(&model, &mut data, &neutral(&model)).map_err(|e| e.to_string())?;
    Ok(model
        .muscle_name()
        .iter()
        .cloned()
        .zip(data.muscle_length().iter().copied())
        .collect())
}

/// Lengths at neutral and at both ends of each DoF's range (others neutral):
/// (L neutral, per DoF (L at min, L at max)).
fn length_extremes(model: &Model) -> (Vec<f64>, Vec<Vec<(f64, f64)>>) {
    let mut data = KinematicsData::new(model);
    let q0 = neutral(model);
    let lengths = |data: &mut KinematicsData, q: &[f64]| {
        kinematics_at(model, data, q).expect("posture in range");
        data.muscle_length().to_vec()
    };
    let l0 = lengths(&mut data, &q0);
    let mut per_dof = Vec::new();
    for j in 0..model.n_dof() {
        let [lo, hi] = model.joint_range()[j];
        let mut q = q0.clone();
        q[j] = lo;
        let a = lengths(&mut data, &q);
        q[j] = hi;
        let b = lengths(&mut data, &q);
        per_dof.push(a.into_iter().zip(b).collect());
    }
    (l0, per_dof)
}

/// The MS-Human-700 name of a hand38 DoF: `mcp4_flexion` -> `4mcp_flexion`; the thumb's are the same.
fn ms_dof_name(dof: &str) -> String {
    for prefix in ["mcp", "pm", "md"] {
        if let Some(rest) = dof.strip_prefix(prefix) {
            if let Some((digit, tail)) = rest.split_once('_') {
                return format!("{digit}{prefix}_{tail}");
            }
        }
    }
    dof.to_string()
}

/// Intrinsic moment arms at neutral in hand38 and in MS-Human-700 itself, for every DoF where
/// either is at least 0.5 mm: the check that the site mapping keeps each muscle's action.
fn intrinsic_moment_arms(model: &Model, ms: &AnatomySpec) -> Result<Vec<ArmRow>> {
    let ms_model = compile(ms).map_err(|e| format!("MS-Human-700: {e}"))?;
    let arms = |m: &Model| {
        let mut data = KinematicsData::new(m);
        kinematics_at(m, &mut data, &neutral(m)).map_err(|e| e.to_string())?;
        Ok::<_, String>(data.moment_arm().clone())
    };
    let (ours, theirs) = (arms(model)?, arms(&ms_model)?);
    let mut rows = Vec::new();
    for (name, _, parts) in INTRINSIC {
        let i = model
            .muscle_id(name)
            .ok_or(format!("hand38 has no {name}"))?
            .index();
        let f_total: f64 = parts
            .iter()
            .map(|p| find(&ms.muscles, p.1).map(|m| m.f_max))
            .sum::<Result<f64>>()?;
        for j in model.joint_ids() {
            let dof = &model.joint_name()[j.index()];
            let r = ours[(j.index(), i)];
            let Some(ms_j) = ms_model.joint_id(&ms_dof_name(dof)) else {
                // The elbow and wrist DoF have other names in MS-Human-700; no intrinsic
                // muscle crosses them.
                if r.abs() < 5e-4 {
                    continue;
                }
                return Err(format!(
                    "{name} crosses {dof}, which MS-Human-700 does not name"
                ));
            };
            let mut r_ms = 0.0;
            for (_, actuator) in parts.iter() {
                let k = ms_model
                    .muscle_id(actuator)
                    .ok_or(format!("MS-Human-700 has no {actuator}"))?;
                r_ms += find(&ms.muscles, actuator)?.f_max / f_total
                    * theirs[(ms_j.index(), k.index())];
            }
            if r.abs().max(r_ms.abs()) >= 5e-4 {
                rows.push((name.to_string(), dof.clone(), r, r_ms));
            }
        }
    }
    Ok(rows)
}

/// Intrinsic l0 and lts: the fibre is at optimal length at the neutral posture, and l0 is the
/// shortest that keeps the strain within +-CALIBRATION_STRAIN over the muscle's length range,
/// taken as neutral plus the sum over DoF of each single-DoF sweep's largest shortening and
/// lengthening (an additive estimate of the combined extremes), but at least
/// MIN_FIBER_FRACTION of the neutral length. If that leaves a tendon shorter than
/// MIN_TENDON_FRACTION of the length, the tendon is set to that fraction and l0 to the rest.
fn calibrate_intrinsics(spec: &mut AnatomySpec) -> Result<Vec<CalibrationRow>> {
    let model = compile(spec).map_err(|e| e.to_string())?;
    let (ln, per_dof) = length_extremes(&model);
    let mut rows = Vec::new();
    for (name, _, _) in INTRINSIC {
        let m = model.muscle_id(name).ok_or("intrinsic missing")?.index();
        let (mut short, mut long) = (0.0, 0.0);
        for d in &per_dof {
            let (a, b) = d[m];
            short += (ln[m] - a).max(ln[m] - b).max(0.0);
            long += (a - ln[m]).max(b - ln[m]).max(0.0);
        }
        let (lmin, lmax) = (ln[m] - short, ln[m] + long);
        let mut l0 = short.max(long) / CALIBRATION_STRAIN;
        let mut branch = "strain bound";
        if l0 < MIN_FIBER_FRACTION * ln[m] {
            l0 = MIN_FIBER_FRACTION * ln[m];
            branch = "shortest fibre";
        }
        let mut lts = ln[m] - l0;
        if lts < MIN_TENDON_FRACTION * ln[m] {
            lts = MIN_TENDON_FRACTION * ln[m];
            l0 = ln[m] - lts;
            branch = "shortest tendon";
        }
        let s = spec
            .muscles
            .iter_mut()
            .find(|x| x.name == *name)
            .ok_or("intrinsic missing")?;
        s.optimal_fiber_length = l0;
        s.tendon_slack_length = lts;
        rows.push((name.to_string(), ln[m], lmin, lmax, l0, lts, branch));
    }
    Ok(rows)
}

fn sweep_report(model: &Model) -> (Vec<Vec<String>>, Vec<StrainRow>) {
    let mut data = KinematicsData::new(model);
    let q0 = neutral(model);
    let n = model.n_muscles();
    let mut spans = vec![Vec::new(); n];
    let (mut lo_s, mut hi_s) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n]);
    for j in 0..model.n_dof() {
        let [lo, hi] = model.joint_range()[j];
        let mut spanned = vec![false; n];
        for k in 0..9 {
            let mut q = q0.clone();
            q[j] = lo + (hi - lo) * k as f64 / 8.0;
            kinematics_at(model, &mut data, &q).expect("in range");
            for m in 0..n {
                if data.moment_arm()[(j, m)].abs() > 1e-9 {
                    spanned[m] = true;
                }
                let strain = (data.muscle_length()[m] - model.muscle_tendon_slack_length()[m])
                    / model.muscle_optimal_fiber_length()[m]
                    - 1.0;
                lo_s[m] = lo_s[m].min(strain);
                hi_s[m] = hi_s[m].max(strain);
            }
        }
        for m in 0..n {
            if spanned[m] {
                spans[m].push(model.joint_name()[j].clone());
            }
        }
    }
    let rows = (0..n)
        .map(|m| (model.muscle_name()[m].clone(), lo_s[m], hi_s[m]))
        .collect();
    (spans, rows)
}

/// de Leva (1996) segment parameters for males (mass fraction, CoM fraction from the proximal
/// joint, radii of gyration sagittal/transverse/longitudinal as fractions of segment length).
fn de_leva(shared: &Path, segment: &str) -> Result<(f64, f64, [f64; 3])> {
    let path = shared.join("anthropometry/de_leva_1996_upper_limb.tsv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let row = text
        .lines()
        .find(|l| l.split('\t').next() == Some(segment))
        .ok_or(format!("de Leva table has no {segment}"))?;
    let c: Vec<f64> = row
        .split('\t')
        .skip(3)
        .map(|v| v.parse().unwrap_or(f64::NAN))
        .collect();
    // Columns: Mass F, Mass M, CM F, CM M, Rg Sag F, M, Rg Trans F, M, Rg Long F, M (percent).
    Ok((
        c[1] / 100.0,
        c[3] / 100.0,
        [c[5] / 100.0, c[7] / 100.0, c[9] / 100.0],
    ))
}

/// Replaces every body's inertia. The forearm (de Leva) is split equally between ulna and
/// radius; the hand's de Leva mass is split over the palm (a box on the lunate, which carries the
/// rigid carpals and metacarpals 2-5) and 14 moving bones (the thumb metacarpal and the
/// phalanges: cylinders of assumed diameters) in proportion to volume.
fn set_inertia(
    spec: &mut AnatomySpec,
    shared: &Path,
    notes: &mut Vec<String>,
) -> Result<Vec<InertiaRow>> {
    let model = compile(&AnatomySpec {
        operations: Vec::new(),
        muscles: Vec::new(),
        ..spec.clone()
    })
    .map_err(|e| e.to_string())?;
    let mut data = KinematicsData::new(&model);
    forward(&model, &mut data, &neutral(&model)).map_err(|e| e.to_string())?;
    let world = |b: &str| data.body_xpos()[model.body_id(b).expect("body").index()];
    let rot = |b: &str| data.body_xrot()[model.body_id(b).expect("body").index()];
    let site_world = |s: &str| data.site_xpos()[model.site_id(s).expect("site").index()];
    for b in spec.bodies.iter_mut() {
        b.inertial = None;
    }
    let mut rows = Vec::new();
    let mut set = |spec: &mut AnatomySpec,
                   body: &str,
                   segment: &str,
                   mass: f64,
                   com_world: Vector3<f64>,
                   axis_world: Vector3<f64>,
                   moments: [f64; 3]| {
        let r = rot(body);
        let com = r.transpose() * (com_world - world(body));
        let axis = r.transpose() * axis_world;
        let orientation = UnitQuaternion::rotation_between(&Vector3::z(), &axis)
            .unwrap_or_else(UnitQuaternion::identity);
        let b = spec
            .bodies
            .iter_mut()
            .find(|x| x.name == body)
            .expect("body");
        b.inertial = Some(Inertial::Principal {
            mass,
            com: com.into(),
            moments,
            orientation: [orientation.w, orientation.i, orientation.j, orientation.k],
        });
        rows.push((
            body.to_string(),
            segment.to_string(),
            mass,
            com.into(),
            moments,
        ));
    };

    // Forearm: elbow joint centre (ulna origin) to wrist joint centre (lunate origin).
    let (ff, fcm, frg) = de_leva(shared, "Forearm")?;
    let (ejc, wjc) = (world("ulna"), world("lunate"));
    let fl = (wjc - ejc).norm();
    let fm = ff * BODY_MASS_KG;
    let fcom = ejc + (wjc - ejc) * fcm;
    let fmom = |m: f64| {
        [
            m * (frg[0] * fl).powi(2),
            m * (frg[1] * fl).powi(2),
            m * (frg[2] * fl).powi(2),
        ]
    };
    set(
        spec,
        "ulna",
        "forearm (half)",
        fm / 2.0,
        fcom,
        wjc - ejc,
        fmom(fm / 2.0),
    );
    set(
        spec,
        "radius",
        "forearm (half)",
        fm / 2.0,
        fcom,
        wjc - ejc,
        fmom(fm / 2.0),
    );
    notes.push(format!(
        "forearm: de Leva male 1.62% of 75 kg = {fm:.3} kg, length EJC-WJC {:.1} mm (MyoArm), CoM at {:.2}% from the elbow, radii of gyration {:.1}/{:.1}/{:.1}% (sagittal/transverse/longitudinal); split equally between ulna and radius",
        fl * 1e3, fcm * 100.0, frg[0] * 100.0, frg[1] * 100.0, frg[2] * 100.0
    ));

    // Hand: palm box and bone cylinders, mass by volume.
    let (hf, _, _) = de_leva(shared, "Hand")?;
    let hand_mass = hf * BODY_MASS_KG;
    let mcp = |n: u32| world(&format!("proxph{n}"));
    let palm_len = (mcp(3) - wjc).norm();
    let palm_width = (mcp(2) - mcp(5)).norm() + PALM_WIDTH_MARGIN;
    let palm_thick = PALM_THICKNESS;
    // (body, segment, start, end, diameter)
    type Bone = (String, String, Vector3<f64>, Vector3<f64>, f64);
    let mut bones: Vec<Bone> = Vec::new();
    bones.push((
        "firstmc".into(),
        "thumb metacarpal".into(),
        world("firstmc"),
        world("proximal_thumb"),
        0.020,
    ));
    bones.push((
        "proximal_thumb".into(),
        "thumb proximal phalanx".into(),
        world("proximal_thumb"),
        world("distal_thumb"),
        0.018,
    ));
    bones.push((
        "distal_thumb".into(),
        "thumb distal phalanx".into(),
        world("distal_thumb"),
        site_world("THtip"),
        0.016,
    ));
    let tips = ["IFtip", "MFtip", "RFtip", "LFtip"];
    for n in 2..=5u32 {
        let scale = if n == 5 { 0.85 } else { 1.0 };
        bones.push((
            format!("proxph{n}"),
            format!("finger {n} proximal phalanx"),
            world(&format!("proxph{n}")),
            world(&format!("midph{n}")),
            0.018 * scale,
        ));
        bones.push((
            format!("midph{n}"),
            format!("finger {n} middle phalanx"),
            world(&format!("midph{n}")),
            world(&format!("distph{n}")),
            0.016 * scale,
        ));
        bones.push((
            format!("distph{n}"),
            format!("finger {n} distal phalanx"),
            world(&format!("distph{n}")),
            site_world(tips[n as usize - 2]),
            0.014 * scale,
        ));
    }
    let palm_volume = palm_len * palm_width * palm_thick;
    let volumes: Vec<f64> = bones
        .iter()
        .map(|(_, _, a, b, d)| std::f64::consts::PI * (d / 2.0).powi(2) * (b - a).norm())
        .collect();
    let total_volume = palm_volume + volumes.iter().sum::<f64>();
    let palm_mass = hand_mass * palm_volume / total_volume;
    let long = mcp(3) - wjc;
    let across = (mcp(2) - mcp(5)) - long.normalize() * (mcp(2) - mcp(5)).dot(&long.normalize());
    // Box moments about its centre: axes (across, thickness, along); the cylinder helper below
    // uses z along the bone, so build the palm's principal frame explicitly.
    let ex = across.normalize();
    let ez = long.normalize();
    let ey = ez.cross(&ex);
    let r_lunate = rot("lunate");
    let palm_rot = Matrix3::from_columns(&[ex, ey, ez]);
    let q_local = UnitQuaternion::from_matrix(&(r_lunate.transpose() * palm_rot));
    let palm_com = r_lunate.transpose() * (wjc + long * 0.5 - wjc);
    let m = palm_mass;
    let palm_moments = [
        m * (palm_thick.powi(2) + palm_len.powi(2)) / 12.0,
        m * (palm_width.powi(2) + palm_len.powi(2)) / 12.0,
        m * (palm_width.powi(2) + palm_thick.powi(2)) / 12.0,
    ];
    if let Some(b) = spec.bodies.iter_mut().find(|x| x.name == "lunate") {
        b.inertial = Some(Inertial::Principal {
            mass: m,
            com: palm_com.into(),
            moments: palm_moments,
            orientation: [q_local.w, q_local.i, q_local.j, q_local.k],
        });
    }
    let palm_row: InertiaRow = (
        "lunate".into(),
        "palm (carpals, metacarpals 2-5)".into(),
        m,
        palm_com.into(),
        palm_moments,
    );
    for ((body, segment, a, b, d), v) in bones.iter().zip(&volumes) {
        let mass = hand_mass * v / total_volume;
        let len = (b - a).norm();
        let r = d / 2.0;
        let transverse = mass * (3.0 * r * r + len * len) / 12.0;
        set(
            spec,
            body,
            segment,
            mass,
            (a + b) * 0.5,
            b - a,
            [transverse, transverse, mass * r * r / 2.0],
        );
    }
    rows.insert(2, palm_row);
    notes.push(format!(
        "hand: de Leva male 0.61% of 75 kg = {hand_mass:.4} kg, split by volume over the palm (a box {:.0} x {:.0} x {:.0} mm: wrist centre to 3rd MCP, 2nd-5th MCP distance + {:.0} mm, an assumed {:.0} mm thickness) and 14 cylinders (thumb metacarpal and phalanges, joint to joint or to the tip site; assumed diameters: thumb 20/18/16 mm, fingers 18/16/14 mm, little finger 85% of those)",
        palm_len * 1e3, palm_width * 1e3, palm_thick * 1e3, PALM_WIDTH_MARGIN * 1e3, palm_thick * 1e3
    ));
    Ok(rows)
}

/// Added to the 2nd-5th MCP distance for the palm's width [m] (the metacarpal heads' own half
/// widths at either side).
const PALM_WIDTH_MARGIN: f64 = 0.02;
/// Assumed palm thickness [m].
const PALM_THICKNESS: f64 = 0.03;

/// The model README with its generated hand38 section replaced (or appended).
#[allow(clippy::too_many_arguments)]
fn readme_with_tables(repo: &Path, h38: &Assembled, h42: &Assembled) -> Result<String> {
    let (model, roles, spans, calibration, strains, intrinsic_arms, inertia, notes) = (
        &h38.model,
        &h38.roles,
        &h38.spans,
        &h38.calibration,
        &h38.strain_rows,
        &h38.intrinsic_arms,
        &h38.inertia_rows,
        &h38.notes,
    );
    let path = repo.join("fixtures/models/README.md");
    let old = std::fs::read_to_string(&path).map_err(|e| e.to_string())?;
    let (begin, end) = (
        "<!-- hand38:begin (generated by cargo xtask build-model) -->",
        "<!-- hand38:end -->",
    );
    let mut s = String::new();
    let _ = writeln!(s, "{begin}");
    let _ = writeln!(s, "\n### Muscles ({})\n", model.n_muscles());
    let _ = writeln!(s, "| muscle | role | DoF spanned | f_max [N] | l0 [mm] | lts [mm] | pennation [deg] | source |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for m in model.muscle_ids() {
        let i = m.index();
        let name = &model.muscle_name()[i];
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {} |",
            roles.get(name).map(String::as_str).unwrap_or(""),
            spans[i].join(", "),
            model.muscle_f_max()[i],
            model.muscle_optimal_fiber_length()[i] * 1e3,
            model.muscle_tendon_slack_length()[i] * 1e3,
            model.muscle_pennation()[i].to_degrees(),
            model.muscle_source()[i]
        );
    }
    let _ = writeln!(s, "\n### Intrinsic calibration\n");
    let _ = writeln!(s, "Rule: the fibre is at optimal length at the neutral posture; l0 is the shortest that keeps the strain within +-{CALIBRATION_STRAIN} over the muscle's length range (neutral, plus the sum over DoF of each single-DoF sweep's largest shortening and lengthening), but at least {:.0}% of the neutral length (\"shortest fibre\": intrinsic hand muscles are mostly belly); if that leaves a tendon shorter than {:.0}% of the neutral length, the tendon gets that length and l0 the rest (\"shortest tendon\"). No source found here gives intrinsic fibre and tendon slack lengths in these models' geometry, so this rule stands in for Jacobson et al. 1992-style measurements.\n", MIN_FIBER_FRACTION * 100.0, MIN_TENDON_FRACTION * 100.0);
    let _ = writeln!(
        s,
        "| muscle | L neutral [mm] | L range [mm] | l0 [mm] | lts [mm] | branch |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (n, ln, lo, hi, l0, lts, b) in calibration {
        let _ = writeln!(
            s,
            "| {n} | {:.1} | {:.1}-{:.1} | {:.1} | {:.1} | {b} |",
            ln * 1e3,
            lo * 1e3,
            hi * 1e3,
            l0 * 1e3,
            lts * 1e3
        );
    }
    let _ = writeln!(
        s,
        "\n### Intrinsic moment arms at neutral: hand38 against MS-Human-700\n"
    );
    let _ = writeln!(s, "Each intrinsic muscle's moment arms in hand38 beside the same muscle's in MS-Human-700 itself (its own bones and joint axes, all joints at 0 clipped into range; a muscle of two heads is the force-weighted sum, as its slips are in hand38), for every DoF where either exceeds 0.5 mm. Both computed by manus's kinematics. They differ where the two models' joints differ: MS-Human's MCP4 and MCP5 centres lie 5 and 13 mm from MyoArm's and its MCP axes are its own; its thumb has the two CMC joints in the other order (its cmc_abduction is the first joint, hand38's cmc_flexion) and its mp_flexion axis reversed, so the thumb rows compare different coordinates of the same path.\n");
    let _ = writeln!(s, "| muscle | DoF | hand38 [mm] | MS-Human-700 [mm] |");
    let _ = writeln!(s, "|---|---|---|---|");
    for (m, dof, ours, theirs) in intrinsic_arms {
        let _ = writeln!(
            s,
            "| {m} | {dof} | {:.2} | {:.2} |",
            ours * 1e3,
            theirs * 1e3
        );
    }
    let _ = writeln!(s, "\n### Fibre strain over the single-DoF sweeps\n");
    let _ = writeln!(s, "Strain at full activation, (L - lts)/l0 - 1, over 9 angles of each DoF's range with the others neutral. Muscles outside [-0.5, 0.5] (the paper's operating range) are listed with the range they reach:\n");
    let mut any = false;
    for (n, lo, hi) in strains {
        if *lo < -0.5 || *hi > 0.5 {
            any = true;
            let _ = writeln!(s, "- {n}: {lo:.2} to {hi:.2}");
        }
    }
    if !any {
        let _ = writeln!(s, "- none");
    }
    let _ = writeln!(s, "\n### Segment inertia (75 kg male)\n");
    for n in notes {
        let _ = writeln!(s, "- {n}");
    }
    let _ = writeln!(
        s,
        "\n| body | segment | mass [g] | CoM in body frame [mm] | principal moments [kg m^2] |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for (b, seg, m, c, mo) in inertia {
        let _ = writeln!(
            s,
            "| {b} | {seg} | {:.2} | {:.1}, {:.1}, {:.1} | {:.2e}, {:.2e}, {:.2e} |",
            m * 1e3,
            c[0] * 1e3,
            c[1] * 1e3,
            c[2] * 1e3,
            mo[0],
            mo[1],
            mo[2]
        );
    }
    s.push_str(&crate::model::tables::readme_tables(h38, h42)?);
    let _ = writeln!(s, "\n{end}");
    Ok(match (old.find(begin), old.find(end)) {
        (Some(a), Some(b)) => format!("{}{}{}", &old[..a], s.trim_end(), &old[b + end.len()..]),
        _ => format!("{}\n{}\n", old.trim_end(), s.trim_end()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed hand38.ron and its README tables are what the builder makes from the
    /// sources (so the default model is reproducible). Needs ../shared/data; skips without it.
    #[test]
    fn committed_hand38_is_what_build_model_makes() {
        let repo = repo();
        if !repo.join("../shared/data").is_dir() {
            eprintln!("skipped: ../shared/data is not beside the checkout, so hand38 cannot be rebuilt here");
            return;
        }
        let built = build(&repo).unwrap();
        for (file, text) in [
            ("fixtures/models/hand38.ron", &built.hand38),
            ("fixtures/models/hand42.ron", &built.hand42),
            ("fixtures/models/README.md", &built.readme),
        ] {
            let committed = std::fs::read_to_string(repo.join(file)).unwrap();
            assert!(
                *text == committed,
                "{file} is stale: run `cargo xtask build-model`"
            );
        }
    }
}
