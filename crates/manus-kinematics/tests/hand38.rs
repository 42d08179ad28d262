//! The default model, hand38, behaves like the hand it is built from: its extrinsic moment arms
//! are MyoArm's (MuJoCo's reference numbers), every DoF can be driven both ways over its whole
//! range, and fibre strains stay in the operating range except where the model README says.

use std::collections::HashMap;
use std::path::Path;

use manus_anatomy::{default_model, Model};
use manus_kinematics::{forward, muscle_paths, KinematicsData};

fn repo() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn csv(name: &str) -> Vec<Vec<String>> {
    std::fs::read_to_string(repo().join("fixtures/reference").join(name))
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn neutral(model: &Model) -> Vec<f64> {
    model.neutral_posture()
}

fn at(model: &Model, data: &mut KinematicsData, q: &[f64]) {
    forward(model, data, q).unwrap();
    muscle_paths(model, data);
}

/// hand38 muscle -> [(MyoArm muscle, share)]: the same name, or EDC's four bellies (each the
/// sum of its finger's hood branches, `finger N ...`).
fn myoarm_parts(model: &Model, m: usize) -> Vec<(String, f64)> {
    let name = &model.muscle_name()[m];
    if name == "EDC" {
        let id = model.muscle_id("EDC").unwrap();
        return (2..=5)
            .map(|n| {
                let share: f64 = model
                    .muscle_branches(id)
                    .filter(|k| {
                        model.branch_slip()[k.index()]
                            .as_deref()
                            .is_some_and(|s| s.starts_with(&format!("finger {n} ")))
                    })
                    .map(|k| model.branch_share()[k.index()])
                    .sum();
                (format!("EDC{n}"), share)
            })
            .collect();
    }
    vec![(name.clone(), 1.0)]
}

/// The (muscle, DoF) pairs whose moment arms hand38 sets from the literature instead of MyoArm
/// (xtask/src/model/hood.rs): the long extensors at the PIP and DIP joints (the extensor mechanism),
/// and FDP3 and FDP4 at the DIP (MyoArm's arms at extension are half and 70 % of Lee et al.
/// 2015's).
fn hood_sets(muscle: &str, dof: &str) -> bool {
    (["EDC", "EIP", "EDM"].contains(&muscle) && (dof.starts_with("pm") || dof.starts_with("md")))
        || (muscle == "FDP3" && dof == "md3_flexion")
        || (muscle == "FDP4" && dof == "md4_flexion")
}

#[test]
fn extrinsic_moment_arms_equal_myoarms_in_mujoco_within_0_1_mm() {
    let model = default_model();
    let mut data = KinematicsData::new(&model);
    let neutral_rows = csv("myoarm_neutral.csv");
    let header = &neutral_rows[0];
    let reference: HashMap<&str, &Vec<String>> = neutral_rows[1..]
        .iter()
        .map(|r| (r[0].as_str(), r))
        .collect();
    at(&model, &mut data, &neutral(&model));
    let mut checked = 0;
    for m in 0..26 {
        for (k, dof) in header[2..].iter().enumerate() {
            if hood_sets(&model.muscle_name()[m], dof) {
                continue;
            }
            let j = model.joint_id(dof).unwrap().index();
            let expected: f64 = myoarm_parts(&model, m)
                .iter()
                .map(|(b, share)| share * reference[b.as_str()][2 + k].parse::<f64>().unwrap())
                .sum();
            let got = data.moment_arm()[(j, m)];
            assert!(
                (got - expected).abs() < 1e-4,
                "{} on {dof}: {got} vs {expected}",
                model.muscle_name()[m]
            );
            checked += 1;
        }
    }
    // 3 long extensors x 8 IP joints are the hood's, and FDP3's and FDP4's DIP.
    assert_eq!(checked, 26 * 24 - 3 * 8 - 2);
    // And over the single-DoF sweeps.
    let sweeps = csv("myoarm_sweeps.csv");
    let mut table: HashMap<(String, String, String), f64> = HashMap::new();
    for r in &sweeps[1..] {
        table.insert(
            (r[0].clone(), r[1].clone(), r[2].clone()),
            r[4].parse().unwrap(),
        );
    }
    let mut angles: Vec<(String, String)> = sweeps[1..]
        .iter()
        .map(|r| (r[0].clone(), r[1].clone()))
        .collect();
    angles.dedup();
    for (dof, angle) in angles {
        let j = model.joint_id(&dof).unwrap().index();
        let mut q = neutral(&model);
        q[j] = angle.parse().unwrap();
        at(&model, &mut data, &q);
        for m in 0..26 {
            if hood_sets(&model.muscle_name()[m], &dof) {
                continue;
            }
            let expected: f64 = myoarm_parts(&model, m)
                .iter()
                .map(|(b, share)| share * table[&(dof.clone(), angle.clone(), b.clone())])
                .sum();
            assert!(
                (data.moment_arm()[(j, m)] - expected).abs() < 1e-4,
                "{} {dof} {angle}",
                model.muscle_name()[m]
            );
        }
    }
}

#[test]
fn every_dof_can_be_driven_both_ways_over_its_range() {
    let model = default_model();
    let mut data = KinematicsData::new(&model);
    for j in 0..model.n_dof() {
        let [lo, hi] = model.joint_range()[j];
        for k in 0..9 {
            let mut q = neutral(&model);
            q[j] = lo + (hi - lo) * k as f64 / 8.0;
            at(&model, &mut data, &q);
            let (mut pos, mut neg) = (0.0, 0.0);
            for m in 0..model.n_muscles() {
                let r = data.moment_arm()[(j, m)];
                let f = model.muscle_f_max()[m];
                pos += r.max(0.0) * f;
                neg += (-r).max(0.0) * f;
            }
            assert!(
                pos > 0.0 && neg > 0.0,
                "{} at {:.1} deg: +{pos} / -{neg} N m",
                model.joint_name()[j],
                q[j].to_degrees()
            );
        }
    }
}

#[test]
fn strains_outside_the_operating_range_are_the_ones_the_readme_lists() {
    let model = default_model();
    let readme = std::fs::read_to_string(repo().join("fixtures/models/README.md")).unwrap();
    let listed = &readme[readme
        .find("### Fibre strain over the single-DoF sweeps")
        .unwrap()..];
    // The section ends at the next heading.
    let listed = &listed[..3 + listed[3..].find("###").unwrap()];
    let mut data = KinematicsData::new(&model);
    let n = model.n_muscles();
    let (mut lo_s, mut hi_s) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n]);
    for j in 0..model.n_dof() {
        let [lo, hi] = model.joint_range()[j];
        for k in 0..9 {
            let mut q = neutral(&model);
            q[j] = lo + (hi - lo) * k as f64 / 8.0;
            at(&model, &mut data, &q);
            for m in 0..n {
                let eps = (data.muscle_length()[m] - model.muscle_tendon_slack_length()[m])
                    / model.muscle_optimal_fiber_length()[m]
                    - 1.0;
                lo_s[m] = lo_s[m].min(eps);
                hi_s[m] = hi_s[m].max(eps);
            }
        }
    }
    for m in 0..n {
        let name = &model.muscle_name()[m];
        let outside = lo_s[m] < -0.5 || hi_s[m] > 0.5;
        let line = format!("- {name}: {:.2} to {:.2}", lo_s[m], hi_s[m]);
        assert_eq!(outside, listed.contains(&format!("- {name}:")), "{line}");
        if outside {
            assert!(
                listed.contains(&line),
                "README lists {name} with other numbers than {line}"
            );
        }
    }
}

/// hand38's and hand42's moment arms (36 and 44 tendon slips, whose shared prefixes
/// `muscle_paths` computes once) are -dL/dq by central differences at seeded postures, and each
/// branch's drawn points start at its origin and end at its insertion.
#[test]
fn moment_arms_with_shared_slip_prefixes_are_the_length_derivatives() {
    let h42 = manus_anatomy::compile(&manus_anatomy::builtin_spec("hand42").unwrap()).unwrap();
    for model in [default_model(), h42] {
        let mut data = KinematicsData::new(&model);
        let mut seed = 0x1234_5678_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..3 {
            let q: Vec<f64> = model
                .joint_range()
                .iter()
                .map(|&[lo, hi]| lo + (hi - lo) * (0.1 + 0.8 * next()))
                .collect();
            at(&model, &mut data, &q);
            let r = data.moment_arm().clone();
            for k in model.branch_ids() {
                let pts = data.branch_points(k);
                let path = model.branch_path(k);
                let site_pos = |n: &manus_anatomy::PathNode| match n {
                    manus_anatomy::PathNode::Site(s) => data.site_xpos()[s.index()],
                    _ => unreachable!(),
                };
                assert_eq!(pts[0], site_pos(&path[0]));
                assert_eq!(*pts.last().unwrap(), site_pos(path.last().unwrap()));
            }
            // h = 1e-6 rad: truncation ~1e-12 m, rounding ~1e-16 * 0.4 m / 1e-6 ~ 1e-10 m.
            let h = 1e-6;
            for j in 0..model.n_dof() {
                let mut qq = q.clone();
                qq[j] += h;
                at(&model, &mut data, &qq);
                let up = data.muscle_length().to_vec();
                qq[j] -= 2.0 * h;
                at(&model, &mut data, &qq);
                let down = data.muscle_length().to_vec();
                for m in 0..model.n_muscles() {
                    let fd = -(up[m] - down[m]) / (2.0 * h);
                    assert!(
                        (fd - r[(j, m)]).abs() < 1e-7,
                        "{} {} {}: analytic {} vs fd {fd}",
                        model.name(),
                        model.muscle_name()[m],
                        model.joint_name()[j],
                        r[(j, m)]
                    );
                }
            }
        }
    }
}

/// Each finger's DIP element is split between the joint (its hyperextension side) and the
/// band `dorsal_apparatus{n}` across the PIP (its flexion side): with the PIP at 0 deg, as in
/// Kamper's DIP sweep, the two add up to the curve they split at every DIP angle; with the DIP
/// at 0 deg and the PIP flexed, as in Kamper's PIP sweep, the band is slack and the PIP's moment
/// is its own element's; in the closed fist (PIP 88, DIP 60 deg: DIP at 2/3 of the PIP) the
/// DIP is all but free, where Kamper's curve at every PIP angle held it with 56 mN m.
#[test]
fn the_dip_band_adds_up_to_kampers_curve_with_the_pip_straight_and_slackens_as_it_flexes() {
    use manus_kinematics::passive::{elastic_torque, passive_torques};
    let model = default_model();
    let zeros = vec![0.0; model.n_dof()];
    let mut out = vec![0.0; model.n_dof()];
    let base = neutral(&model);
    for n in 2..=5 {
        let dip = model.joint_id(&format!("md{n}_flexion")).unwrap().index();
        let pip = model.joint_id(&format!("pm{n}_flexion")).unwrap().index();
        assert!(model
            .passive_bands()
            .iter()
            .any(|b| b.name == format!("dorsal_apparatus{n}")));
        let mut whole = model.joint_passive()[dip].clone().unwrap();
        whole.only = None;
        let pip_own = model.joint_passive()[pip].clone().unwrap();
        for deg in (-10..=90).step_by(5) {
            let mut q = base.clone();
            q[dip] = f64::from(deg).to_radians();
            passive_torques(&model, &q, &zeros, &mut out);
            let want = elastic_torque(&whole, q[dip]);
            assert!((out[dip] - want).abs() < 1e-15, "md{n} at {deg} deg");
        }
        for deg in (0..=90).step_by(5) {
            let mut q = base.clone();
            q[pip] = f64::from(deg).to_radians();
            passive_torques(&model, &q, &zeros, &mut out);
            let want = elastic_torque(&pip_own, q[pip]);
            assert!((out[pip] - want).abs() < 1e-15, "pm{n} at {deg} deg");
        }
        let mut q = base.clone();
        q[pip] = 88f64.to_radians();
        q[dip] = 60f64.to_radians();
        passive_torques(&model, &q, &zeros, &mut out);
        assert!(out[dip].abs() < 2e-3, "md{n} in the fist: {}", out[dip]);
        // The whole curve there: 56 mN m on the index, 34 on the little finger (digits 3-5
        // carry the index curve scaled to their size).
        assert!(elastic_torque(&whole, q[dip]) < -0.03);
    }
}
