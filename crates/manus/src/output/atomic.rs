//! Writing result files: atomically, so that an interrupted run leaves no half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::common_error::CommonError;

/// The marker file every result folder carries, so that a later run knows it may replace it.
pub const MARKER: &str = ".manus-results";

/// A result set that cannot be put in place: the folder named may not be replaced, or a file
/// cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SetError {
    #[error(transparent)]
    Refused(#[from] CommonError),
    #[error(transparent)]
    Write(#[from] WriteError),
}

impl SetError {
    /// A folder that may not be replaced is the input's fault; a write that fails, the
    /// machine's.
    pub fn kind(&self) -> crate::common_error::ErrorKind {
        match self {
            SetError::Refused(e) => e.kind(),
            SetError::Write(_) => crate::common_error::ErrorKind::Io,
        }
    }
}

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct WriteError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so the
/// file is either the old one or the whole new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let err = |source| WriteError {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(err)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(err)
}

/// The folder `out`'s name and parent (its temporary and set-aside siblings live there).
fn parts(out: &Path) -> (PathBuf, String) {
    let parent = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    (parent, name)
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> WriteError + '_ {
    move |source| WriteError {
        path: path.to_path_buf(),
        source,
    }
}

/// Removes what an interrupted run into `out` left beside it: temporary folders
/// (`.NAME.manus-tmp-*`), and a result set moved aside (`.NAME.manus-old-*`), which is put back
/// when `out` itself is missing (the run was killed between its two renames). Returns what it
/// did, in words.
pub fn clean_debris(out: &Path) -> Result<Vec<String>, WriteError> {
    let (parent, name) = parts(out);
    let mut notes = Vec::new();
    let Ok(entries) = std::fs::read_dir(&parent) else {
        return Ok(notes);
    };
    let (tmp, old) = (format!(".{name}.manus-tmp-"), format!(".{name}.manus-old-"));
    let mut found: Vec<(bool, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.starts_with(&tmp) {
                Some((false, e.path()))
            } else if n.starts_with(&old) {
                Some((true, e.path()))
            } else {
                None
            }
        })
        .collect();
    found.sort();
    for (is_old, path) in found {
        if is_old && !out.exists() {
            std::fs::rename(&path, out).map_err(io_error(out))?;
            notes.push(format!(
                "put back the previous results in {} (an earlier run was interrupted while replacing them)",
                out.display()
            ));
        } else {
            std::fs::remove_dir_all(&path).map_err(io_error(&path))?;
            notes.push(format!(
                "removed {} left by an interrupted run",
                path.display()
            ));
        }
    }
    Ok(notes)
}

/// Whether `out` may be replaced by a result set: it does not exist, or is an empty folder,
/// or is a manus result set (it has the marker file, or - written before the marker -
/// `summary.json` or `report.md`). Anything else is refused, so that `--out` never deletes a
/// folder of someone's own files.
pub fn check_replaceable(out: &Path) -> Result<(), CommonError> {
    if !out.exists() {
        return Ok(());
    }
    if !out.is_dir() {
        return Err(CommonError::invalid_value(
            "--out",
            format!("{} is a file, not a folder", out.display()),
        ));
    }
    let mut entries = std::fs::read_dir(out)
        .map_err(|source| CommonError::Read {
            path: out.to_path_buf(),
            source,
        })?
        .peekable();
    if entries.peek().is_none() {
        return Ok(());
    }
    let ours = [MARKER, "summary.json", "report.md"]
        .iter()
        .any(|m| out.join(m).exists());
    if ours {
        Ok(())
    } else {
        Err(CommonError::invalid_value(
            "--out",
            format!(
                "{} has files that are not a manus result set; a run replaces its whole folder, so name a new or empty one",
                out.display()
            ),
        ))
    }
}

/// A new, empty temporary folder beside `out` for the next result set.
pub fn temporary_dir(out: &Path) -> Result<PathBuf, WriteError> {
    let (parent, name) = parts(out);
    std::fs::create_dir_all(&parent).map_err(io_error(out))?;
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let tmp = parent.join(format!(".{name}.manus-tmp-{}-{nanos}", std::process::id()));
    std::fs::create_dir(&tmp).map_err(io_error(out))?;
    Ok(tmp)
}

/// Puts the complete folder `tmp` in place of `out`: the old set aside, the new one in, the
/// old one removed. `out` is at every moment the old set, missing (between the renames:
/// [`clean_debris`] puts the old one back), or the new set.
pub fn put_in_place(tmp: &Path, out: &Path) -> Result<(), WriteError> {
    let (parent, name) = parts(out);
    if out.exists() {
        let old = parent.join(format!(".{name}.manus-old-{}", std::process::id()));
        std::fs::rename(out, &old).map_err(io_error(out))?;
        if let Err(source) = std::fs::rename(tmp, out) {
            // Put the old set back; the new one stays for the next run to clean.
            let _ = std::fs::rename(&old, out);
            return Err(WriteError {
                path: out.to_path_buf(),
                source,
            });
        }
        std::fs::remove_dir_all(&old).map_err(io_error(&old))?;
    } else {
        std::fs::rename(tmp, out).map_err(io_error(out))?;
    }
    Ok(())
}

/// Writes a whole result set into folder `out`, all or nothing: into a temporary folder
/// beside it, then put in place ([`put_in_place`]). Returns the paths in `out` and what was
/// cleaned up from an interrupted run. Names may contain `/` (sub-folders).
pub fn write_set(
    out: &Path,
    files: &[(String, Vec<u8>)],
) -> Result<(Vec<PathBuf>, Vec<String>), SetError> {
    write_set_with(out, files, &mut |path, bytes| std::fs::write(path, bytes))
}

/// [`write_set`] through `write` (fault injection in tests).
pub fn write_set_with(
    out: &Path,
    files: &[(String, Vec<u8>)],
    write: &mut dyn FnMut(&Path, &[u8]) -> std::io::Result<()>,
) -> Result<(Vec<PathBuf>, Vec<String>), SetError> {
    let notes = clean_debris(out)?;
    check_replaceable(out)?;
    let tmp = temporary_dir(out)?;
    let result = (|| -> Result<Vec<PathBuf>, WriteError> {
        let mut written = Vec::with_capacity(files.len());
        for (name, bytes) in files {
            let path = tmp.join(name);
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(io_error(dir))?;
            }
            write(&path, bytes).map_err(|source| WriteError {
                path: out.join(name),
                source,
            })?;
            written.push(out.join(name));
        }
        std::fs::write(tmp.join(MARKER), b"manus result set\n").map_err(io_error(&tmp))?;
        put_in_place(&tmp, out)?;
        Ok(written)
    })();
    match result {
        Ok(written) => Ok((written, notes)),
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e.into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_whole_files_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("manus-output-{}", std::process::id()));
        let path = dir.join("sub/file.txt");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second");
        let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| n.to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        // A folder where the file should be: an error naming the path.
        let err = write_atomic(&dir, b"x").unwrap_err();
        assert!(err.to_string().contains("manus-output"), "{err}");
    }

    fn set(names: &[&str]) -> Vec<(String, Vec<u8>)> {
        names
            .iter()
            .map(|n| (n.to_string(), format!("contents of {n}").into_bytes()))
            .collect()
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_set_replaces_the_old_one_whole_or_not_at_all() {
        let root = std::env::temp_dir().join(format!("manus-set-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let out = root.join("results");
        write_set(&out, &set(&["a.sto", "summary.json", "sub/b.sto"])).unwrap();
        assert_eq!(listing(&out), [MARKER, "a.sto", "sub", "summary.json"]);
        // A writer that fails after 40 bytes: the old set stays whole, no debris.
        let mut budget = 40usize;
        let mut failing = |path: &Path, bytes: &[u8]| -> std::io::Result<()> {
            if bytes.len() > budget {
                std::fs::write(path, &bytes[..budget])?;
                return Err(std::io::Error::other("disk full (injected)"));
            }
            budget -= bytes.len();
            std::fs::write(path, bytes)
        };
        let err =
            write_set_with(&out, &set(&["c.sto", "d.sto", "e.sto"]), &mut failing).unwrap_err();
        assert_eq!(err.kind(), crate::ErrorKind::Io);
        assert!(err.to_string().contains("disk full (injected)"), "{err}");
        assert_eq!(listing(&out), [MARKER, "a.sto", "sub", "summary.json"]);
        assert_eq!(listing(&root), ["results"]);
        // Debris of a run killed before its renames is removed and said so; a set moved aside
        // by a run killed between them is put back.
        std::fs::create_dir_all(root.join(".results.manus-tmp-1-2")).unwrap();
        let (_, notes) = write_set(&out, &set(&["f.sto", "summary.json"])).unwrap();
        assert!(notes.iter().any(|n| n.contains("removed")), "{notes:?}");
        assert_eq!(listing(&out), [MARKER, "f.sto", "summary.json"]);
        std::fs::rename(&out, root.join(".results.manus-old-7")).unwrap();
        let notes = clean_debris(&out).unwrap();
        assert!(notes[0].contains("put back"), "{notes:?}");
        assert_eq!(listing(&out), [MARKER, "f.sto", "summary.json"]);
        // A folder of other files is never replaced.
        let mine = root.join("mine");
        std::fs::create_dir_all(&mine).unwrap();
        std::fs::write(mine.join("thesis.tex"), "x").unwrap();
        let err = write_set(&mine, &set(&["a.sto"])).unwrap_err();
        assert_eq!(err.kind(), crate::ErrorKind::Input);
        assert!(mine.join("thesis.tex").exists());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
