//! `manus model relaxed`: the posture a relaxed hand takes, where the passive joint moments
//! (ligaments, capsule, the passive bands), the muscles' passive forces and gravity balance
//! with every activation at zero: the resting cascade of the fingers a hand surgeon reads
//! (before and after a tendon transfer, whose tension moves it).
//!
//! For the chosen DoFs D (the others held at the start posture), the relaxed posture q solves
//!
//!   g_j(q) = tau_j(q) - tau_p,j(q) - sum_i R_ji(q) F_i^pass(q) = 0,  j in D,
//!
//! with tau the static inverse-dynamics torque (gravity only: no speed, no acceleration, no
//! load), tau_p the passive joint moments at zero speed and F^pass the muscle model's force at
//! zero activation at the posture's lengths (the passive floor of the static problem's bounds,
//! `BoundsMode::Muscle`). A DoF that reaches an end of its range while g still pushes it past
//! rests there (`at_limit`), its residual the reaction that end carries. Newton's method with
//! a finite-difference Jacobian (central differences: the torques are smooth in q but for a
//! few kinks, see [`RELAXED_TOLERANCE`]) and a backtracking step; it stops when |g|_inf over
//! the free DoFs is below [`RELAXED_TOLERANCE`] or reports that it did not converge.

use std::fmt::Write as _;

use nalgebra::{DMatrix, DVector, Vector3};

use crate::anatomy::Model;
use crate::kinematics::dynamics::DynamicsError;
use crate::kinematics::{
    inverse_dynamics, kinematics_at, passive_torques, DynamicsData, KinematicsData, PostureError,
};
use crate::muscle::MuscleConstants;

/// The largest torque [N m] the passive structures and gravity may leave unbalanced at a free
/// DoF of a relaxed posture: 1e-6 N m, what a finger joint's passive stiffness (about 1-3 mN m
/// per degree 10 deg from rest; fixtures/models/README.md) makes over a thousandth of a degree
/// or less. Not tighter: the torques have kinks (a muscle's passive force starts where its fibre passes
/// its slack length, a DIP's element keeps one sign), near which Newton's steps with a
/// finite-difference Jacobian stall a little above 1e-7 N m.
pub const RELAXED_TOLERANCE: f64 = 1e-6;

/// Newton iterations before [`relaxed_posture`] gives up.
const MAX_ITERATIONS: usize = 100;

/// Step [rad] of the central differences: rounding (about 1e-16 of torques of order 0.1 N m,
/// over 2h) and truncation (of order h^2) both stay near 1e-11 N m/rad, far below the
/// stiffnesses of 0.05-0.2 N m/rad the Jacobian holds.
const FD_STEP: f64 = 1e-6;

/// A relaxed posture.
#[derive(Debug, Clone, PartialEq)]
pub struct RelaxedPosture {
    /// The whole posture [rad]: the start posture with the chosen DoFs relaxed.
    pub q: Vec<f64>,
    /// The chosen DoFs (indices), in the order given, each once.
    pub dofs: Vec<usize>,
    /// Per chosen DoF: g(q) [N m], what the passive structures and gravity leave unbalanced
    /// (below [`RELAXED_TOLERANCE`] at a free DoF; at a DoF resting on an end of its range, the
    /// reaction that end carries: positive at a lower end, negative at an upper).
    pub residual: Vec<f64>,
    /// Per chosen DoF: whether it rests on an end of its range.
    pub at_limit: Vec<bool>,
    /// Newton iterations taken.
    pub iterations: usize,
}

/// Why a relaxed posture could not be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RelaxedError {
    #[error("no DoF named `{name}`; the model's DoF are: {known}")]
    UnknownDof { name: String, known: String },
    #[error("no DoF to relax: name at least one, or use a model with passive joint moments")]
    NoDofs,
    #[error("the start posture has {got} values; the model has {want} DoF")]
    WrongLength { got: usize, want: usize },
    #[error("start posture: {0}")]
    Posture(#[from] PostureError),
    #[error("inverse dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
    #[error("the torques at {dof} are not finite at the start posture (check the model's passive elements and the posture)")]
    NotFinite { dof: String },
    #[error(
        "no relaxed posture found in {iterations} iterations: {dof} still has {residual:.3e} N m \
         unbalanced (the passive structures may not hold it against gravity within its range; \
         relax fewer DoFs or start nearer)"
    )]
    NotConverged {
        iterations: usize,
        dof: String,
        residual: f64,
    },
}

/// The DoFs a relaxed posture moves by default: those with a passive joint element or a
/// passive band (the others have nothing of their own that holds them against gravity).
pub fn passive_dofs(model: &Model) -> Vec<usize> {
    let mut dofs: Vec<usize> = (0..model.n_dof())
        .filter(|&j| model.joint_passive()[j].is_some())
        .collect();
    for band in model.passive_bands() {
        dofs.extend(band.joints.iter().map(|&(j, _)| j));
    }
    dofs.sort_unstable();
    dofs.dedup();
    dofs
}

/// DoF indices of `names` (comma-separated), each a DoF of `model`, in order, each once.
pub fn dofs_named(model: &Model, names: &str) -> Result<Vec<usize>, RelaxedError> {
    let mut dofs = Vec::new();
    for name in names.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let j = model
            .joint_id(name)
            .ok_or_else(|| RelaxedError::UnknownDof {
                name: name.to_string(),
                known: model.joint_name().join(", "),
            })?
            .index();
        if !dofs.contains(&j) {
            dofs.push(j);
        }
    }
    Ok(dofs)
}

/// What the relaxed-posture residual is evaluated with (buffers reused across evaluations).
struct Workspace<'a> {
    model: &'a Model,
    kin: KinematicsData,
    dynamics: DynamicsData,
    params: Vec<crate::muscle::MuscleParams>,
    zeros: Vec<f64>,
    passive: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    gravity: Vector3<f64>,
    constants: MuscleConstants,
}

impl Workspace<'_> {
    /// g(q) at every DoF [N m].
    fn residual(&mut self, q: &[f64]) -> Result<Vec<f64>, RelaxedError> {
        let model = self.model;
        kinematics_at(model, &mut self.kin, q)?;
        inverse_dynamics(
            model,
            &self.kin,
            &mut self.dynamics,
            &self.zeros,
            &self.zeros,
            &self.gravity,
            &[],
        )?;
        passive_torques(model, q, &self.zeros, &mut self.passive);
        manus_optim::activation::muscle_bounds(
            &self.params,
            self.kin.muscle_length(),
            &self.constants,
            &mut self.lower,
            &mut self.upper,
        );
        let r = self.kin.moment_arm();
        Ok((0..model.n_dof())
            .map(|j| {
                let muscles: f64 = (0..model.n_muscles())
                    .map(|i| r[(j, i)] * self.lower[i])
                    .sum();
                self.dynamics.torque()[j] - self.passive[j] - muscles
            })
            .collect())
    }
}

/// The relaxed posture of `dofs` (indices) from `start` [rad] under `gravity` [m/s^2] (see
/// the module's docs).
pub fn relaxed_posture(
    model: &Model,
    start: &[f64],
    dofs: &[usize],
    gravity: [f64; 3],
    constants: &MuscleConstants,
) -> Result<RelaxedPosture, RelaxedError> {
    if dofs.is_empty() {
        return Err(RelaxedError::NoDofs);
    }
    if start.len() != model.n_dof() {
        return Err(RelaxedError::WrongLength {
            got: start.len(),
            want: model.n_dof(),
        });
    }
    if let Some(&j) = dofs.iter().find(|&&j| j >= model.n_dof()) {
        return Err(RelaxedError::UnknownDof {
            name: format!("#{j}"),
            known: model.joint_name().join(", "),
        });
    }
    // Each DoF once (a repeated column would make the Jacobian singular).
    let mut unique: Vec<usize> = Vec::with_capacity(dofs.len());
    for &j in dofs {
        if !unique.contains(&j) {
            unique.push(j);
        }
    }
    let dofs = unique.as_slice();
    let n = model.n_muscles();
    let mut ws = Workspace {
        model,
        kin: KinematicsData::new(model),
        dynamics: DynamicsData::new(model),
        params: crate::sim::muscle_params(model),
        zeros: vec![0.0; model.n_dof()],
        passive: vec![0.0; model.n_dof()],
        lower: vec![0.0; n],
        upper: vec![0.0; n],
        gravity: Vector3::from(gravity),
        constants: *constants,
    };
    let range = |k: usize| model.joint_range()[dofs[k]];
    let clamp = |k: usize, v: f64| {
        let [lo, hi] = range(k);
        v.clamp(lo, hi)
    };
    let mut q = start.to_vec();
    for (k, &j) in dofs.iter().enumerate() {
        q[j] = clamp(k, q[j]);
    }
    // g > 0: the joint needs a positive moment that the passive structures and the muscles'
    // passive pull do not make, so gravity turns it towards smaller angles; at its lower end
    // that end carries it (a positive reaction, as a stop at a lower end gives). g < 0 and the
    // upper end likewise.
    let pushes_past = |k: usize, q: &[f64], g: f64| {
        let [lo, hi] = range(k);
        let v = q[dofs[k]];
        (v <= lo && g > 0.0) || (v >= hi && g < 0.0)
    };
    let sub = |g: &[f64]| -> Vec<f64> { dofs.iter().map(|&j| g[j]).collect() };
    let mut g = sub(&ws.residual(&q)?);
    if let Some(k) = g.iter().position(|v| !v.is_finite()) {
        return Err(RelaxedError::NotFinite {
            dof: model.joint_name()[dofs[k]].clone(),
        });
    }
    let mut iterations = 0;
    loop {
        let free: Vec<usize> = (0..dofs.len())
            .filter(|&k| !pushes_past(k, &q, g[k]))
            .collect();
        let worst = free
            .iter()
            .copied()
            .max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs()));
        let worst_value = worst.map_or(0.0, |k| g[k].abs());
        if worst_value < RELAXED_TOLERANCE {
            break;
        }
        if iterations == MAX_ITERATIONS {
            let k = worst.unwrap_or(0);
            return Err(RelaxedError::NotConverged {
                iterations,
                dof: model.joint_name()[dofs[k]].clone(),
                residual: g[k],
            });
        }
        iterations += 1;
        // dg/dq over the free DoFs, by central differences.
        let m = free.len();
        let mut jac = DMatrix::zeros(m, m);
        for (col, &k) in free.iter().enumerate() {
            let j = dofs[k];
            let mut plus = q.clone();
            let mut minus = q.clone();
            plus[j] += FD_STEP;
            minus[j] -= FD_STEP;
            let (gp, gm) = (ws.residual(&plus)?, ws.residual(&minus)?);
            for (row, &kr) in free.iter().enumerate() {
                let jr = dofs[kr];
                jac[(row, col)] = (gp[jr] - gm[jr]) / (2.0 * FD_STEP);
            }
        }
        let rhs = DVector::from_iterator(m, free.iter().map(|&k| -g[k]));
        let step = jac
            .clone()
            .lu()
            .solve(&rhs)
            .unwrap_or_else(|| jac.transpose() * &rhs);
        // Backtracking on the free DoFs' largest residual.
        let mut t = 1.0;
        let norm = |g: &[f64]| free.iter().map(|&k| g[k].abs()).fold(0.0, f64::max);
        let before = norm(&g);
        loop {
            let mut trial = q.clone();
            for (row, &k) in free.iter().enumerate() {
                let j = dofs[k];
                trial[j] = clamp(k, q[j] + t * step[row]);
            }
            let gt = sub(&ws.residual(&trial)?);
            // A trial with a non-finite torque is never taken; a step that does not lower the
            // residual is taken once it is small (Newton's local convergence takes over), and
            // with none found the iteration count ends the search.
            let finite = gt.iter().all(|v| v.is_finite());
            if finite && (norm(&gt) < before || t < 1e-6) {
                q = trial;
                g = gt;
                break;
            }
            if t < 1e-12 {
                break;
            }
            t *= 0.5;
        }
    }
    let at_limit = (0..dofs.len()).map(|k| pushes_past(k, &q, g[k])).collect();
    Ok(RelaxedPosture {
        q,
        dofs: dofs.to_vec(),
        residual: g,
        at_limit,
        iterations,
    })
}

/// The relaxed posture as a table: each chosen DoF's start and relaxed angle and its residual.
pub fn relaxed_text(model: &Model, start: &[f64], r: &RelaxedPosture) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Relaxed posture of {} ({} DoF; passive joint moments, the muscles' passive forces and \
         gravity balance with every activation at 0; {} Newton iterations):",
        model.name(),
        r.dofs.len(),
        r.iterations
    );
    let _ = writeln!(
        s,
        "  {:16} {:>10} {:>12} {:>14}  note",
        "dof", "start [deg]", "relaxed [deg]", "residual [N m]"
    );
    for (k, &j) in r.dofs.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {:16} {:>10.2} {:>12.2} {:>14.2e}  {}",
            model.joint_name()[j],
            start[j].to_degrees(),
            r.q[j].to_degrees(),
            r.residual[k],
            if r.at_limit[k] {
                "rests on an end of its range (the residual is that end's reaction)"
            } else {
                ""
            }
        );
    }
    let assignments: Vec<String> = r
        .dofs
        .iter()
        .map(|&j| format!("{}={:.1}", model.joint_name()[j], r.q[j].to_degrees()))
        .collect();
    let _ = writeln!(s, "as --q: {}", assignments.join(","));
    s
}
