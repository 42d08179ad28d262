//! manus-muscle: the Hill-type muscle of the paper (Chalfoun et al., section 4), as pure
//! functions of a muscle's parameters and state.
//!
//! - [`curves`]: Walter's active force-length curve (eq. 5), the exponential passive force
//!   (eq. 7, clamped at zero for a slack fibre) and the activation-dependent optimal fibre
//!   length (eq. 6), each with its derivative.
//! - [`MuscleParams::state`]: eq. 4, F = F_max [a f(eps) + f_p(eps)] cos(alpha), with dF/da,
//!   dF/deps and dF/dL_MT, analytic.
//! - [`MuscleParams::activation_for`]: the inverse, a in [0, 1] from F and L_MT, with a status
//!   outside the muscle's capacity; [`MuscleParams::activation_state_for`] also returns the
//!   state at that activation.
//!
//! This crate knows nothing about geometry, models or solvers: it takes numbers and returns
//! numbers. Velocity is not modelled (the paper's model is quasi-static, section 4).

pub mod curves;
mod model;

pub use curves::{active_force_length, optimal_fiber_length_at, passive_force_length};
pub use model::{InverseStatus, MuscleParams, MuscleState, INVERSE_MAX_ITER, MONOTONE_IA};

/// Constants of the muscle model shared by all muscles, each from the cited source. A
/// simulation's configuration carries them (RON, every field named; no `Default`: the
/// paper's values are [`MuscleConstants::PAPER`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleConstants {
    /// Change of optimal fibre length with activation, l0(a) = l0 (gamma (1 - a) + 1);
    /// gamma = 0.15 (Lloyd & Besier 2003, paper eq. 6).
    pub gamma: f64,
    /// Passive force scale b1 = 0.03 (paper eq. 7, after Hill 1938 via Walter 1999).
    pub passive_b1: f64,
    /// Passive force exponent b2 = 7 (paper eq. 7).
    pub passive_b2: f64,
    /// Strain below which no active force is produced: -0.5, i.e. 0.5 l0 (Garner & Pandy 2003,
    /// as cited in the paper, section 4).
    pub strain_min: f64,
    /// Strain above which no active force is produced: 0.5, i.e. 1.5 l0 (same source).
    pub strain_max: f64,
}

impl MuscleConstants {
    /// The paper's values (section 4); see each field for its source.
    pub const PAPER: MuscleConstants = MuscleConstants {
        gamma: 0.15,
        passive_b1: 0.03,
        passive_b2: 7.0,
        strain_min: -0.5,
        strain_max: 0.5,
    };
}
