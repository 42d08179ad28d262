//! Settling joints (`JointSpec::settle`): a joint whose angle in a movement is nominal may come
//! to rest on a stop of its range within `within` of it; the frame is then solved at the
//! settled posture. (Its closed form on the one-hinge model is in tests/simulate.rs, beside the
//! stop's.)

mod support;

use support::trial;

use manus::anatomy::{builtin_spec, compile, default_model, Model};
use manus::input::motions::{self, TableOptions};
use manus::input::trajectory::Trajectory;
use manus::kinematics::passive::passive_torques;
use manus::kinematics::{inverse_dynamics, kinematics_at, DynamicsData, KinematicsData};
use manus::sim::simulate::{SimConfig, Simulator, Trial};
use nalgebra::Vector3;

/// The movement and its run with the default config.
fn run(model: &Model, motion: &str) -> (Trajectory, Trial) {
    let t = motions::load(motion, model, TableOptions::default()).unwrap();
    let trial = Simulator::new(model.clone(), SimConfig::default())
        .unwrap()
        .run(&t)
        .unwrap();
    (t, trial)
}

/// The direction of joint `j`'s (one) lower or upper stop's reaction.
fn stop_direction(model: &Model, j: usize) -> f64 {
    model
        .stops()
        .iter()
        .find(|s| s.joint.index() == j && !s.held)
        .map_or(0.0, |s| s.direction())
}

/// `settle: false` is the model without its settling joints, frame for frame and bit for bit
/// (the same static problem), and the settling hand38 differs from it.
#[test]
fn settling_off_is_the_model_without_settling_joints() {
    let mut spec = builtin_spec("hand38").unwrap();
    let settling: Vec<String> = spec
        .joints
        .iter()
        .filter(|j| j.settle.is_some())
        .map(|j| j.name.clone())
        .collect();
    // Each finger's DIP.
    assert_eq!(settling.len(), 4, "{settling:?}");
    let with = compile(&spec).unwrap();
    for j in &mut spec.joints {
        j.settle = None;
    }
    let without = compile(&spec).unwrap();
    let off = SimConfig {
        settle: false,
        ..SimConfig::default()
    };
    for motion in ["open-close", "pinch"] {
        let a = trial(&with, motion, off.clone());
        let b = trial(&without, motion, SimConfig::default());
        let settled = trial(&with, motion, SimConfig::default());
        let mut moved = 0;
        for ((fa, fb), fs) in a.frames.iter().zip(&b.frames).zip(&settled.frames) {
            assert_eq!(fa.force, fb.force, "{motion} t = {}", fa.time);
            assert_eq!(fa.stop_torque, fb.stop_torque, "{motion} t = {}", fa.time);
            assert!(fa.drift.iter().chain(&fa.settle_torque).all(|x| *x == 0.0));
            moved += usize::from(fs.drift.iter().any(|d| d.abs() > 1e-3));
        }
        assert!(moved > 10, "{motion}: only {moved} frames settled");
    }
}

/// On hand38's open-close and pinch: only the settling joints drift, and only onto a stop of
/// theirs that lies within their reach and takes a reaction there (the settled angle is the
/// stop's, exactly); what the drift makes is the passive moments' change between the
/// movement's posture and the settled one; and muscles, passive moments, drift, stops and
/// reserves make the torques (which are the settled posture's).
#[test]
#[allow(clippy::needless_range_loop)] // one index across the frame's per-DoF vectors
fn a_settling_joint_drifts_only_onto_a_stop_in_reach_and_the_frame_balances() {
    let model = default_model();
    let n = model.n_dof();
    for motion in ["open-close", "pinch"] {
        let (t, trial) = run(&model, motion);
        let (mut settled_frames, mut pushed) = (0, 0);
        for (k, f) in trial.frames.iter().enumerate() {
            let at = format!("{motion} t = {:.2} s", f.time);
            let settled: Vec<f64> = f.q.iter().zip(&f.drift).map(|(q, d)| q + d).collect();
            for j in 0..n {
                let d = f.drift[j];
                if d == 0.0 {
                    continue;
                }
                let name = &model.joint_name()[j];
                let w = model.joint_settle()[j].unwrap_or_else(|| panic!("{at}: {name} drifted"));
                assert!(d.abs() <= w, "{at}: {name} drifted {d} rad, beyond {w}");
                assert!(
                    model.stops().iter().any(|s| s.joint.index() == j
                        && !s.held
                        && settled[j] == s.angle
                        && f.stop_torque[j] * s.direction() >= 0.0),
                    "{at}: {name} drifted {d} rad onto no stop of its"
                );
                // The first pass put it there with a reaction; at the settled posture the
                // muscles may balance it with none (the joint rests on the plate untouched).
                pushed += usize::from(f.stop_torque[j] * stop_direction(&model, j) > 0.0);
            }
            settled_frames += usize::from(f.drift.iter().any(|d| *d != 0.0));
            let (mut at_q, mut at_settled) = (vec![0.0; n], vec![0.0; n]);
            passive_torques(&model, &f.q, &t.qd[k], &mut at_q);
            passive_torques(&model, &settled, &t.qd[k], &mut at_settled);
            for i in 0..n {
                let expected = at_settled[i] - at_q[i];
                assert!(
                    (f.settle_torque[i] - expected).abs() < 1e-12,
                    "{at}: settle torque {} at {}, passive change {expected}",
                    f.settle_torque[i],
                    model.joint_name()[i],
                );
                let made: f64 = (0..model.n_muscles())
                    .map(|m| f.moment_arm[(i, m)] * f.force[m])
                    .sum::<f64>()
                    + f.passive_torque[i]
                    + f.settle_torque[i]
                    + f.stop_torque[i]
                    + f.reserve[i];
                assert!(
                    (made - f.torque[i]).abs() < 1e-7,
                    "{at}: {} makes {made}, needs {}",
                    model.joint_name()[i],
                    f.torque[i]
                );
            }
        }
        // The fingers' DIPs reach their plates ahead of the PIPs as the hand opens and as it
        // starts closing (open-close: 16 frames), and in the pinch's straight fingers (34).
        assert!(
            settled_frames > 10,
            "{motion}: {settled_frames} frames settled"
        );
        assert!(
            pushed > 0,
            "{motion}: no plate pushes back at a settled joint"
        );
    }
}

/// A frame that settled is solved again at the settled posture, recomputed there: there the
/// forces, passive moments, stops and reserves make the inverse-dynamics torques, as on any
/// frame (to the solvers' 1e-7 N m). Checked from scratch: kinematics, moment arms, inverse
/// dynamics and passive moments at q + drift, independently of the simulator's buffers.
#[test]
#[allow(clippy::needless_range_loop)] // one index across the frame's per-DoF vectors
fn the_settled_posture_balances_when_recomputed_there() {
    let model = default_model();
    let n = model.n_dof();
    let (mut kin, mut dynamics) = (KinematicsData::new(&model), DynamicsData::new(&model));
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let mut passive = vec![0.0; n];
    let mut worst = (0.0f64, String::new());
    for motion in ["open-close", "pinch"] {
        let (t, trial) = run(&model, motion);
        for (k, f) in trial.frames.iter().enumerate() {
            let q: Vec<f64> = f.q.iter().zip(&f.drift).map(|(q, d)| q + d).collect();
            kinematics_at(&model, &mut kin, &q).unwrap();
            inverse_dynamics(
                &model,
                &kin,
                &mut dynamics,
                &t.qd[k],
                &t.qdd[k],
                &gravity,
                &t.loads[k],
            )
            .unwrap();
            passive_torques(&model, &q, &t.qd[k], &mut passive);
            for i in 0..n {
                let made: f64 = (0..model.n_muscles())
                    .map(|m| kin.moment_arm()[(i, m)] * f.force[m])
                    .sum::<f64>()
                    + passive[i]
                    + f.stop_torque[i]
                    + f.reserve[i];
                let gap = (made - dynamics.torque()[i]).abs();
                if gap > worst.0 {
                    worst = (
                        gap,
                        format!("{motion} t = {:.2} s, {}", f.time, model.joint_name()[i]),
                    );
                }
            }
        }
    }
    assert!(worst.0 < 1e-7, "{:.2e} N m at {}", worst.0, worst.1);
}
