//! The activation/strain stage (the paper's section 4) in strain mode `Kinematic`: the fibre
//! strain of each muscle is fixed by the posture (its musculotendon length) and by l0(a), so the
//! only free variable per muscle is its activation a_i, and F_i(a_i) maps [0, 1] monotonically
//! onto [passive floor, ceiling] for the muscles whose curves are monotone (manus-muscle). The
//! paper's problem, min sum (F_i(a_i)/Fmax_i)^2 s.t. R F(a) = tau, is then the static problem
//! with those force bounds: its Lagrange conditions give the same forces, and each activation
//! is the inverse of its force. So the stage solves the static problem with bounds from the
//! muscle model (see [`muscle_bounds`]) and inverts each force with a safeguarded Newton
//! iteration ([`manus_muscle::MuscleParams::activation_for`]); the forces it returns are the
//! static forces to the inversion's tolerance (1e-12 Fmax).
//!
//! Strain mode `Free` (the paper's own formulation, eps free within [-0.5, 0.5]) and the paper's
//! Lagrange-Newton method itself are in [`crate::LagrangeNewton`].

use manus_muscle::{InverseStatus, MuscleConstants, MuscleParams};

/// Activation and strain of one muscle, and how they were found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleActivation {
    pub activation: f64,
    pub strain: f64,
    pub status: InverseStatus,
}

/// Force bounds from the muscle model at musculotendon lengths `lengths` [m]: the passive
/// floor F(a = 0) and the largest force any activation gives (usually F(a = 1)).
pub fn muscle_bounds(
    params: &[MuscleParams],
    lengths: &[f64],
    c: &MuscleConstants,
    lower: &mut [f64],
    upper: &mut [f64],
) {
    for (i, p) in params.iter().enumerate() {
        let (lo, hi) = p.capacity(lengths[i], c);
        lower[i] = lo;
        upper[i] = hi.max(lo);
    }
}

/// Activations and strains that produce `forces` [N] at `lengths` [m], into `out`. The
/// activations already in `out` (the previous frame's, in a simulation) start each inverse's
/// Newton iteration where they lie inside its bracket; the answers do not depend on it beyond
/// the inverse's tolerance (1e-12 Fmax).
pub fn activation_strain(
    params: &[MuscleParams],
    lengths: &[f64],
    forces: &[f64],
    c: &MuscleConstants,
    out: &mut [MuscleActivation],
) {
    for (i, p) in params.iter().enumerate() {
        let guess = matches!(out[i].status, manus_muscle::InverseStatus::Solved { .. })
            .then_some(out[i].activation);
        let (status, state) = p.activation_state_near(forces[i], lengths[i], c, guess);
        out[i] = MuscleActivation {
            activation: status.closest_activation(),
            strain: state.strain,
            status,
        };
    }
}
