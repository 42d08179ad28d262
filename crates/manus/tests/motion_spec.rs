//! Motions: the fixtures against imported MyoArm (hand38's DoF), the minimum-jerk sampling,
//! and errors that name what is wrong.

mod support;

use support::repo;

use manus::anatomy::mjcf::{import_file, MjcfOptions};
use manus::anatomy::{compile, Model};
use manus::input::motion::{Motion, MotionFault, MotionSpec};
use manus::kinematics::{forward, inverse_dynamics, DynamicsData, ExternalLoad, KinematicsData};
use nalgebra::Vector3;

const DOFS: [&str; 24] = manus::anatomy::HAND24_DOFS;

fn myoarm() -> Model {
    let options = MjcfOptions {
        keep_joints: Some(DOFS.iter().map(|s| s.to_string()).collect()),
        ..MjcfOptions::default()
    };
    let path = repo().join("fixtures/mjcf/myoarm/myoarm_manus.xml");
    compile(&import_file(&path, &options).unwrap().spec).unwrap()
}

fn spec(name: &str) -> MotionSpec {
    let text = std::fs::read_to_string(repo().join("fixtures/motions").join(format!("{name}.ron")))
        .unwrap();
    MotionSpec::from_ron(&text).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn the_fixtures_fit_the_24_dof_and_have_their_durations() {
    let model = myoarm();
    for (name, duration, frames) in [
        ("open-close", 2.0, 201),
        ("pinch", 2.0, 201),
        ("writing", 3.0, 301),
        ("shaving", 4.5, 451),
    ] {
        let motion = Motion::compile(&spec(name), &model).unwrap_or_else(|e| panic!("{e}"));
        assert!((motion.duration() - duration).abs() < 1e-12, "{name}");
        assert_eq!(motion.n_frames(), frames, "{name}");
        assert_eq!(motion.dt(), 0.01);
        // Base posture: elbow at 90 deg, forearm mid-prone, wrist neutral (open-close, pinch).
        let mut s = motion.new_sample();
        motion.sample_frame(0, &mut s);
        let j = |n: &str| model.joint_id(n).unwrap().index();
        assert!(
            (s.q[j("elbow_flexion")] - std::f64::consts::FRAC_PI_2).abs() < 1e-12,
            "{name}"
        );
        assert_eq!(s.q[j("pro_sup")], 0.0);
    }
    // The paper's phases: closed at the end of the closing, open again at the end.
    let motion = Motion::compile(&spec("open-close"), &model).unwrap();
    let mut s = motion.new_sample();
    motion.sample(1.0, &mut s);
    let mcp2 = model.joint_id("mcp2_flexion").unwrap().index();
    assert!((s.q[mcp2] - 80f64.to_radians()).abs() < 1e-12);
    motion.sample(2.0, &mut s);
    assert_eq!(s.q[mcp2], 0.0);
}

#[test]
fn samples_are_smooth_and_their_derivatives_are_exact() {
    let model = myoarm();
    for name in ["open-close", "pinch", "writing", "shaving"] {
        let motion = Motion::compile(&spec(name), &model).unwrap();
        let (mut a, mut b, mut c) = (
            motion.new_sample(),
            motion.new_sample(),
            motion.new_sample(),
        );
        let h = 1e-6;
        let mut t = 0.013;
        while t < motion.duration() - 0.01 {
            motion.sample(t - h, &mut a);
            motion.sample(t, &mut b);
            motion.sample(t + h, &mut c);
            for j in 0..model.n_dof() {
                let qd = (c.q[j] - a.q[j]) / (2.0 * h);
                let qdd = (c.qd[j] - a.qd[j]) / (2.0 * h);
                // Central differences of a quintic: error O(h^2 q''') <~ 1e-8 here.
                assert!(
                    (qd - b.qd[j]).abs() < 1e-6,
                    "{name} t {t} dof {j}: {qd} vs {}",
                    b.qd[j]
                );
                assert!(
                    (qdd - b.qdd[j]).abs() < 1e-4 * (1.0 + b.qdd[j].abs()),
                    "{name} t {t} dof {j}"
                );
            }
            t += 0.0371;
        }
        // Velocity and acceleration vanish where the movement stops (minimum jerk), and not
        // at a posture it passes through (a via-point).
        let spec = spec(name);
        for (phase, &t) in spec.phases.iter().zip(&motion.phase_starts()[1..]) {
            motion.sample(t, &mut b);
            let at_rest = b.qd.iter().chain(&b.qdd).all(|v| v.abs() < 1e-9);
            assert_eq!(at_rest, !phase.through, "{name} at {t} ({})", phase.name);
        }
    }
}

#[test]
fn the_hand_closes_and_opens_in_one_stroke_each() {
    // The paper's closing 1-2-3 and opening 4-5-6 (section 3.2) are one movement each: the
    // hand passes through the intermediate postures and stops only closed and open.
    let model = myoarm();
    let mcp2 = model.joint_id("mcp2_flexion").unwrap().index();
    for name in ["open-close", "pinch"] {
        let motion = Motion::compile(&spec(name), &model).unwrap();
        let mut s = motion.new_sample();
        let starts = motion.phase_starts();
        for (k, expect_moving) in [
            (2, true),
            (3, true),
            (4, false),
            (5, true),
            (6, true),
            (7, false),
        ] {
            motion.sample(starts[k], &mut s);
            assert_eq!(
                s.qd[mcp2].abs() > 0.1,
                expect_moving,
                "{name} at {}",
                starts[k]
            );
        }
    }
}

#[test]
fn the_pinch_contact_ramps_on_and_inverse_dynamics_runs_every_frame() {
    let model = myoarm();
    let motion = Motion::compile(&spec("pinch"), &model).unwrap();
    let mut s = motion.new_sample();
    let mut kin = KinematicsData::new(&model);
    let mut dy = DynamicsData::new(&model);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut peak = 0.0f64;
    for k in 0..motion.n_frames() {
        motion.sample_frame(k, &mut s);
        let ExternalLoad::Contact { force, .. } = s.loads[0] else {
            panic!("expected the contact load")
        };
        peak = peak.max(force);
        forward(&model, &mut kin, &s.q).unwrap();
        inverse_dynamics(&model, &kin, &mut dy, &s.qd, &s.qdd, &g, &s.loads).unwrap();
        assert!(dy.torque().iter().all(|t| t.is_finite()));
    }
    assert!((peak - 5.0).abs() < 1e-9, "{peak}");
}

#[test]
fn a_motion_that_does_not_fit_reports_every_fault() {
    let model = myoarm();
    let mut bad = spec("open-close");
    bad.postures
        .get_mut("close_1")
        .unwrap()
        .insert("wrist_bend".into(), 10.0);
    bad.postures
        .get_mut("close_2")
        .unwrap()
        .insert("mcp2_flexion".into(), 120.0);
    bad.phases[1].to = "clenched".into();
    bad.phases[2].duration = 0.0;
    let err = Motion::compile(&bad, &model).unwrap_err();
    assert_eq!(err.faults.len(), 4, "{err}");
    assert!(
        matches!(err.faults[0], MotionFault::UnknownDof { ref dof, .. } if dof == "wrist_bend")
    );
    let text = err.to_string();
    for needle in ["wrist_bend", "mcp2_flexion = 120", "clenched", "duration"] {
        assert!(text.contains(needle), "no `{needle}` in: {text}");
    }
    // The two-link test model has none of the hand's DoF.
    let two_link = manus::anatomy::load(&repo().join("fixtures/models/test/two_link_finger.ron"))
        .unwrap()
        .1;
    let err = Motion::compile(&spec("open-close"), &two_link).unwrap_err();
    assert!(err.to_string().contains("elbow_flexion"));
}

#[test]
fn a_motion_of_absurdly_many_frames_is_refused_not_allocated() {
    // Found by `cargo xtask fuzz motion`: dt = 1e-12 s over 10 s asked for 1e13 frames and the
    // allocation aborted the process. Now a named fault.
    let model = manus::anatomy::default_model();
    let text = r#"(name: "long", dt: 1e-12, postures: {"a": {}}, phases: [(name: "p", to: "a", duration: 10.0)])"#;
    let spec = MotionSpec::from_ron(text).unwrap();
    let err = Motion::compile(&spec, &model).unwrap_err();
    assert!(
        err.faults
            .iter()
            .any(|f| matches!(f, MotionFault::TooManyFrames { .. })),
        "{err:?}"
    );
}

#[test]
fn a_phase_too_short_to_interpolate_is_refused() {
    // Found by `cargo xtask fuzz motion`: a phase of 1e-320 s gave NaN postures at frame 160.
    let model = manus::anatomy::default_model();
    let text = r#"(name: "m", postures: {"a": {}}, phases: [(name: "p", to: "a", duration: 0.5), (name: "blink", to: "a", duration: 1e-320)])"#;
    let err = Motion::compile(&MotionSpec::from_ron(text).unwrap(), &model).unwrap_err();
    assert!(
        err.faults
            .iter()
            .any(|f| matches!(f, MotionFault::TooShort { .. })),
        "{err:?}"
    );
}
