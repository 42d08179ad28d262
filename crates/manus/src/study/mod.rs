//! What studies: many simulations compared. Built on [`crate::sim`] and [`crate::output`].
//!
//! - [`surgery`]: tendon transfer (procedures, tensioning, the three-model study, its report).
//! - [`job`]: a batch study's job format (RON/JSON) and a finished job's file.
//! - [`batch`]: jobs run and written, on all cores (`manus batch`) or one at a time (Python).

pub mod batch;
pub mod job;
pub mod surgery;
