//! The movements that ship with manus (fixtures/motions/), and how a user names a movement:
//! a built-in name, a RON motion file, or an OpenSim `.mot`/`.sto` or CSV table of angles.

use std::path::Path;

use crate::anatomy::Model;
use crate::motion::{Motion, MotionFault, MotionSpec};
use crate::sto::StoTable;
use crate::trajectory::Trajectory;

/// (name, RON text) of the built-in motions.
pub const BUILTIN: [(&str, &str); 5] = [
    (
        "open-close",
        include_str!("../../../fixtures/motions/open-close.ron"),
    ),
    ("pinch", include_str!("../../../fixtures/motions/pinch.ron")),
    (
        "writing",
        include_str!("../../../fixtures/motions/writing.ron"),
    ),
    (
        "shaving",
        include_str!("../../../fixtures/motions/shaving.ron"),
    ),
    (
        "thumb-extension",
        include_str!("../../../fixtures/motions/thumb-extension.ron"),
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
    /// A `.mot`/`.sto` table that does not parse.
    #[error("{}: {source}", path.display())]
    Sto {
        path: std::path::PathBuf,
        source: crate::sto::StoError,
    },
    /// A `.csv` table that does not parse.
    #[error("{}: {reason}", path.display())]
    Csv {
        path: std::path::PathBuf,
        reason: String,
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
        source: crate::trajectory::TrajectoryError,
    },
    /// A motion spec that does not fit the model, with a hint where its DoF are unknown.
    #[error("{source}{hint}")]
    Motion {
        source: crate::motion::MotionError,
        hint: &'static str,
    },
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
            parse_csv(&text, options.csv_in_degrees).map_err(|reason| MotionLoadError::Csv {
                path: path.to_path_buf(),
                reason,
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
    let motion = Motion::compile(spec, model).map_err(|e| {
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
    })?;
    Ok(Trajectory::from_motion(&motion))
}

/// A CSV table: a header `time,<dof>,...` and one row per frame.
fn parse_csv(text: &str, in_degrees: bool) -> Result<StoTable, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or("empty file")?;
    let mut cols = header.split(',').map(|s| s.trim().to_string());
    if cols.next().as_deref() != Some("time") {
        return Err("the first column must be `time`".into());
    }
    let columns: Vec<String> = cols.collect();
    let (mut time, mut rows) = (Vec::new(), Vec::new());
    for (i, line) in lines {
        let values: Vec<&str> = line.split(',').map(str::trim).collect();
        if values.len() != columns.len() + 1 {
            return Err(format!(
                "line {}: {} values, expected {}",
                i + 1,
                values.len(),
                columns.len() + 1
            ));
        }
        let mut row = Vec::with_capacity(columns.len());
        for (k, v) in values.iter().enumerate() {
            let x: f64 = v
                .parse()
                .map_err(|_| format!("line {}: `{v}` is not a number", i + 1))?;
            if k == 0 {
                time.push(x);
            } else {
                row.push(x);
            }
        }
        rows.push(row);
    }
    Ok(StoTable {
        name: "csv".into(),
        in_degrees,
        columns,
        time,
        rows,
    })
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
