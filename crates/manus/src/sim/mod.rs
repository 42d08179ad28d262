//! What simulates: a frame's pipeline and what is built on it. Reads frames from
//! [`crate::input`]; writes nothing (results leave as [`simulate::Frame`]s).
//!
//! - [`simulate`]: `SimConfig`, the `Simulator` (its stages, one call each), `Frame`, `Trial`.
//! - [`diagnosis`]: why a frame needed reserves, from the problem it was solved as.
//! - [`relaxed`]: the posture a relaxed hand takes (passive moments and gravity balanced).
//! - [`force_set`]: the largest fingertip force in each direction.
//! - [`stream`]: line in, line out (`manus stream`).

pub mod diagnosis;
pub mod force_set;
pub mod relaxed;
pub mod simulate;
pub mod stream;

/// Each muscle's Hill-model parameters, as manus-muscle takes them, from a compiled model.
pub fn muscle_params(model: &crate::anatomy::Model) -> Vec<crate::muscle::MuscleParams> {
    model
        .muscle_ids()
        .map(|m| {
            let i = m.index();
            crate::muscle::MuscleParams {
                f_max: model.muscle_f_max()[i],
                optimal_fiber_length: model.muscle_optimal_fiber_length()[i],
                tendon_slack_length: model.muscle_tendon_slack_length()[i],
                pennation: model.muscle_pennation()[i],
                ia: model.muscle_ia()[i],
            }
        })
        .collect()
}
