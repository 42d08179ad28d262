//! The default model's finger passive moments add up to the in-vivo curves they come from.
//!
//! Kamper, Hornby & Rymer 2002 (J Biomech 35:1581, table 2, read in the transcription in
//! ../shared/data/finger_mechanics/) measured the index finger's whole passive moment in vivo,
//! passive muscle force included, sweeping one joint with the wrist neutral and the others
//! fixed. The default bounds make hand38's muscles carry their own passive force, so what the
//! model applies along such a sweep is its joint elements and bands plus every muscle's passive
//! force (a = 0) times its moment arm. That sum must be Kamper's curve: counting the muscles'
//! passive force twice (at the index MCP that would be 22.6 mN m on top of Kamper's 29 at 0
//! deg) fails here. The coefficients below are the source's, independent of the builder
//! (xtask/src/model/passive.rs), which derives the model's elements from them.

use manus::anatomy::{builtin_spec, compile, Model};
use manus::kinematics::passive::passive_torques;
use manus::kinematics::{kinematics_at, KinematicsData};
use manus::muscle::MuscleConstants;

/// Kamper et al. 2002 table 2, index: c0..c3 [N m, q in rad, + flexion].
const MCP: [f64; 4] = [0.029, -0.154, 0.145, -0.071];
const PIP: [f64; 4] = [0.015, -0.132, 0.016, 0.056];
/// The DIP's c1..c3; its c0 (transcribed -0.019, which puts the zero at -13 deg) is set so that
/// the moment vanishes at the paper's stated 7 deg rest angle, as the model README says.
const DIP_SHAPE: [f64; 3] = [-0.052, 0.102, -0.103];

/// hand38, the default, and hand42 (hand38 and the lumbricals, whose passive force counts too).
fn models() -> Vec<Model> {
    ["hand38", "hand42"]
        .iter()
        .map(|name| compile(&builtin_spec(name).unwrap()).unwrap())
        .collect()
}

fn cubic(c: [f64; 4], q: f64) -> f64 {
    c[0] + q * (c[1] + q * (c[2] + q * c[3]))
}

fn dip() -> [f64; 4] {
    let rest = 7f64.to_radians();
    let [c1, c2, c3] = DIP_SHAPE;
    [-cubic([0.0, c1, c2, c3], rest), c1, c2, c3]
}

/// What the model applies at DoF `j` [N m, + flexion]: joint elements and bands plus the
/// muscles' passive force at a = 0.
fn model_passive_moment(model: &Model, data: &mut KinematicsData, q: &[f64], j: usize) -> f64 {
    let mut elements = vec![0.0; model.n_dof()];
    passive_torques(model, q, &vec![0.0; model.n_dof()], &mut elements);
    kinematics_at(model, data, q).unwrap();
    let muscles: f64 = manus::sim::muscle_params(model)
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let f = p
                .state(0.0, data.muscle_length()[i], &MuscleConstants::PAPER)
                .passive_force;
            data.moment_arm()[(j, i)] * f
        })
        .sum();
    elements[j] + muscles
}

/// Kamper's sweep in the model: elbow 90 deg (the movements' base posture), everything else at
/// 0 (clipped into its range), one finger joint moved over Kamper's valid range (-10 to 60 deg).
fn sweep(model: &Model, joint: &str) -> Vec<(f64, f64)> {
    let j = model.joint_id(joint).unwrap().index();
    let mut q = model.neutral_posture();
    q[model.joint_id("elbow_flexion").unwrap().index()] = 90f64.to_radians();
    let mut data = KinematicsData::new(model);
    (-10..=60)
        .step_by(5)
        .map(|deg| {
            q[j] = f64::from(deg).to_radians();
            (q[j], model_passive_moment(model, &mut data, &q, j))
        })
        .collect()
}

/// The builder refits Kamper's curve less the muscles' passive moment as a cubic; the muscles'
/// moment is exponential in the angle, so the sum misses Kamper's curve by the fit's residual,
/// 2.4 mN m at most (the index MCP at 20 deg; fixtures/models/README.md, "Passive joint
/// moments"). 3 mN m is a tenth of the index MCP's moment at 0 deg.
const FIT_RESIDUAL: f64 = 3e-3;

#[test]
fn the_index_finger_applies_kampers_in_vivo_curves_passive_muscle_force_included() {
    for model in models() {
        for (joint, c) in [
            ("mcp2_flexion", MCP),
            ("pm2_flexion", PIP),
            ("md2_flexion", dip()),
        ] {
            for (q, got) in sweep(&model, joint) {
                let want = cubic(c, q);
                assert!(
                    (got - want).abs() < FIT_RESIDUAL,
                    "{} {joint} at {:.0} deg: the model applies {got:.4} N m, Kamper's curve is \
                     {want:.4}",
                    model.name(),
                    q.to_degrees(),
                );
            }
        }
    }
}

/// Fingers 3-5 take the index's curves scaled to their size (an assumption the model README
/// states); whatever the scale, the model's sum along the sweep must be Kamper's curve times one
/// number per joint, which it is not if the muscles' passive force is counted on top.
#[test]
fn fingers_3_to_5_apply_kampers_curves_times_one_size_scale() {
    for model in models() {
        for n in 3..=5 {
            for (joint, c) in [
                (format!("mcp{n}_flexion"), MCP),
                (format!("pm{n}_flexion"), PIP),
                (format!("md{n}_flexion"), dip()),
            ] {
                let s = sweep(&model, &joint);
                let kamper: Vec<f64> = s.iter().map(|&(q, _)| cubic(c, q)).collect();
                let scale = s.iter().zip(&kamper).map(|(p, k)| p.1 * k).sum::<f64>()
                    / kamper.iter().map(|k| k * k).sum::<f64>();
                assert!(
                    (0.5..1.5).contains(&scale),
                    "{} {joint}: scale {scale}",
                    model.name()
                );
                for ((q, got), k) in s.iter().zip(&kamper) {
                    assert!(
                        (got - scale * k).abs() < FIT_RESIDUAL,
                        "{} {joint} at {:.0} deg: {got:.4} N m against {scale:.3} x Kamper's \
                         {k:.4}",
                        model.name(),
                        q.to_degrees()
                    );
                }
            }
        }
    }
}
