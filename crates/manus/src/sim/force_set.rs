//! `manus model force-set`: the largest fingertip force of a finger in each direction, and the
//! feasible force set in two planes, from a linear programme over muscle forces
//! ([`manus_optim::max_along`]).
//!
//! At a posture q, with the fingertip Jacobian J (world frame), the finger's joints must carry
//! R F + tau_passive(q) = tau_gravity(q) + J^T f for a fingertip force f that the finger exerts
//! on its surroundings. Only the finger's own joints are balanced (MCP flexion and abduction,
//! PIP, DIP): the forearm, wrist and other fingers are taken as braced, as in measurements of
//! fingertip force with the wrist and hand fixed. Muscle forces lie between the muscle model's
//! bounds at the posture (passive floor to full activation). The limiting muscles are those at
//! full activation at the optimum, the limiting joints those with the largest multipliers.

use std::fmt::Write as _;

use manus_optim::{max_along, ForceSetError};
use nalgebra::{DMatrix, DVector, Vector3};

use crate::anatomy::Model;
use crate::kinematics::{
    inverse_dynamics, kinematics_at, passive_torques, site_jacobian, DynamicsData, KinematicsData,
};
use crate::muscle::MuscleConstants;

/// One plane of a fingertip force set: its name, its two axes (first to the right, second up)
/// and the largest force [N] along each direction at angle [rad] from the first axis.
#[derive(Debug, Clone, PartialEq)]
pub struct ForcePlane {
    pub name: String,
    pub axes: [String; 2],
    pub points: Vec<(f64, f64)>,
}

/// The fingertip site of each finger (MyoArm's names), thumb first.
pub const TIP_SITES: [&str; 5] = ["THtip", "IFtip", "MFtip", "RFtip", "LFtip"];

/// A force-set query that cannot be answered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ForceSetQueryError {
    #[error("finger {0} does not exist: --finger takes 2 (index) to 5 (little); the thumb's force set is not built")]
    NoSuchFinger(u8),
    #[error("the model has no fingertip site `{0}` (manus model paths lists the sites)")]
    NoTipSite(String),
    #[error("the model has no DoF `{0}`, which the finger's force set needs")]
    NoDof(String),
    #[error("the posture cannot be evaluated: {0}")]
    Posture(crate::kinematics::PostureError),
    #[error("the posture's inverse dynamics: {0}")]
    Dynamics(crate::kinematics::dynamics::DynamicsError),
}

/// The largest force along one direction.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionForce {
    pub direction: String,
    /// Unit vector in the world frame.
    pub vector: Vector3<f64>,
    /// Largest force [N], or why there is none.
    pub force: Result<f64, ForceSetError>,
    /// Muscles at full activation at the optimum.
    pub limiting_muscles: Vec<String>,
    /// The finger's DoF with the largest multipliers (most limiting first).
    pub limiting_joints: Vec<String>,
}

/// A finger's force capacity at one posture.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceSet {
    pub finger: u8,
    /// The finger's DoF balanced by the muscles.
    pub dofs: Vec<String>,
    /// Palmar, dorsal, radial, ulnar, distal, proximal.
    pub directions: Vec<DirectionForce>,
    /// The palmar-distal and palmar-radial planes, every 10 degrees (0 N where the LP has no
    /// answer).
    pub planes: Vec<ForcePlane>,
}

/// The force set of finger `finger` (2-5) of `model` at posture `q` with gravity `gravity`.
pub fn force_set(
    model: &Model,
    q: &[f64],
    finger: u8,
    gravity: [f64; 3],
    constants: &MuscleConstants,
) -> Result<ForceSet, ForceSetQueryError> {
    if !(2..=5).contains(&finger) {
        return Err(ForceSetQueryError::NoSuchFinger(finger));
    }
    let tip_name = TIP_SITES[finger as usize - 1];
    let tip = model
        .site_id(tip_name)
        .ok_or_else(|| ForceSetQueryError::NoTipSite(tip_name.to_string()))?;
    let dof = |name: String| {
        model
            .joint_id(&name)
            .map(|j| j.index())
            .ok_or(ForceSetQueryError::NoDof(name))
    };
    let dofs = [
        dof(format!("mcp{finger}_flexion"))?,
        dof(format!("mcp{finger}_abduction"))?,
        dof(format!("pm{finger}_flexion"))?,
        dof(format!("md{finger}_flexion"))?,
    ];
    let mut kin = KinematicsData::new(model);
    kinematics_at(model, &mut kin, q).map_err(ForceSetQueryError::Posture)?;
    let zeros = vec![0.0; model.n_dof()];
    let mut dynamics = DynamicsData::new(model);
    inverse_dynamics(
        model,
        &kin,
        &mut dynamics,
        &zeros,
        &zeros,
        &Vector3::from(gravity),
        &[],
    )
    .map_err(ForceSetQueryError::Dynamics)?;
    let mut passive = vec![0.0; model.n_dof()];
    passive_torques(model, q, &zeros, &mut passive);

    let p = kin.site_xpos()[tip.index()];
    let mut columns = vec![Vector3::zeros(); model.n_dof()];
    site_jacobian(model, &kin, tip, &mut columns);
    let jac: Vec<Vector3<f64>> = dofs.iter().map(|&j| columns[j]).collect();
    let g_of = |d: &Vector3<f64>| DVector::from_iterator(4, jac.iter().map(|c| c.dot(d)));

    // The finger's frame: distal from the DIP axis to the tip; palmar perpendicular to it and
    // to the MCP flexion axis, on the side a DIP flexion torque pushes; radial completes it,
    // on the side positive MCP abduction (radial in MyoArm) pushes.
    let dip = dofs[3];
    let distal = (p - kin.joint_xanchor()[dip]).normalize();
    let axis = kin.joint_xaxis()[dofs[0]];
    let mut palmar = distal.cross(&axis).normalize();
    if g_of(&palmar)[3] < 0.0 {
        palmar = -palmar;
    }
    let mut radial = palmar.cross(&distal).normalize();
    if g_of(&radial)[1] < 0.0 {
        radial = -radial;
    }

    let params = crate::sim::muscle_params(model);
    let n = model.n_muscles();
    let (mut lower, mut upper) = (vec![0.0; n], vec![0.0; n]);
    manus_optim::activation::muscle_bounds(
        &params,
        kin.muscle_length(),
        constants,
        &mut lower,
        &mut upper,
    );
    let (lower, upper) = (DVector::from_vec(lower), DVector::from_vec(upper));
    let r = DMatrix::from_fn(4, n, |row, i| kin.moment_arm()[(dofs[row], i)]);
    let b = DVector::from_iterator(4, dofs.iter().map(|&j| dynamics.torque()[j] - passive[j]));
    let solve = |d: &Vector3<f64>| max_along(&r, &b, &g_of(d), &lower, &upper);

    let names: Vec<String> = dofs
        .iter()
        .map(|&j| model.joint_name()[j].clone())
        .collect();
    let mut directions = Vec::new();
    for (name, v) in [
        ("palmar", palmar),
        ("dorsal", -palmar),
        ("radial", radial),
        ("ulnar", -radial),
        ("distal", distal),
        ("proximal", -distal),
    ] {
        let answer = solve(&v);
        let (limiting_muscles, limiting_joints) = match &answer {
            Ok(a) => {
                let muscles = (0..n)
                    .filter(|&i| upper[i] > 0.0 && a.muscle_force[i] >= upper[i] * (1.0 - 1e-4))
                    .map(|i| model.muscle_name()[i].clone())
                    .collect();
                let mut order: Vec<usize> = (0..4).collect();
                order.sort_by(|&x, &y| {
                    a.joint_multiplier[y]
                        .abs()
                        .total_cmp(&a.joint_multiplier[x].abs())
                });
                let top = a.joint_multiplier[order[0]].abs();
                let joints = order
                    .into_iter()
                    .filter(|&k| top > 0.0 && a.joint_multiplier[k].abs() >= 0.1 * top)
                    .map(|k| names[k].clone())
                    .collect();
                (muscles, joints)
            }
            Err(_) => (Vec::new(), Vec::new()),
        };
        directions.push(DirectionForce {
            direction: name.to_string(),
            vector: v,
            force: answer.map(|a| a.force),
            limiting_muscles,
            limiting_joints,
        });
    }
    let plane = |u: Vector3<f64>, w: Vector3<f64>| -> Vec<(f64, f64)> {
        (0..36)
            .map(|k| {
                let t = (k as f64 * 10.0).to_radians();
                let d = u * t.cos() + w * t.sin();
                (t, solve(&d).map(|a| a.force).unwrap_or(0.0))
            })
            .collect()
    };
    let planes = vec![
        ForcePlane {
            name: "palmar-distal".to_string(),
            axes: ["palmar".to_string(), "distal".to_string()],
            points: plane(palmar, distal),
        },
        ForcePlane {
            name: "palmar-radial".to_string(),
            axes: ["palmar".to_string(), "radial".to_string()],
            points: plane(palmar, radial),
        },
    ];
    Ok(ForceSet {
        finger,
        dofs: names,
        directions,
        planes,
    })
}

/// The table `manus model force-set` prints.
pub fn force_set_text(model: &Model, fs: &ForceSet) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Largest fingertip force of finger {} of `{}` ({} balanced; forearm, wrist and other fingers braced;\n\
         muscle forces within the muscle model's bounds; gravity and passive joint moments included):",
        fs.finger,
        model.name(),
        fs.dofs.join(", ")
    );
    let _ = writeln!(
        s,
        "  {:<9} {:>9}  limited by (muscles at full activation; joints with the largest multipliers)",
        "direction", "force [N]"
    );
    for d in &fs.directions {
        match &d.force {
            Ok(f) => {
                let _ = writeln!(
                    s,
                    "  {:<9} {:>9.1}  muscles: {}; joints: {}",
                    d.direction,
                    f,
                    if d.limiting_muscles.is_empty() {
                        "none at full activation (the moment arms limit it)".to_string()
                    } else {
                        d.limiting_muscles.join(", ")
                    },
                    d.limiting_joints.join(", ")
                );
            }
            Err(e) => {
                let _ = writeln!(s, "  {:<9} {:>9}  {e}", d.direction, "-");
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::forward;

    /// The fingertip Jacobian against central differences of the tip position, at a flexed
    /// posture (h = 1e-6 rad: truncation ~h^2 |p''| ~ 1e-13 m, rounding ~1e-16 / h ~ 1e-10 m).
    #[test]
    fn the_fingertip_jacobian_is_the_derivative_of_the_tip_position() {
        let model = crate::anatomy::default_model();
        let mut q = crate::input::posture::neutral(&model);
        for (name, deg) in [
            ("mcp2_flexion", 30.0),
            ("pm2_flexion", 45.0),
            ("md2_flexion", 20.0),
        ] {
            q[model.joint_id(name).unwrap().index()] = f64::to_radians(deg);
        }
        let tip = model.site_id("IFtip").unwrap();
        let dofs: Vec<usize> = [
            "mcp2_flexion",
            "mcp2_abduction",
            "pm2_flexion",
            "md2_flexion",
        ]
        .iter()
        .map(|n| model.joint_id(n).unwrap().index())
        .collect();
        let mut kin = KinematicsData::new(&model);
        forward(&model, &mut kin, &q).unwrap();
        let mut jac = vec![Vector3::zeros(); model.n_dof()];
        site_jacobian(&model, &kin, tip, &mut jac);
        for &j in &dofs {
            let c = jac[j];
            let mut at = |dq: f64| {
                let mut qq = q.clone();
                qq[j] += dq;
                forward(&model, &mut kin, &qq).unwrap();
                kin.site_xpos()[tip.index()]
            };
            let h = 1e-6;
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!(
                (fd - c).norm() < 1e-8,
                "{}: {fd:?} vs {c:?}",
                model.joint_name()[j]
            );
        }
    }

    /// The planes are the same LP along their directions: at 0 deg the palmar force, at 90 deg
    /// the distal (first plane) and the radial (second plane) one; a finger outside 2-5 is named.
    #[test]
    fn planes_agree_with_the_six_directions_and_bad_fingers_are_named() {
        let model = crate::anatomy::default_model();
        let q = crate::input::posture::neutral(&model);
        let fs = force_set(&model, &q, 2, [0.0, 0.0, -9.81], &MuscleConstants::PAPER).unwrap();
        let get = |name: &str| {
            fs.directions
                .iter()
                .find(|d| d.direction == name)
                .unwrap()
                .force
                .clone()
                .unwrap_or(0.0)
        };
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(1.0);
        assert!(close(fs.planes[0].points[0].1, get("palmar")));
        assert!(close(fs.planes[0].points[9].1, get("distal")));
        assert!(close(fs.planes[0].points[18].1, get("dorsal")));
        assert!(close(fs.planes[1].points[9].1, get("radial")));
        assert!(close(fs.planes[1].points[27].1, get("ulnar")));
        assert!(fs.directions.iter().all(|d| d.force.is_ok()));
        assert_eq!(
            force_set(&model, &q, 9, [0.0; 3], &MuscleConstants::PAPER),
            Err(ForceSetQueryError::NoSuchFinger(9))
        );
        assert_eq!(
            force_set(&model, &q, 1, [0.0; 3], &MuscleConstants::PAPER),
            Err(ForceSetQueryError::NoSuchFinger(1))
        );
    }
}
