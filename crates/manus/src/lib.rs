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

pub mod common_error;
pub mod error;
pub mod facts;

pub mod input;
pub mod output;
pub mod present;
pub mod sim;
pub mod study;

pub use error::{Error, ErrorKind};
pub use input::source::{LoadedModel, ModelSource};
pub use sim::simulate::{Frame, SimConfig, Simulator, Trial};
