//! Identities of paths and moment arms on random models (seeded).

mod support;

use manus_anatomy::{compile, PathNode};
use manus_kinematics::{forward, muscle_paths, site_jacobian, KinematicsData};
use nalgebra::Vector3;
use proptest::prelude::*;
use support::{
    dof_moves, lengths, one_sided_slopes, random_model, random_posture, random_spec, Rng,
};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 128,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6b696e),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    /// R = -dL/dq against central differences. Where the path switches (a wrap starts, ends
    /// or changes side within the step) L has a kink and there is no derivative to compare:
    /// such (posture, DoF) pairs are detected by one-sided differences that disagree and
    /// skipped, and they must stay rare.
    #[test]
    fn moment_arms_equal_central_differences_of_length(seed in any::<u64>()) {
        let model = random_model(seed);
        let mut data = KinematicsData::new(&model);
        let mut rng = Rng::new(seed ^ 0x5eed);
        let h = 1e-6;
        let (mut compared, mut skipped) = (0, 0);
        for _ in 0..4 {
            let q = random_posture(&model, &mut rng);
            forward(&model, &mut data, &q).unwrap();
            muscle_paths(&model, &mut data);
            let r = data.moment_arm().clone();
            for j in 0..model.n_dof() {
                let (fwd, bwd) = one_sided_slopes(&model, &mut data, &q, j, h);
                for m in 0..model.n_muscles() {
                    // One-sided differences agree to O(h L'') ~ 1e-6 * 0.1 on smooth paths.
                    if (fwd[m] - bwd[m]).abs() > 1e-5 {
                        skipped += 1;
                        continue;
                    }
                    let central = 0.5 * (fwd[m] + bwd[m]);
                    // Central differences are accurate to O(h^2 L''') + O(eps L / h) ~ 1e-11.
                    prop_assert!(
                        (r[(j, m)] + central).abs() < 1e-7,
                        "dof {j} muscle {m}: analytic {} vs -dL/dq {}", r[(j, m)], -central
                    );
                    compared += 1;
                }
            }
        }
        prop_assert!(skipped * 10 <= compared + skipped, "{skipped} of {} skipped", compared + skipped);
    }

    /// The site Jacobian J = dp/dq against central differences of the site's world position,
    /// for every site of random trees with coupled joints, angle functions and moving sites;
    /// its column is zero for a DoF that does not move the site's body or the site.
    #[test]
    fn site_jacobians_equal_central_differences_of_site_positions(seed in any::<u64>()) {
        let model = random_model(seed);
        let mut data = KinematicsData::new(&model);
        let mut rng = Rng::new(seed ^ 0x1ac0b1);
        let mut jac = vec![Vector3::zeros(); model.n_dof()];
        let h = 1e-6;
        let q = random_posture(&model, &mut rng);
        forward(&model, &mut data, &q).unwrap();
        let mut analytic = Vec::new();
        for s in model.site_ids() {
            site_jacobian(&model, &data, s, &mut jac);
            analytic.push(jac.clone());
        }
        for dof in model.joint_ids() {
            let j = dof.index();
            let mut at = |d: f64| {
                let mut qj = q.clone();
                qj[j] += d;
                forward(&model, &mut data, &qj).unwrap();
                data.site_xpos().to_vec()
            };
            let (plus, minus) = (at(h), at(-h));
            for s in model.site_ids() {
                let i = s.index();
                let central = (plus[i] - minus[i]) / (2.0 * h);
                // Positions of ~0.1 m with smooth hinges and splines: truncation O(h^2 p''')
                // ~ 1e-13, rounding O(eps p / h) ~ 1e-11.
                prop_assert!(
                    (analytic[i][j] - central).norm() < 1e-8,
                    "site {i} dof {j}: analytic {:?} vs central {:?}", analytic[i][j], central
                );
                let body = model.site_body()[i];
                let own = model.site_motion()[i].as_ref().map(|m| m.joint.index());
                if !dof_moves(&model, dof, body) && own != Some(j) {
                    prop_assert!(analytic[i][j] == Vector3::zeros(), "site {i} dof {j}");
                }
            }
        }
    }

    /// A DoF that does not lie between the bodies a path touches cannot move it.
    #[test]
    fn moment_arms_vanish_off_the_path(seed in any::<u64>()) {
        let model = random_model(seed);
        let mut data = KinematicsData::new(&model);
        let q = random_posture(&model, &mut Rng::new(seed));
        forward(&model, &mut data, &q).unwrap();
        muscle_paths(&model, &mut data);
        for m in model.muscle_ids() {
            // Bodies the path touches: sites' bodies and wrapped surfaces' bodies.
            let mut bodies = Vec::new();
            // Joints that move a site of the path on its body (moving sites).
            let mut movers = Vec::new();
            for k in model.muscle_branches(m) {
                for node in model.branch_path(k) {
                    match *node {
                        // A conditional site counts whether it is on the path or not (a joint
                        // that moves only it is then not asserted: the check stays sound).
                        PathNode::Site(s) | PathNode::Conditional { site: s, .. } => {
                            bodies.push(model.site_body()[s.index()]);
                            movers.extend(model.site_motion()[s.index()].as_ref().map(|m| m.joint));
                        }
                        PathNode::Wrap { surface, .. } => bodies.push(model.surface_body()[surface.index()]),
                    }
                }
            }
            // A joint can matter only if it moves some touched body but not all of them.
            for j in model.joint_ids() {
                let moved = bodies.iter().filter(|&&b| dof_moves(&model, j, b)).count();
                // Moving every touched body is a rigid motion of the path only when the DoF
                // turns one hinge (it drives no coupled joint).
                let one_hinge = !model.coupled_driver().contains(&j);
                if !movers.contains(&j) && (moved == 0 || (moved == bodies.len() && one_hinge)) {
                    prop_assert_eq!(data.moment_arm()[(j.index(), m.index())], 0.0);
                }
            }
        }
    }

    /// Moving the whole model (the root's pose) changes neither lengths nor moment arms.
    #[test]
    fn lengths_and_moment_arms_are_invariant_to_placing_the_model(seed in any::<u64>()) {
        let spec = random_spec(seed);
        let model = compile(&spec).unwrap();
        let mut moved = spec.clone();
        let mut rng = Rng::new(seed.rotate_left(7));
        moved.bodies[0].pos = rng.vec3(1.0);
        moved.bodies[0].quat = rng.quat();
        let moved = compile(&moved).unwrap();
        let q = random_posture(&model, &mut rng);
        let (mut a, mut b) = (KinematicsData::new(&model), KinematicsData::new(&moved));
        let la = lengths(&model, &mut a, &q);
        let lb = lengths(&moved, &mut b, &q);
        for (x, y) in la.iter().zip(&lb) {
            prop_assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
        prop_assert!((a.moment_arm() - b.moment_arm()).amax() < 1e-12);
    }

    /// Reordering muscles in the spec reorders R's columns and nothing else.
    #[test]
    fn permuting_muscles_permutes_moment_arm_columns(seed in any::<u64>()) {
        let spec = random_spec(seed);
        let model = compile(&spec).unwrap();
        let mut reversed = spec.clone();
        reversed.muscles.reverse();
        let reversed = compile(&reversed).unwrap();
        let q = random_posture(&model, &mut Rng::new(seed));
        let (mut a, mut b) = (KinematicsData::new(&model), KinematicsData::new(&reversed));
        lengths(&model, &mut a, &q);
        lengths(&reversed, &mut b, &q);
        let n = model.n_muscles();
        for m in 0..n {
            prop_assert_eq!(a.muscle_length()[m], b.muscle_length()[n - 1 - m]);
            prop_assert_eq!(a.moment_arm().column(m), b.moment_arm().column(n - 1 - m));
        }
    }

    /// A muscle with slips has L = sum share_k L_k.
    #[test]
    fn slip_lengths_combine_by_share(seed in any::<u64>()) {
        let model = random_model(seed);
        let mut data = KinematicsData::new(&model);
        lengths(&model, &mut data, &random_posture(&model, &mut Rng::new(seed)));
        for m in model.muscle_ids() {
            let sum: f64 = model
                .muscle_branches(m)
                .map(|k| model.branch_share()[k.index()] * data.branch_length()[k.index()])
                .sum();
            prop_assert!((data.muscle_length()[m.index()] - sum).abs() < 1e-15);
        }
    }
}

/// The random models exercise wrapping: over many seeds, a fair share of the wraps in paths
/// are active (contact points inserted) at random postures. A random segment seldom meets a
/// small surface, so about one in six is (83 of 523 at the time of writing); without this the
/// identities above could pass on straight paths alone.
#[test]
fn random_models_do_wrap() {
    let (mut wraps, mut active) = (0, 0);
    for seed in 0..300u64 {
        let model = random_model(seed);
        let mut data = KinematicsData::new(&model);
        lengths(
            &model,
            &mut data,
            &random_posture(&model, &mut Rng::new(seed)),
        );
        for k in model.branch_ids() {
            let path = model.branch_path(k);
            // Points on the path: its sites and the conditional sites in range.
            let q = data.q();
            let sites = path
                .iter()
                .filter(|n| match n {
                    PathNode::Site(_) => true,
                    PathNode::Conditional { joint, range, .. } => {
                        (range[0]..=range[1]).contains(&q[joint.index()])
                    }
                    PathNode::Wrap { .. } => false,
                })
                .count();
            wraps += path
                .iter()
                .filter(|n| matches!(n, PathNode::Wrap { .. }))
                .count();
            active += (data.branch_points(k).len() - sites) / 2;
        }
    }
    assert!(wraps > 100, "only {wraps} wraps in the random models");
    assert!(active * 8 > wraps, "only {active} of {wraps} wraps active");
}

/// The default model's (hand38's) moment arms equal central differences of its lengths at
/// seeded random postures, except across a wrap switch (one-sided differences that disagree),
/// which must stay rare.
#[test]
fn default_model_moment_arms_equal_central_differences() {
    let model = manus_anatomy::default_model();
    let mut data = KinematicsData::new(&model);
    let mut rng = Rng::new(7);
    let (mut compared, mut skipped) = (0, 0);
    for _ in 0..10 {
        let q = random_posture(&model, &mut rng);
        lengths(&model, &mut data, &q);
        let r = data.moment_arm().clone();
        for j in 0..model.n_dof() {
            let (fwd, bwd) = one_sided_slopes(&model, &mut data, &q, j, 1e-6);
            for m in 0..model.n_muscles() {
                if (fwd[m] - bwd[m]).abs() > 1e-5 {
                    skipped += 1;
                    continue;
                }
                let central = 0.5 * (fwd[m] + bwd[m]);
                assert!((r[(j, m)] + central).abs() < 1e-7, "dof {j} muscle {m}");
                compared += 1;
            }
        }
    }
    assert!(skipped * 100 <= compared, "{skipped} skipped of {compared}");
}

/// Degenerate geometry gives finite lengths and moment arms: a site exactly on a wrap surface,
/// a segment through a sphere's centre, coincident sites, a site at a surface's centre.
#[test]
fn degenerate_paths_are_finite() {
    use manus_anatomy::{
        AnatomySpec, BodySpec, JointSpec, MuscleSpec, Shape, SiteSpec, SurfaceSpec,
    };
    let site = |name: &str, body: &str, pos: [f64; 3]| SiteSpec {
        name: name.into(),
        body: body.into(),
        pos,
        moves: None,
    };
    let muscle = |name: &str, path: Vec<PathElement>| MuscleSpec {
        name: name.into(),
        f_max: 1.0,
        optimal_fiber_length: 0.1,
        tendon_slack_length: 0.1,
        pennation: 0.0,
        ia: 1.0,
        path,
        slips: vec![],
        path_wraps: Vec::new(),
        source: "degenerate test".into(),
    };
    use manus_anatomy::PathElement;
    let s = |n: &str| PathElement::Site(n.into());
    let w = |n: &str| PathElement::Wrap {
        surface: n.into(),
        side: None,
    };
    let spec = AnatomySpec {
        operations: Vec::new(),
        coupled_joints: Vec::new(),
        passive_bands: Vec::new(),
        name: "degenerate".into(),
        description: String::new(),
        bodies: vec![
            BodySpec {
                name: "ground".into(),
                parent: None,
                pos: [0.0; 3],
                quat: [1.0, 0.0, 0.0, 0.0],
                inertial: None,
            },
            BodySpec {
                name: "arm".into(),
                parent: Some("ground".into()),
                pos: [0.0; 3],
                quat: [1.0, 0.0, 0.0, 0.0],
                inertial: None,
            },
        ],
        joints: vec![JointSpec {
            name: "hinge".into(),
            body: "arm".into(),
            axis: [0.0, 0.0, 1.0],
            pos: [0.0; 3],
            range: [-1.0, 1.0],
            damping: None,
            armature: None,
            reference: None,
            passive: None,
            function: None,
            stop: None,
            settle: None,
        }],
        sites: vec![
            site("far_left", "ground", [-0.1, 0.0, 0.0]),
            site("far_right", "arm", [0.1, 0.0, 0.0]),
            site("on_surface", "arm", [0.01, 0.0, 0.0]),
            site("centre", "arm", [0.0, 0.0, 0.0]),
            site("twin_a", "ground", [0.0, 0.05, 0.0]),
            site("twin_b", "ground", [0.0, 0.05, 0.0]),
        ],
        surfaces: vec![SurfaceSpec {
            name: "ball".into(),
            body: "arm".into(),
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            shape: Shape::Sphere { radius: 0.01 },
        }],
        muscles: vec![
            muscle(
                "through_centre",
                vec![s("far_left"), w("ball"), s("far_right")],
            ),
            muscle(
                "from_surface",
                vec![s("on_surface"), w("ball"), s("far_left")],
            ),
            muscle("from_centre", vec![s("centre"), w("ball"), s("far_left")]),
            muscle("coincident", vec![s("twin_a"), s("twin_b"), s("far_right")]),
            muscle("coincident_wrap", vec![s("twin_a"), w("ball"), s("twin_b")]),
        ],
    };
    let model = compile(&spec).unwrap();
    let mut data = KinematicsData::new(&model);
    for q in [-1.0, 0.0, 0.3, 1.0] {
        lengths(&model, &mut data, &[q]);
        for m in model.muscle_ids() {
            let l = data.muscle_length()[m.index()];
            assert!(
                l.is_finite() && l >= 0.0,
                "{}: L = {l}",
                model.muscle_name()[m.index()]
            );
        }
        assert!(
            data.moment_arm().iter().all(|r| r.is_finite()),
            "{}",
            data.moment_arm()
        );
    }
    // At q = 0 the straight path through the centre wraps half-way round the sphere either
    // way: 2 * sqrt(0.1^2 - 0.01^2) + 0.01 * (pi - 2 acos(0.1)).
    lengths(&model, &mut data, &[0.0]);
    let expected =
        2.0 * (0.01f64 - 1e-4).sqrt() + 0.01 * (std::f64::consts::PI - 2.0 * (0.1f64).acos());
    assert!((data.muscle_length()[0] - expected).abs() < 1e-12);
    // Coincident sites contribute nothing: the path is twin_b -> far_right.
    let direct: f64 = (0.1f64 * 0.1 + 0.05 * 0.05).sqrt();
    assert!((data.muscle_length()[3] - direct).abs() < 1e-15);
    assert_eq!(data.muscle_length()[4], 0.0);
}

/// The random models exercise coupled joints, conditional via points and moving sites, so that
/// the identities above (moment arms = -dL/dq by differences, torque power = energy rate, the
/// Jacobian tests in dynamics.rs) cover them: over many seeds, many coupled joints that carry
/// muscles, conditional sites both on and off the path at the random postures, and moving
/// sites on paths.
#[test]
fn random_models_have_coupled_joints_and_conditional_sites() {
    let (mut coupled, mut on, mut off, mut moving) = (0, 0, 0, 0);
    for seed in 0..300u64 {
        let model = random_model(seed);
        coupled += model.n_coupled();
        let q = random_posture(&model, &mut Rng::new(seed));
        for k in model.branch_ids() {
            for node in model.branch_path(k) {
                if let PathNode::Site(s) | PathNode::Conditional { site: s, .. } = node {
                    moving += usize::from(model.site_motion()[s.index()].is_some());
                }
                if let PathNode::Conditional { joint, range, .. } = node {
                    if (range[0]..=range[1]).contains(&q[joint.index()]) {
                        on += 1;
                    } else {
                        off += 1;
                    }
                }
            }
        }
    }
    assert!(coupled > 100, "only {coupled} coupled joints");
    assert!(moving > 300, "only {moving} moving sites on paths");
    assert!(
        on > 30 && off > 30,
        "conditional sites: {on} on the path, {off} off"
    );
}
