//! The movements that ship with manus (fixtures/motions/), and how a user names a movement:
//! a built-in name, a RON motion file, or an OpenSim `.mot`/`.sto` or CSV table of angles.

use std::path::Path;

use crate::anatomy::Model;
use crate::common_error::{io_kind, CommonError, ErrorKind};
use crate::input::motion::{Motion, MotionFault, MotionSpec};
use crate::input::sto::{StoError, StoTable, TableFormat, TableRows};
use crate::input::trajectory::Trajectory;

/// (name, RON text) of the built-in motions.
pub const BUILTIN: [(&str, &str); 5] = [
    (
        "open-close",
        include_str!("../../../../fixtures/motions/open-close.ron"),
    ),
    (
        "pinch",
        include_str!("../../../../fixtures/motions/pinch.ron"),
    ),
    (
        "writing",
        include_str!("../../../../fixtures/motions/writing.ron"),
    ),
    (
        "shaving",
        include_str!("../../../../fixtures/motions/shaving.ron"),
    ),
    (
        "thumb-extension",
        include_str!("../../../../fixtures/motions/thumb-extension.ron"),
    ),
];

/// The spec of a built-in motion.
pub fn builtin(name: &str) -> Option<MotionSpec> {
    BUILTIN
        .iter()
        .find(|(n, _)| *n == name)
        // The embedded files are part of the build and parsed by this crate's tests.
        .map(|(_, text)| MotionSpec::from_ron(text).expect("built-in motion parses"))
}

/// A movement that cannot be loaded, said so a user can act on it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MotionLoadError {
    /// Neither a built-in name nor a file that can be read.
    #[error("`{name}` is not a built-in motion ({known}) and cannot be read as a file: {source}")]
    Read {
        name: String,
        known: String,
        source: std::io::Error,
    },
    /// A `.ron` motion that does not parse.
    #[error("{}: {source}", path.display())]
    Ron {
        path: std::path::PathBuf,
        source: crate::anatomy::ParseError,
    },
    /// A `.mot`/`.sto` or `.csv` table that does not parse.
    #[error("{}: {source}", path.display())]
    Sto {
        path: std::path::PathBuf,
        source: crate::input::sto::StoError,
    },
    /// A file type manus does not read as a motion.
    #[error("{}: unknown motion file type `.{extension}`; use .ron, .mot, .sto or .csv", path.display())]
    UnknownFormat {
        path: std::path::PathBuf,
        extension: String,
    },
    /// A table that does not fit the model (a column, a time, an angle).
    #[error("{}: {source}", path.display())]
    Table {
        path: std::path::PathBuf,
        source: crate::input::trajectory::TrajectoryError,
    },
    /// A motion too long to hold in memory (`manus simulate` streams it).
    #[error("motion `{name}` has {frames} frames, more than the {MAX_IN_MEMORY_FRAMES} held in memory; run it with `manus simulate`, which streams frames")]
    TooLongForMemory { name: String, frames: usize },
    /// A file of the movement that cannot be read as it is streamed.
    #[error(transparent)]
    Common(#[from] CommonError),
    /// A motion spec that does not fit the model, with a hint where its DoF are unknown.
    #[error("{source}{hint}")]
    Motion {
        source: crate::input::motion::MotionError,
        hint: &'static str,
    },
}

impl MotionLoadError {
    /// Whether this is the input's fault or the machine's: a name that is neither built in nor
    /// a file is a wrong name; a file that exists but cannot be read is the machine's.
    pub fn kind(&self) -> ErrorKind {
        match self {
            MotionLoadError::Read { source, .. }
                if source.kind() != std::io::ErrorKind::NotFound =>
            {
                io_kind(source)
            }
            MotionLoadError::Common(e) => e.kind(),
            _ => ErrorKind::Input,
        }
    }
}

/// Options for tables of angles.
#[derive(Debug, Clone, Copy, Default)]
pub struct TableOptions {
    /// CSV angles are in degrees (`.mot`/`.sto` say so in their header).
    pub csv_in_degrees: bool,
    /// Clamp angles outside a DoF's range (with a warning) instead of failing.
    pub clamp: bool,
}

/// Resolves `name_or_file` against `model`: a built-in name, a `.ron` motion, or a
/// `.mot`/`.sto`/`.csv` table.
pub fn load(
    name_or_file: &str,
    model: &Model,
    options: TableOptions,
) -> Result<Trajectory, MotionLoadError> {
    if let Some(spec) = builtin(name_or_file) {
        return compile(&spec, model);
    }
    let path = Path::new(name_or_file);
    let text = std::fs::read_to_string(path).map_err(|source| MotionLoadError::Read {
        name: name_or_file.to_string(),
        known: BUILTIN.map(|(n, _)| n).join(", "),
        source,
    })?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let table = match ext.as_str() {
        "ron" => {
            let spec = MotionSpec::from_ron(&text).map_err(|source| MotionLoadError::Ron {
                path: path.to_path_buf(),
                source,
            })?;
            return compile(&spec, model);
        }
        "mot" | "sto" => StoTable::parse(&text).map_err(|source| MotionLoadError::Sto {
            path: path.to_path_buf(),
            source,
        })?,
        "csv" => {
            parse_csv(&text, options.csv_in_degrees).map_err(|source| MotionLoadError::Sto {
                path: path.to_path_buf(),
                source,
            })?
        }
        other => {
            return Err(MotionLoadError::UnknownFormat {
                path: path.to_path_buf(),
                extension: other.to_string(),
            })
        }
    };
    Trajectory::from_table(&table, model, options.clamp).map_err(|source| MotionLoadError::Table {
        path: path.to_path_buf(),
        source,
    })
}

/// Compiles a motion spec against `model` into frames (what a built-in name or a `.ron` file resolves to).
pub fn compile(spec: &MotionSpec, model: &Model) -> Result<Trajectory, MotionLoadError> {
    let motion = compile_motion(spec, model)?;
    if motion.n_frames() > MAX_IN_MEMORY_FRAMES {
        return Err(MotionLoadError::TooLongForMemory {
            name: motion.name().to_string(),
            frames: motion.n_frames(),
        });
    }
    Ok(Trajectory::from_motion(&motion))
}

/// Frames a movement held in memory ([`load`], [`compile`]) may have: 10^7 (28 hours at
/// 100 Hz; about 6 GB of angles and derivatives). `manus simulate` streams and has no limit
/// but [`crate::input::motion::MAX_FRAMES`].
pub const MAX_IN_MEMORY_FRAMES: usize = 10_000_000;

/// [`Motion::compile`] with a hint where the spec's DoF are not the model's.
fn compile_motion(spec: &MotionSpec, model: &Model) -> Result<Motion, MotionLoadError> {
    Motion::compile(spec, model).map_err(|e| {
        let hint = if e
            .faults
            .iter()
            .any(|f| matches!(f, MotionFault::UnknownDof { .. }))
        {
            "\nThe built-in motions are written for the 24-DoF hand and forearm (MyoArm's DoF \
             names): run them on the default model (hand38), or on imported MyoArm with \
             --mjcf fixtures/mjcf/myoarm/myoarm_manus.xml --dofs hand24"
        } else {
            ""
        };
        MotionLoadError::Motion { source: e, hint }
    })
}

/// A CSV table: a header `time,<dof>,...` and one row per frame.
fn parse_csv(text: &str, in_degrees: bool) -> Result<StoTable, StoError> {
    TableRows::open(text.as_bytes(), TableFormat::Csv { in_degrees })?.collect_table()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_parse_and_name_themselves() {
        for (name, _) in BUILTIN {
            assert_eq!(builtin(name).unwrap().name, name);
        }
        assert!(builtin("juggling").is_none());
    }
}

/// A movement given one frame at a time, in memory that does not grow with its length: a
/// built-in or `.ron` motion sampled analytically, or a `.mot`/`.sto`/`.csv` table read in two
/// passes ([`crate::input::trajectory::TableFrames`]). What `manus simulate` runs, however long the
/// recording.
#[derive(Debug)]
pub enum FrameSource<'m> {
    Motion {
        motion: Motion,
        sample: crate::input::motion::MotionSample,
        next: usize,
    },
    Table(crate::input::trajectory::TableFrames<'m>),
}

/// [`load`]'s resolution of `name_or_file`, as a [`FrameSource`].
pub fn open<'m>(
    name_or_file: &str,
    model: &'m Model,
    options: TableOptions,
) -> Result<FrameSource<'m>, MotionLoadError> {
    let motion = |spec: &MotionSpec| -> Result<FrameSource<'m>, MotionLoadError> {
        let motion = compile_motion(spec, model)?;
        let sample = motion.new_sample();
        Ok(FrameSource::Motion {
            motion,
            sample,
            next: 0,
        })
    };
    if let Some(spec) = builtin(name_or_file) {
        return motion(&spec);
    }
    let path = Path::new(name_or_file);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let format = match ext.as_str() {
        "ron" => {
            let text = std::fs::read_to_string(path).map_err(|source| MotionLoadError::Read {
                name: name_or_file.to_string(),
                known: BUILTIN.map(|(n, _)| n).join(", "),
                source,
            })?;
            let spec = MotionSpec::from_ron(&text).map_err(|source| MotionLoadError::Ron {
                path: path.to_path_buf(),
                source,
            })?;
            return motion(&spec);
        }
        "mot" | "sto" => TableFormat::Sto,
        "csv" => TableFormat::Csv {
            in_degrees: options.csv_in_degrees,
        },
        _ if !path.exists() => {
            return Err(MotionLoadError::Read {
                name: name_or_file.to_string(),
                known: BUILTIN.map(|(n, _)| n).join(", "),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            })
        }
        other => {
            return Err(MotionLoadError::UnknownFormat {
                path: path.to_path_buf(),
                extension: other.to_string(),
            })
        }
    };
    use crate::input::trajectory::{TableFrames, TableFramesError};
    match TableFrames::open(path, format, model, options.clamp) {
        Ok(t) => Ok(FrameSource::Table(t)),
        Err(TableFramesError::Read { source, .. }) => Err(MotionLoadError::Read {
            name: name_or_file.to_string(),
            known: BUILTIN.map(|(n, _)| n).join(", "),
            source,
        }),
        Err(TableFramesError::Table { path, source }) => Err(MotionLoadError::Sto { path, source }),
        Err(TableFramesError::Rows { path, source }) => {
            Err(MotionLoadError::Table { path, source })
        }
    }
}

impl FrameSource<'_> {
    /// How many frames it gives.
    pub fn len(&self) -> usize {
        match self {
            FrameSource::Motion { motion, .. } => motion.n_frames(),
            FrameSource::Table(t) => t.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The movement's name.
    pub fn name(&self) -> &str {
        match self {
            FrameSource::Motion { motion, .. } => motion.name(),
            FrameSource::Table(t) => t.name(),
        }
    }

    /// What was filled in or ignored on the way.
    pub fn warnings(&self) -> &[String] {
        match self {
            FrameSource::Motion { .. } => &[],
            FrameSource::Table(t) => t.warnings(),
        }
    }

    /// The next frame, None after the last.
    pub fn next_frame(
        &mut self,
    ) -> Option<Result<crate::input::trajectory::FrameRef<'_>, MotionLoadError>> {
        match self {
            FrameSource::Motion {
                motion,
                sample,
                next,
            } => {
                if *next >= motion.n_frames() {
                    return None;
                }
                motion.sample_frame(*next, sample);
                *next += 1;
                Some(Ok(crate::input::trajectory::FrameRef {
                    time: sample.time,
                    q: &sample.q,
                    qd: &sample.qd,
                    qdd: &sample.qdd,
                    loads: &sample.loads,
                }))
            }
            FrameSource::Table(t) => t.next_frame().map(|r| {
                r.map_err(|e| match e {
                    crate::input::trajectory::TableFramesError::Table { path, source } => {
                        MotionLoadError::Sto { path, source }
                    }
                    crate::input::trajectory::TableFramesError::Rows { path, source } => {
                        MotionLoadError::Table { path, source }
                    }
                    crate::input::trajectory::TableFramesError::Read { path, source } => {
                        CommonError::Read { path, source }.into()
                    }
                })
            }),
        }
    }
}
