//! Tendon-transfer surgery on hand38: what the operations do to the geometry, tensioning, the
//! procedures' effect on a movement, errors, and the operations record.

use std::collections::BTreeMap;

use manus::anatomy::surgery::{Anchor, Operation, SurgeryErrorKind, Tension, Transfer, Via};
use manus::anatomy::{compile, default_spec, AnatomySpec, Model};
use manus::input::motions::{self, TableOptions};
use manus::kinematics::{kinematics_at, KinematicsData};
use manus::muscle::MuscleConstants;
use manus::optim::RESERVE_THRESHOLD;
use manus::sim::simulate::SimConfig;
use manus::study::surgery::{self, preset, Verdict, PRESETS, RESERVE_MARGIN};

/// Seeded postures spread over every DoF's range (splitmix64).
fn postures(model: &Model, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            model
                .joint_range()
                .iter()
                .map(|&[lo, hi]| lo + (hi - lo) * next())
                .collect()
        })
        .collect()
}

struct Geometry {
    r: nalgebra::DMatrix<f64>,
    length: Vec<f64>,
}

fn geometry(model: &Model, q: &[f64]) -> Geometry {
    let mut data = KinematicsData::new(model);
    kinematics_at(model, &mut data, q).expect("posture in range");
    Geometry {
        r: data.moment_arm().clone(),
        length: data.muscle_length().to_vec(),
    }
}

fn arm(model: &Model, g: &Geometry, dof: &str, muscle: &str) -> f64 {
    let j = model.joint_id(dof).expect(dof).index();
    let m = model.muscle_id(muscle).expect(muscle).index();
    g.r[(j, m)]
}

fn eip_to_epl() -> (AnatomySpec, Model, AnatomySpec, Model) {
    let original = default_spec();
    let p = preset("eip-to-epl").expect("preset");
    let transferred = surgery::operate(&original, &p.operations).expect("the transfer applies");
    let (a, b) = (compile(&original).unwrap(), compile(&transferred).unwrap());
    (original, a, transferred, b)
}

/// The donor follows EPL's path from the wrist on, so across the thumb's MP and IP joints it is
/// EPL's path exactly: equal moment arms at every posture (the same floating-point operations
/// on the same sites), and nothing left on the index finger.
#[test]
fn after_eip_to_epl_the_donor_has_epls_thumb_moment_arms_and_leaves_the_index() {
    let (_, original, _, transferred) = eip_to_epl();
    let index = [
        "mcp2_flexion",
        "mcp2_abduction",
        "pm2_flexion",
        "md2_flexion",
    ];
    for q in postures(&original, 25, 0x7472_616e_7366_6572) {
        let (a, b) = (geometry(&original, &q), geometry(&transferred, &q));
        for dof in ["ip_flexion", "mp_flexion"] {
            let epl = arm(&original, &a, dof, "EPL");
            let eip = arm(&transferred, &b, dof, "EIP");
            assert!(epl.abs() > 1e-4, "EPL acts on {dof}: {epl}");
            assert!((eip - epl).abs() <= 1e-12, "{dof}: EIP {eip} vs EPL {epl}");
        }
        for dof in index {
            assert!(arm(&original, &a, dof, "EIP").abs() > 0.0 || dof == "mcp2_abduction");
            assert_eq!(arm(&transferred, &b, dof, "EIP"), 0.0, "EIP still on {dof}");
        }
    }
}

/// Tensioning sets the tendon slack length so that the donor's fibre, at full activation, is at
/// the requested strain at the tensioning posture; elsewhere it is not.
#[test]
fn tensioning_puts_the_donor_at_the_requested_strain() {
    let original = default_spec();
    let posture = BTreeMap::from([
        ("flexion".to_string(), -30.0),
        ("ip_flexion".to_string(), 10.0),
    ]);
    let ops = [
        Operation::Transfer(Transfer::new("EIP", "EPL")),
        Operation::Tension(Tension {
            muscle: "EIP".into(),
            strain: 0.1,
            posture: posture.clone(),
        }),
    ];
    let spec = surgery::operate(&original, &ops).unwrap();
    let model = compile(&spec).unwrap();
    let m = model.muscle_id("EIP").unwrap().index();
    let p = manus::sim::muscle_params(&model)[m];
    let c = MuscleConstants::PAPER;
    let q = surgery::posture(&model, &posture).unwrap();
    let strain = p.state(1.0, geometry(&model, &q).length[m], &c).strain;
    // The slack length is computed from the same path length, so only rounding separates them.
    assert!((strain - 0.1).abs() < 1e-9, "strain {strain}");
    let q0 = manus::input::posture::neutral(&model);
    let elsewhere = p.state(1.0, geometry(&model, &q0).length[m], &c).strain;
    assert!((elsewhere - 0.1).abs() > 1e-3, "neutral strain {elsewhere}");
}

/// EPL is hand38's only extensor of the thumb IP joint. With it ruptured, every frame of the
/// thumb-extension movement whose IP torque is extension needs that torque as reserve; after
/// EIP-to-EPL none does, and the report says the function is restored.
#[test]
fn epl_rupture_needs_reserve_at_the_thumb_ip_and_the_transfer_removes_it() {
    let p = preset("eip-to-epl").unwrap();
    let models = surgery::models(&default_spec(), &p).unwrap();
    let original = compile(&models.original).unwrap();
    let t = motions::load(&p.motion, &original, TableOptions::default()).unwrap();
    let arms = surgery::run(&models, &t, &SimConfig::default()).unwrap();
    let ip = original.joint_id("ip_flexion").unwrap().index();
    let mut extension_frames = 0;
    let lesioned_model = compile(&models.lesioned).unwrap();
    let params = manus::sim::muscle_params(&lesioned_model);
    let c = manus::muscle::MuscleConstants::PAPER;
    for (lesioned, transferred) in arms[1].trial.frames.iter().zip(&arms[2].trial.frames) {
        // Nothing in the lesioned model can extend the IP, so every muscle crossing it is at its
        // least force, the passive floor of the default (muscle-model) bounds, and the reserve
        // is the torque those floors leave: the IP demand less their IP moment. Positive
        // ip_flexion is extension (MyoArm's sign).
        let floors: f64 = params
            .iter()
            .enumerate()
            .map(|(i, p)| lesioned.moment_arm[(ip, i)] * p.state(0.0, lesioned.length[i], &c).force)
            .sum();
        let unmet = lesioned.demand(ip) - floors;
        if unmet > 1e-5 {
            extension_frames += 1;
            // Up to the solver's reserve cost trade-off, 1e-6 relative at cost 1e6.
            let r = lesioned.reserve[ip];
            assert!(
                (r - unmet).abs() <= 1e-3 * unmet,
                "t = {}: reserve {r} vs unmet torque {unmet}",
                lesioned.time,
            );
        }
        // "No reserve" as the solver's status defines it: the reserve cost lets a few uN m
        // leak on frames where other DoF need reserves (up to 2e-6 N m in the original).
        assert!(
            transferred.reserve[ip].abs() < RESERVE_THRESHOLD,
            "t = {}: transferred reserve {}",
            transferred.time,
            transferred.reserve[ip]
        );
    }
    assert!(
        extension_frames > 100,
        "{extension_frames} extension frames"
    );
    let v = surgery::verdicts(&arms);
    let (_, values, verdict) = v.iter().find(|(d, _, _)| d == "ip_flexion").unwrap();
    assert_eq!(*verdict, Verdict::Restored, "{values:?}");
    assert!(values[1] > values[0] + RESERVE_MARGIN);
}

#[test]
fn every_preset_applies_to_hand38_and_changes_the_muscles_it_names() {
    let original = default_spec();
    for (name, _) in PRESETS {
        let p = preset(name).unwrap_or_else(|| panic!("{name} parses"));
        let models = surgery::models(&original, &p).unwrap_or_else(|e| panic!("{name}: {e}"));
        let lesioned = compile(&models.lesioned).unwrap();
        let transferred = compile(&models.transferred).unwrap();
        for op in &p.lesion {
            if let Operation::Disable { muscle } = op {
                assert!(lesioned.muscle_id(muscle).is_none(), "{name}: {muscle}");
                assert!(transferred.muscle_id(muscle).is_none(), "{name}: {muscle}");
            }
        }
        let q0 = manus::input::posture::neutral(&transferred);
        let (before, after) = (
            geometry(&compile(&original).unwrap(), &q0),
            geometry(&transferred, &q0),
        );
        let orig = compile(&original).unwrap();
        for (donor, _) in p.transfers() {
            let (i, k) = (
                orig.muscle_id(&donor).unwrap().index(),
                transferred.muscle_id(&donor).unwrap().index(),
            );
            let moved =
                (0..orig.n_dof()).any(|j| (before.r[(j, i)] - after.r[(j, k)]).abs() > 1e-4);
            assert!(moved, "{name}: {donor}'s moment arms did not change");
        }
        assert!(
            p.motion.is_empty() || motions::builtin(&p.motion).is_some(),
            "{name}"
        );
    }
}

/// The operated model records its operations, and applying the record to the original again
/// gives the same model, also after a RON round trip.
#[test]
fn the_operations_record_reproduces_the_operated_model() {
    let original = default_spec();
    let p = preset("radial-palsy").unwrap();
    let models = surgery::models(&original, &p).unwrap();
    let record = &models.transferred.operations;
    assert_eq!(record.len(), p.operations.len() + p.lesion.len());
    assert!(original.operations.is_empty(), "the original is untouched");
    let reread = AnatomySpec::from_ron(&models.transferred.to_ron()).unwrap();
    assert_eq!(reread, models.transferred);
    let again = surgery::operate(&original, &reread.operations).unwrap();
    assert_eq!(again, models.transferred);
}

#[test]
fn unknown_muscles_and_sites_are_errors_naming_them() {
    let original = default_spec();
    let before = original.clone();
    let transfer = |donor: &str, join: Option<Anchor>, via: Vec<Via>| {
        Operation::Transfer(Transfer {
            join,
            via,
            ..Transfer::new(donor, "EPL")
        })
    };
    let cases: Vec<(Operation, &str)> = vec![
        (transfer("EIPX", None, Vec::new()), "EIPX"),
        (
            transfer("EIP", Some(Anchor::Site("NOPE-P1".into())), Vec::new()),
            "NOPE-P1",
        ),
        (
            transfer(
                "EIP",
                None,
                vec![Via {
                    name: "no_such_pulley".into(),
                    body: None,
                    pos: None,
                }],
            ),
            "no_such_pulley",
        ),
        (
            transfer(
                "EIP",
                None,
                vec![Via {
                    name: "new_pulley".into(),
                    body: Some("no_such_bone".into()),
                    pos: Some([0.0; 3]),
                }],
            ),
            "no_such_bone",
        ),
        (
            Operation::Disable {
                muscle: "FDS9".into(),
            },
            "FDS9",
        ),
        (
            Operation::Scale {
                muscle: "EPL".into(),
                factor: 0.0,
            },
            "factor 0",
        ),
        (transfer("EDC", None, Vec::new()), "slips"),
    ];
    for (op, needle) in cases {
        let err = surgery::operate(&original, std::slice::from_ref(&op)).unwrap_err();
        let message = err.to_string();
        assert!(message.contains(needle), "{message}");
        assert!(message.contains("operation 1"), "{message}");
    }
    // A wrong site on the donor's own path is named with the muscle.
    let err = surgery::operate(
        &original,
        &[Operation::Transfer(Transfer {
            cut: Some(Anchor::Site("EPL-P3".into())),
            ..Transfer::new("EIP", "EPL")
        })],
    )
    .unwrap_err();
    assert!(
        matches!(&err.kind, SurgeryErrorKind::NotOnPath { muscle, site } if muscle == "EIP" && site == "EPL-P3"),
        "{err}"
    );
    assert_eq!(original, before, "the original model is never modified");
}

/// The other forms of a transfer: onto a named site, and through a new pulley site.
#[test]
fn transfers_onto_a_site_and_through_a_new_pulley() {
    let original = default_spec();
    let onto = surgery::operate(
        &original,
        &[Operation::Transfer(Transfer {
            attach: Some("EPL-P12".into()),
            via: vec![Via {
                name: "new_dorsal_pulley".into(),
                body: Some("firstmc".into()),
                pos: Some([0.0, -0.02, 0.01]),
            }],
            ..Transfer::new("EIP", "EPL")
        })],
    )
    .unwrap();
    let eip = onto.muscles.iter().find(|m| m.name == "EIP").unwrap();
    let names: Vec<String> = eip
        .path
        .iter()
        .map(|e| match e {
            manus::anatomy::PathElement::Site(s)
            | manus::anatomy::PathElement::Conditional { site: s, .. } => s.clone(),
            manus::anatomy::PathElement::Wrap { surface, .. } => surface.clone(),
        })
        .collect();
    assert_eq!(
        names.last().map(String::as_str),
        Some("EPL-P12"),
        "{names:?}"
    );
    assert_eq!(names[names.len() - 2], "new_dorsal_pulley");
    assert!(onto
        .sites
        .iter()
        .any(|s| s.name == "new_dorsal_pulley" && s.body == "firstmc"));
    // The pulley's name must be new.
    let clash = surgery::operate(
        &original,
        &[Operation::Transfer(Transfer {
            via: vec![Via {
                name: "EPL-P8".into(),
                body: Some("firstmc".into()),
                pos: Some([0.0; 3]),
            }],
            ..Transfer::new("EIP", "EPL")
        })],
    )
    .unwrap_err();
    assert!(
        matches!(clash.kind, SurgeryErrorKind::SiteExists { .. }),
        "{clash}"
    );
    compile(&onto).unwrap();
}

/// OpenSim's tendon-transfer tutorial on its wrist model (fixtures/opensim/wrist.osim): ECU's
/// insertion moved from the fifth metacarpal to the third along `ECU_post-surgery`'s route.
/// Cutting `ECU_pre-surgery` after its fourth point and joining `ECU_post-surgery` at its fifth
/// gives the donor `ECU_post-surgery`'s path, so its moment arms about every DoF equal that
/// muscle's at 20 seeded postures (1e-12 m). At neutral its `deviation` arm changes sign (+24.7
/// mm, ulnar deviation in this model, to -14.6 mm: radial) and its wrist extension arm grows
/// (`flexion` -6.0 to -16.6 mm), the tutorial's point.
#[test]
fn opensims_ecu_transfer_tutorial_reproduces_ecu_post_surgery() {
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/opensim/wrist.osim");
    let original = manus::anatomy::osim::import_file(&file).unwrap().spec;
    let ops = [Operation::Transfer(Transfer {
        cut: Some(Anchor::Site("ECU_pre-surgery-P4".into())),
        join: Some(Anchor::Site("ECU_post-surgery-P5".into())),
        ..Transfer::new("ECU_pre-surgery", "ECU_post-surgery")
    })];
    let model = compile(&surgery::operate(&original, &ops).unwrap()).unwrap();
    let before = compile(&original).unwrap();
    let mut worst = 0.0f64;
    for q in postures(&model, 20, 17) {
        let g = geometry(&model, &q);
        for dof in model.joint_name() {
            let d =
                arm(&model, &g, dof, "ECU_pre-surgery") - arm(&model, &g, dof, "ECU_post-surgery");
            worst = worst.max(d.abs());
        }
    }
    assert!(
        worst < 1e-12,
        "transferred ECU differs from ECU_post-surgery by {worst:e} m"
    );
    let neutral = before.neutral_posture();
    let (g0, g1) = (geometry(&before, &neutral), geometry(&model, &neutral));
    let (dev0, dev1) = (
        arm(&before, &g0, "deviation", "ECU_pre-surgery"),
        arm(&model, &g1, "deviation", "ECU_pre-surgery"),
    );
    assert!(dev0 * dev1 < 0.0, "deviation arm {dev0} -> {dev1}");
    let (ext0, ext1) = (
        arm(&before, &g0, "flexion", "ECU_pre-surgery"),
        arm(&model, &g1, "flexion", "ECU_pre-surgery"),
    );
    assert!(ext1 < ext0 && ext0 < 0.0, "flexion arm {ext0} -> {ext1}");
}

/// A transfer on a model whose paths wrap by OpenSim's rules (arm26): each part keeps its own
/// wrap objects, clipped to it. TRIlong cut after its second point and joined to TRIlat at its
/// third (the three heads share their last three points) keeps TRIlong's path: the elbow
/// cylinder over the whole path (donor's and recipient's merged), the shoulder objects over the
/// donor's part and the seam; its lengths and moment arms are the original's at 20 postures.
#[test]
fn a_transfer_keeps_each_parts_opensim_path_wraps() {
    use manus::anatomy::{PathWrapSpec, Quadrant};
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/opensim/arm26.osim");
    let original = manus::anatomy::osim::import_file(&file).unwrap().spec;
    let ops = [Operation::Transfer(Transfer {
        cut: Some(Anchor::Site("TRIlong-P2".into())),
        join: Some(Anchor::Site("TRIlat-P3".into())),
        ..Transfer::new("TRIlong", "TRIlat")
    })];
    let operated = surgery::operate(&original, &ops).unwrap();
    let tri = operated
        .muscles
        .iter()
        .find(|m| m.name == "TRIlong")
        .unwrap();
    let wrap = PathWrapSpec::new;
    assert_eq!(
        tri.path_wraps,
        [
            wrap("TRI", Quadrant::All, None),
            wrap("TRIlonghh", Quadrant::PlusZ, Some([1, 3])),
            wrap("TRIlongglen", Quadrant::PlusX, Some([1, 3])),
        ]
    );
    let (model, before) = (compile(&operated).unwrap(), compile(&original).unwrap());
    let mut worst = 0.0f64;
    for q in postures(&model, 20, 23) {
        let (g1, g0) = (geometry(&model, &q), geometry(&before, &q));
        for dof in model.joint_name() {
            worst = worst
                .max((arm(&model, &g1, dof, "TRIlong") - arm(&before, &g0, dof, "TRIlong")).abs());
        }
        let m = model.muscle_id("TRIlong").unwrap().index();
        worst = worst.max((g1.length[m] - g0.length[m]).abs());
    }
    assert!(
        worst < 1e-12,
        "the transferred TRIlong differs by {worst:e} m"
    );
}

/// The report's resting cascade (`manus model relaxed` on each model): a donor tensioned
/// slack leaves where the index comes to rest as it was; tensioned tight (fibre strain 0.4 at
/// the neutral posture), its passive pull draws the relaxed index MCP towards extension, as an
/// over-tight transfer does to a patient's resting cascade.
#[test]
fn a_tight_transfer_pulls_the_resting_cascade_and_a_slack_one_does_not() {
    let report = |strain: f64| {
        let custom = surgery::CustomTransfer {
            donor: "FDS4".into(),
            recipient: "EIP".into(),
            disable: vec!["EIP".into()],
            tension_strain: strain,
            motion: "thumb-extension".into(),
            ..surgery::CustomTransfer::default()
        };
        let p = surgery::choose(None, Some(custom)).unwrap();
        let models = surgery::models(&default_spec(), &p).unwrap();
        let original = compile(&models.original).unwrap();
        let t = motions::load(&p.motion, &original, TableOptions::default()).unwrap();
        let config = SimConfig::default();
        let arms = surgery::run(&models, &t, &config).unwrap();
        let files = surgery::study_files(&p, &arms, &config, "hand38").unwrap();
        let (_, bytes) = files.iter().find(|(n, _)| n == "report.md").unwrap();
        String::from_utf8(bytes.clone()).unwrap()
    };
    let slack = report(0.0);
    assert!(slack.contains("## The resting cascade"), "{slack}");
    assert!(
        slack.contains("leave the cascade within 0.05 deg"),
        "{slack}"
    );
    let tight = report(0.4);
    let row = tight
        .lines()
        .skip_while(|l| !l.starts_with("## The resting cascade"))
        .take_while(|l| !l.starts_with("## Reserve"))
        .find(|l| l.starts_with("| mcp2_flexion |"))
        .unwrap_or_else(|| panic!("no mcp2_flexion row in\n{tight}"));
    let deg: Vec<f64> = row
        .split('|')
        .filter_map(|c| c.trim().parse().ok())
        .collect();
    // original, lesioned (EIP removed, slack at rest: unchanged), transferred.
    assert_eq!(deg.len(), 3, "{row}");
    assert!((deg[0] - deg[1]).abs() <= 0.05, "{row}");
    assert!(deg[2] < deg[0] - 5.0, "{row}");
}
