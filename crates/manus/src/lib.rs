//! manus: real-time musculoskeletal simulation of the human hand and forearm.
//!
//! This is the facade (layer L3): it re-exports the layers below so that `manus::anatomy`,
//! `manus::kinematics` etc. can be used directly, and holds what a user runs (reports, the
//! simulator, file output and plots). Nothing below this crate depends on it.

/// The nalgebra this crate's signatures use (matrices and vectors), re-exported so that
/// callers need not pin the same version.
pub use nalgebra;

pub use manus_anatomy as anatomy;
pub use manus_emg as emg;
pub use manus_kinematics as kinematics;
pub use manus_muscle as muscle;
pub use manus_optim as optim;

pub mod batch;
pub mod bench;
pub mod common_error;
pub mod diagnosis;
pub mod error;
pub mod facts;
pub mod force_set;
pub mod moment_arms;

pub use error::{Error, ErrorKind};
pub use source::{LoadedModel, ModelSource};

/// Each muscle's Hill-model parameters, as manus-muscle takes them, from a compiled model.
pub fn muscle_params(model: &anatomy::Model) -> Vec<muscle::MuscleParams> {
    model
        .muscle_ids()
        .map(|m| {
            let i = m.index();
            muscle::MuscleParams {
                f_max: model.muscle_f_max()[i],
                optimal_fiber_length: model.muscle_optimal_fiber_length()[i],
                tendon_slack_length: model.muscle_tendon_slack_length()[i],
                pennation: model.muscle_pennation()[i],
                ia: model.muscle_ia()[i],
            }
        })
        .collect()
}

pub mod job;
pub mod loads;
pub mod motion;
pub mod motions;
pub mod osim;
pub mod output;
pub mod plot;
pub mod posture;
pub mod recording;
pub mod relaxed;
pub mod render;
pub mod report;
pub mod results;
pub mod serve;
pub mod show;
pub mod simulate;
pub mod sink;
pub mod source;
pub mod stats;
pub mod sto;
pub mod stream;
pub mod surgery;
pub mod trajectory;
pub mod view;
