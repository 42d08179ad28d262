//! The relaxed posture (`manus::sim::relaxed`): a closed form on the one-hinge test model, the
//! resting end of a range, hand38's fingers (and the pinch fixture's relaxed hand), and bad
//! input.

use manus::anatomy::{compile, default_model, parse, AnatomySpec, PassiveElastic, PassiveSpec};
use manus::kinematics::DEFAULT_GRAVITY;
use manus::muscle::MuscleConstants;
use manus::sim::relaxed::{
    dofs_named, passive_dofs, relaxed_posture, RelaxedError, RELAXED_TOLERANCE,
};

/// The one-hinge test model (a 1 kg arm, its centre of mass 0.15 m out along x, a hinge about
/// z with range 0..2.6 rad) without its muscle, and a linear passive element k (rest - q).
fn hinge_with_a_spring(rest: f64, k: f64) -> AnatomySpec {
    let mut spec = parse(include_str!("../../../fixtures/models/test/one_hinge.ron")).unwrap();
    spec.muscles.clear();
    spec.joints[0].passive = Some(PassiveSpec {
        elastic: PassiveElastic::Linear {
            rest,
            k_positive: k,
            k_negative: k,
        },
        damping: 0.0,
        source: "test".into(),
        only: None,
    });
    spec
}

/// Gravity along -y turns the arm towards smaller q with m g 0.15 cos q, which the spring
/// balances where k (rest - q) = m g 0.15 cos q: solved here by bisection, independently of
/// the Newton iteration.
#[test]
fn a_hinge_on_a_spring_relaxes_where_the_spring_holds_its_weight_in_closed_form() {
    let (rest, k) = (1.0, 5.0);
    let model = compile(&hinge_with_a_spring(rest, k)).unwrap();
    let weight = 1.0 * 9.81 * 0.15;
    let f = |q: f64| k * (rest - q) - weight * q.cos();
    let (mut lo, mut hi) = (0.0, rest);
    assert!(f(lo) > 0.0 && f(hi) < 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let expected = 0.5 * (lo + hi);
    let r = relaxed_posture(
        &model,
        &[0.3],
        &[0],
        [0.0, -9.81, 0.0],
        &MuscleConstants::PAPER,
    )
    .unwrap();
    // |g| < 1e-6 N m with dg/dq = -(k - weight sin q), about -4.0 N m/rad: 2.5e-7 rad.
    assert!(
        (r.q[0] - expected).abs() < 3e-7,
        "{} against {expected}",
        r.q[0]
    );
    assert!(r.residual[0].abs() < RELAXED_TOLERANCE && !r.at_limit[0]);
    assert!(r.iterations > 0);
    // Without gravity it is the spring's rest angle.
    let r = relaxed_posture(&model, &[0.3], &[0], [0.0; 3], &MuscleConstants::PAPER).unwrap();
    assert!((r.q[0] - rest).abs() < 1e-9, "{}", r.q[0]);
    // From the answer, nothing to do.
    let again = relaxed_posture(&model, &r.q, &[0], [0.0; 3], &MuscleConstants::PAPER).unwrap();
    assert_eq!(again.iterations, 0);
}

/// A spring whose rest angle lies below the range: the arm rests on the lower end, which
/// carries what the spring and its weight leave, m g 0.15 + k (0 - rest) > 0.
#[test]
fn a_hinge_pushed_past_its_range_rests_on_the_end_that_carries_it() {
    let (rest, k) = (-0.5, 5.0);
    let model = compile(&hinge_with_a_spring(rest, k)).unwrap();
    let r = relaxed_posture(
        &model,
        &[1.0],
        &[0],
        [0.0, -9.81, 0.0],
        &MuscleConstants::PAPER,
    )
    .unwrap();
    assert_eq!(r.q[0], 0.0);
    assert!(r.at_limit[0]);
    let reaction = 1.0 * 9.81 * 0.15 + k * (0.0 - rest);
    assert!((r.residual[0] - reaction).abs() < 1e-9, "{}", r.residual[0]);
}

/// hand38's fingers relax in a few Newton steps from the open hand, every free DoF balanced to
/// the tolerance, and the relaxed posture is physiological: each finger joint flexed a little
/// (the MCPs 8-14 deg, the PIPs and DIPs 0-10, Kamper et al. 2002's curves crossing zero at
/// MCP 13.4, PIP 6.7, DIP 7 deg) and, with the forearm mid-prone, sagging ulnarward
/// (negative MCP abduction) under its weight; without gravity the sag goes.
#[test]
fn hand38s_fingers_relax_to_a_slightly_flexed_cascade() {
    let model = default_model();
    let dofs = passive_dofs(&model);
    assert_eq!(dofs.len(), 16, "the four fingers' four DoF");
    let mut start = model.neutral_posture();
    let elbow = model.joint_id("elbow_flexion").unwrap().index();
    start[elbow] = 90f64.to_radians();
    let r = relaxed_posture(
        &model,
        &start,
        &dofs,
        DEFAULT_GRAVITY,
        &MuscleConstants::PAPER,
    )
    .unwrap();
    assert!(r.iterations <= 10, "{}", r.iterations);
    for (k, &j) in r.dofs.iter().enumerate() {
        let name = &model.joint_name()[j];
        let deg = r.q[j].to_degrees();
        assert!(!r.at_limit[k], "{name} rests on its range end");
        assert!(
            r.residual[k].abs() < RELAXED_TOLERANCE,
            "{name}: {}",
            r.residual[k]
        );
        if name.starts_with("mcp") && name.ends_with("_flexion") {
            assert!((8.0..14.0).contains(&deg), "{name} {deg}");
        } else if name.ends_with("_abduction") {
            assert!((-10.0..-3.0).contains(&deg), "{name} {deg}");
        } else {
            assert!((0.0..10.0).contains(&deg), "{name} {deg}");
        }
    }
    // Without gravity the sag goes, and fingers 3-5, whose muscles make no passive moment
    // along Kamper's sweeps (fixtures/models/README.md, "The index MCP's passive moment counted
    // twice"), relax where his curves cross zero: MCP 13.4, PIP 6.7, DIP 7 deg (the fixture
    // README's "Passive joint moments"; the DIP's by the stated 7 deg rest angle).
    let flat = relaxed_posture(&model, &start, &dofs, [0.0; 3], &MuscleConstants::PAPER).unwrap();
    for &j in &dofs {
        let name = &model.joint_name()[j];
        let deg = flat.q[j].to_degrees();
        if name.ends_with("_abduction") {
            assert!(deg.abs() < 0.5, "{name} {deg}");
        }
        let finger = name.chars().find(char::is_ascii_digit);
        if finger != Some('2') && name.ends_with("_flexion") {
            let kamper = match &name[..2] {
                "mc" => 13.4,
                "pm" => 6.7,
                _ => 7.0,
            };
            assert!((deg - kamper).abs() < 0.1, "{name} {deg} against {kamper}");
        }
    }
}

/// The pinch fixture starts and ends at the relaxed hand (fixtures/motions/pinch.ron, its base
/// posture): its finger angles are hand38's relaxed posture in that arm posture, rounded to
/// 0.1 deg. Relaxing them again moves none by more than the rounding (and a little for what
/// the rounding of the others changes).
#[test]
fn the_pinch_fixture_starts_at_hand38s_relaxed_hand() {
    let model = default_model();
    let spec = manus::input::motions::builtin("pinch").unwrap();
    let mut start = model.neutral_posture();
    for (name, deg) in &spec.base {
        start[model.joint_id(name).unwrap().index()] = deg.to_radians();
    }
    let dofs = passive_dofs(&model);
    for &j in &dofs {
        assert!(
            spec.base.contains_key(&model.joint_name()[j]),
            "the pinch's base posture sets {}",
            model.joint_name()[j]
        );
    }
    let r = relaxed_posture(
        &model,
        &start,
        &dofs,
        DEFAULT_GRAVITY,
        &MuscleConstants::PAPER,
    )
    .unwrap();
    for &j in &dofs {
        let moved = (r.q[j] - start[j]).to_degrees().abs();
        assert!(
            moved < 0.1,
            "{} relaxes {moved:.3} deg away from the fixture's {:.1}",
            model.joint_name()[j],
            start[j].to_degrees()
        );
    }
}

#[test]
fn bad_input_is_a_named_error() {
    let model = default_model();
    let err = dofs_named(&model, "mcp2_flexion, nope").unwrap_err();
    assert!(matches!(&err, RelaxedError::UnknownDof { name, .. } if name == "nope"));
    assert!(err.to_string().contains("mcp2_flexion"), "{err}");
    let q = model.neutral_posture();
    assert_eq!(
        relaxed_posture(&model, &q, &[], DEFAULT_GRAVITY, &MuscleConstants::PAPER).unwrap_err(),
        RelaxedError::NoDofs
    );
    let hinge =
        compile(&parse(include_str!("../../../fixtures/models/test/one_hinge.ron")).unwrap())
            .unwrap();
    assert!(passive_dofs(&hinge).is_empty());
    assert_eq!(
        relaxed_posture(
            &hinge,
            &[0.1, 0.2],
            &[0],
            DEFAULT_GRAVITY,
            &MuscleConstants::PAPER
        )
        .unwrap_err(),
        RelaxedError::WrongLength { got: 2, want: 1 }
    );
    assert!(matches!(
        relaxed_posture(
            &hinge,
            &[0.1],
            &[3],
            DEFAULT_GRAVITY,
            &MuscleConstants::PAPER
        ),
        Err(RelaxedError::UnknownDof { .. })
    ));
    assert_eq!(
        dofs_named(&model, "md2_flexion,md2_flexion").unwrap().len(),
        1
    );
    let nan = [f64::NAN];
    assert!(matches!(
        relaxed_posture(&hinge, &nan, &[0], DEFAULT_GRAVITY, &MuscleConstants::PAPER),
        Err(RelaxedError::Posture(_))
    ));
}

/// The UniBo-INAIL rest gesture of `cargo xtask validate` (fixtures/validation/
/// unibo_gestures.ron) is the relaxed hand too: its base posture is the pinch's arm posture
/// (elbow 90 deg, forearm mid-prone, wrist neutral), so its finger angles are the same relaxed
/// posture, rounded to 0.1 deg.
#[test]
fn the_unibo_rest_gesture_is_hand38s_relaxed_hand() {
    #[derive(serde::Deserialize)]
    struct Gesture {
        name: String,
        posture: std::collections::BTreeMap<String, f64>,
    }
    let gestures: Vec<Gesture> = ron::from_str(include_str!(
        "../../../fixtures/validation/unibo_gestures.ron"
    ))
    .unwrap();
    let rest = gestures.iter().find(|g| g.name == "rest").unwrap();
    let model = default_model();
    let mut start = model.neutral_posture();
    start[model.joint_id("elbow_flexion").unwrap().index()] = 90f64.to_radians();
    let dofs = passive_dofs(&model);
    let r = relaxed_posture(
        &model,
        &start,
        &dofs,
        DEFAULT_GRAVITY,
        &MuscleConstants::PAPER,
    )
    .unwrap();
    for &j in &dofs {
        let name = &model.joint_name()[j];
        let deg = rest.posture[name];
        assert!(
            (r.q[j].to_degrees() - deg).abs() < 0.06,
            "{name}: the rest gesture's {deg} against {:.2}",
            r.q[j].to_degrees()
        );
    }
}
