//! What comes in: models, movements, loads and recordings, read and checked against a model.
//! Nothing here simulates or writes: a movement leaves this floor as frames (a
//! [`trajectory::Trajectory`] in memory, or a [`motions::FrameSource`] one frame at a time).
//!
//! A new input format goes here: a reader that turns the file into a table of angles
//! ([`sto::StoTable`], or rows through [`sto::TableRows`]) or into a [`motions::FrameSource`],
//! with its own error type naming the file, the column and the row.
//!
//! - [`source`]: where a model comes from (built-in, RON, MJCF, OpenSim).
//! - [`motion`]: movements as RON (`MotionSpec`) and their minimum-jerk sampling.
//! - [`motions`]: the built-in movements, and `--motion NAME|FILE` resolved into frames.
//! - [`trajectory`]: frames in memory or streamed from a table (Savitzky-Golay derivatives).
//! - [`sto`]: OpenSim storage tables and CSV, read row by row and written.
//! - [`loads`]: loads files (external forces with time windows).
//! - [`posture`]: postures as `name=deg,...`.
//! - [`recording`]: EMG recordings and channel maps, turned into activations.

pub mod loads;
pub mod motion;
pub mod motions;
pub mod posture;
pub mod recording;
pub mod source;
pub mod sto;
pub mod trajectory;
