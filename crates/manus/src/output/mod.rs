//! What writes: a run's result files as its frames come, and the folders they go into, all or
//! nothing. Takes [`crate::sim::simulate::Frame`]s; knows nothing of where the movement came
//! from.
//!
//! - [`sink`]: `ResultSink`, a run's results written as they come, in bounded memory.
//! - [`stats`]: the running statistics `summary.json` reports.
//! - [`results`]: what the files are made of (names, `summary.json`, the diagnosis table).
//! - [`atomic`]: a file written atomically, a folder replaced whole ([`atomic::MARKER`]).
//! - [`plot`]: SVG figures (plotters).
//! - [`view`]: the 3D page (`view.html`): geometry, recorded frames, a result folder read back.

pub mod atomic;
pub mod plot;
pub mod results;
pub mod sink;
pub mod stats;
pub mod view;
