//! Where a model comes from: the embedded default (hand38), a built-in by name, a RON model
//! file, or an MJCF import (the MyoSuite subset, optionally cut to a subtree and to some joints).
//! The `manus` command's `--model`/`--mjcf`/`--root`/`--dofs` options and the Python module's
//! loaders all resolve through [`ModelSource::load`].

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::anatomy::mjcf::{import_file, MjcfError, MjcfOptions};
use crate::anatomy::osim::OsimImportError;
use crate::anatomy::{self, AnatomySpec, LoadError, Model, ModelError};
use crate::common_error::{io_kind, ErrorKind};

/// A model that cannot be loaded: its file, its import, its compilation, or its name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelLoadError {
    #[error(transparent)]
    Model(#[from] LoadError),
    #[error(transparent)]
    Mjcf(#[from] MjcfError),
    #[error(transparent)]
    OsimImport(#[from] OsimImportError),
    /// A spec that does not compile (an import's, or one an operation produced).
    #[error("{origin}: the model is invalid: {source}")]
    InvalidModel { origin: String, source: ModelError },
    #[error("no built-in model named `{name}`; the built-in models are: {known}")]
    UnknownModel { name: String, known: String },
}

impl ModelLoadError {
    /// Whether this is the input's fault (the file's content, the name) or the machine's (a
    /// file that cannot be read).
    pub fn kind(&self) -> ErrorKind {
        match self {
            ModelLoadError::Model(LoadError::Io { source, .. })
            | ModelLoadError::Mjcf(MjcfError::Io { source, .. })
            | ModelLoadError::OsimImport(OsimImportError::Io { source, .. }) => io_kind(source),
            _ => ErrorKind::Input,
        }
    }
}

/// A model to load.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum ModelSource {
    /// The embedded default model (hand38).
    #[default]
    Default,
    /// A model shipped inside manus, by name (`anatomy::BUILTIN_MODELS`: hand38, hand42).
    Builtin(String),
    /// A RON model file (an `AnatomySpec`).
    File(PathBuf),
    /// A MuJoCo XML file, imported.
    Mjcf {
        path: PathBuf,
        /// Import only this body's subtree, fixed at its neutral world pose.
        root: Option<String>,
        /// Keep only these joints (`["hand24"]`: the mission's 24 DoF); the others are locked
        /// at 0 clipped into range.
        dofs: Option<Vec<String>>,
    },
    /// An OpenSim 4 model file, imported (`anatomy::osim`).
    Osim(PathBuf),
}

/// A loaded model: its spec (for surgery and path listings), the compiled model, where it came
/// from (for reports) and what an import left out.
#[derive(Debug, Clone)]
pub struct LoadedModel {
    pub spec: AnatomySpec,
    pub model: Arc<Model>,
    /// Where the model came from, in words ("file models/my.ron").
    pub origin: String,
    /// What an MJCF import left out or adjusted (empty otherwise).
    pub warnings: Vec<String>,
}

impl ModelSource {
    /// What the command line's `--model X` means: a file if `X` exists; else a built-in when
    /// `X` is a plain name (no folder, no extension: an unknown one is reported as such, with
    /// the list); else a file (whose absence the load reports).
    pub fn file_or_builtin(name_or_path: &Path) -> ModelSource {
        let name = name_or_path.to_string_lossy();
        let plain_name = name_or_path.components().count() == 1
            && name_or_path.extension().is_none()
            && !name.is_empty();
        if !name_or_path.exists() && (plain_name || anatomy::builtin_spec(&name).is_some()) {
            ModelSource::Builtin(name.into_owned())
        } else {
            ModelSource::File(name_or_path.to_path_buf())
        }
    }

    /// Loads and compiles the model.
    pub fn load(&self) -> Result<LoadedModel, ModelLoadError> {
        let (spec, model, origin, warnings) = match self {
            ModelSource::Default => (
                anatomy::default_spec(),
                anatomy::default_model(),
                "embedded default model (hand38, fixtures/models/hand38.ron)".to_string(),
                Vec::new(),
            ),
            ModelSource::Builtin(name) => {
                let spec =
                    anatomy::builtin_spec(name).ok_or_else(|| ModelLoadError::UnknownModel {
                        name: name.clone(),
                        known: anatomy::BUILTIN_MODELS
                            .iter()
                            .map(|(n, _, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", "),
                    })?;
                let model =
                    anatomy::compile(&spec).map_err(|source| ModelLoadError::InvalidModel {
                        origin: format!("built-in model {name}"),
                        source,
                    })?;
                let origin = format!("built-in model {name} (fixtures/models/{name}.ron)");
                (spec, model, origin, Vec::new())
            }
            ModelSource::File(path) => {
                let (spec, model) = anatomy::load(path)?;
                (spec, model, format!("file {}", path.display()), Vec::new())
            }
            ModelSource::Mjcf { path, root, dofs } => {
                let keep_joints = dofs.as_ref().map(|d| {
                    if d.len() == 1 && d[0] == "hand24" {
                        anatomy::HAND24_DOFS.iter().map(|s| s.to_string()).collect()
                    } else {
                        d.clone()
                    }
                });
                let options = MjcfOptions {
                    root: root.clone(),
                    keep_joints,
                    ..MjcfOptions::default()
                };
                let import = import_file(path, &options)?;
                imported(
                    import.spec,
                    format!("MJCF file {}", path.display()),
                    import.warnings,
                )?
            }
            ModelSource::Osim(path) => {
                let import = anatomy::osim::import_file(path)?;
                imported(
                    import.spec,
                    format!("OpenSim file {}", path.display()),
                    import.warnings,
                )?
            }
        };
        Ok(LoadedModel {
            spec,
            model: Arc::new(model),
            origin,
            warnings,
        })
    }
}

/// An imported spec compiled, with where it came from and the import's notes.
fn imported(
    spec: AnatomySpec,
    origin: String,
    warnings: Vec<String>,
) -> Result<(AnatomySpec, Model, String, Vec<String>), ModelLoadError> {
    let model = anatomy::compile(&spec).map_err(|source| ModelLoadError::InvalidModel {
        origin: origin.clone(),
        source,
    })?;
    Ok((spec, model, origin, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_loads_by_name_and_an_unknown_name_lists_them() {
        for (name, _, _) in anatomy::BUILTIN_MODELS {
            let loaded = ModelSource::Builtin(name.to_string()).load().unwrap();
            assert_eq!(loaded.model.name().to_string(), name.to_string());
        }
        let err = ModelSource::Builtin("hand99".into()).load().unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Input);
        assert!(err.to_string().contains("hand38, hand42"), "{err}");
    }

    #[test]
    fn the_default_is_hand38_and_a_name_that_is_no_file_is_a_builtin() {
        assert_eq!(ModelSource::Default.load().unwrap().model.name(), "hand38");
        assert_eq!(
            ModelSource::file_or_builtin(Path::new("hand42")),
            ModelSource::Builtin("hand42".into())
        );
        // A plain name that is neither a file nor a built-in: bad input, with the list.
        let typo = ModelSource::file_or_builtin(Path::new("hand83"));
        assert_eq!(typo, ModelSource::Builtin("hand83".into()));
        assert_eq!(typo.load().unwrap_err().kind(), ErrorKind::Input);
        let missing = ModelSource::file_or_builtin(Path::new("no/such/model.ron"));
        assert!(matches!(missing, ModelSource::File(_)));
        assert_eq!(missing.load().unwrap_err().kind(), ErrorKind::Io);
    }
}
