//! What presents: text reports, the 3D page's commands and server, benchmarks, the OpenSim
//! export. The top floor: it may use every floor below, and nothing below uses it.
//!
//! - [`report`]: model, motion, simulation and transfer summaries; capacity tables.
//! - [`moment_arms`]: lengths and moment arms at a posture or over a sweep.
//! - [`show`]: what `manus view` shows (a movement, a result folder, a transfer).
//! - [`serve`]: the live page over HTTP (`manus serve`).
//! - [`render`]: a posture drawn as SVG.
//! - [`bench`]: `manus bench`.
//! - [`osim`]: a model written as an OpenSim 4 model.

pub mod bench;
pub mod moment_arms;
pub mod osim;
pub mod render;
pub mod report;
pub mod serve;
pub mod show;
