//! manus-anatomy: the model a person writes, and the model the simulator runs.
//!
//! [`AnatomySpec`] (serde + RON) is the one human-edited format: bodies, hinge joints, sites,
//! wrapping surfaces and muscles with their paths. [`compile`] checks it once and builds the
//! immutable, structure-of-arrays [`Model`] with typed ids; everything downstream trusts it.
//! This split is MuJoCo's mjSpec/mjModel: validation lives in one place, and per-frame code
//! never re-checks a name or a length.
//!
//! This crate knows nothing about kinematics, muscle mechanics, optimisation or output files:
//! it is the bottom layer, and depends on no other manus crate.

mod compile;
mod error;
pub mod mjcf;
mod model;
mod spec;

use std::path::Path;

pub use compile::compile;
pub use error::{Fault, ItemKind, LoadError, ModelError, ParseError};
pub use model::{BodyId, BranchId, JointId, Model, MuscleId, PathNode, Shape, SiteId, SurfaceId};
pub use spec::{
    AnatomySpec, BodySpec, Inertial, JointSpec, MuscleSpec, PathElement, SiteSpec, SlipSpec,
    SurfaceSpec,
};

/// RON text of the default model, embedded at build time.
///
/// Until the hand38 model lands (issue 10), this is the planar two-link finger test model;
/// its `description` says so and `manus model info` prints it.
pub const DEFAULT_MODEL_RON: &str =
    include_str!("../../../fixtures/models/test/two_link_finger.ron");

/// Whether [`default_model`] is a small test model standing in for the hand38 model.
pub const DEFAULT_MODEL_IS_TEST_MODEL: bool = true;

/// The default model's spec, parsed from [`DEFAULT_MODEL_RON`].
pub fn default_spec() -> AnatomySpec {
    // The embedded file is part of the build and checked by this crate's tests.
    AnatomySpec::from_ron(DEFAULT_MODEL_RON).expect("the embedded default model parses")
}

/// The default model, compiled.
pub fn default_model() -> Model {
    compile(&default_spec()).expect("the embedded default model compiles")
}

/// Parses RON text into a spec (alias of [`AnatomySpec::from_ron`]).
pub fn parse(text: &str) -> Result<AnatomySpec, ParseError> {
    AnatomySpec::from_ron(text)
}

/// Reads, parses and compiles a model file.
pub fn load(path: &Path) -> Result<(AnatomySpec, Model), LoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let spec = parse(&text).map_err(|source| LoadError::Parse {
        path: path.to_path_buf(),
        source,
    })?;
    let model = compile(&spec).map_err(|source| LoadError::Invalid {
        path: path.to_path_buf(),
        source,
    })?;
    Ok((spec, model))
}
