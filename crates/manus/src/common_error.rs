//! The failures any part of the facade can meet on its own, whatever it does: a file that
//! cannot be read, a file or a value that cannot be used, a name that is not there. A leaf:
//! it depends on nothing of the facade, so that every floor can return it (the modules' own
//! errors wrap it) and [`crate::Error`] sits above them all.

use std::path::{Path, PathBuf};

/// Whether a failure is the input's (a file, an option, a posture: the user can fix it) or the
/// machine's (a file that cannot be read or written).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Invalid input: a malformed or invalid file, an unknown name, a value out of range, a
    /// file that is not UTF-8 text.
    Input,
    /// Input/output failed: a missing or unreadable file, an unwritable folder.
    Io,
}

impl ErrorKind {
    /// The `manus` command's exit code: 2 for bad input, 1 for an I/O failure.
    pub fn exit_code(self) -> u8 {
        match self {
            ErrorKind::Input => 2,
            ErrorKind::Io => 1,
        }
    }
}

/// A file that cannot be read, a file or value that cannot be used, or an unknown name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CommonError {
    /// A file that cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file whose content is invalid (a loads, config or channel-map file), with the reason.
    #[error("{}: {reason}", path.display())]
    InvalidFile { path: PathBuf, reason: String },
    /// An argument or value that cannot be used: which one, and why.
    #[error("{name}: {reason}")]
    InvalidValue { name: String, reason: String },
    /// A name (of a muscle, a procedure) that is not there, with the ones that are.
    #[error("no {what} named `{name}`; {known_as}: {known}")]
    UnknownName {
        what: &'static str,
        name: String,
        /// What the list is ("the model's muscles are").
        known_as: &'static str,
        known: String,
    },
}

impl CommonError {
    /// A value (an option, an argument) that cannot be used, and why.
    pub fn invalid_value(name: impl Into<String>, reason: impl Into<String>) -> CommonError {
        CommonError::InvalidValue {
            name: name.into(),
            reason: reason.into(),
        }
    }

    /// A file whose content cannot be used, and why.
    pub fn invalid_file(path: &Path, reason: impl ToString) -> CommonError {
        CommonError::InvalidFile {
            path: path.to_path_buf(),
            reason: reason.to_string(),
        }
    }

    /// Whether this is the input's fault or the machine's.
    pub fn kind(&self) -> ErrorKind {
        match self {
            CommonError::Read { source, .. } => io_kind(source),
            _ => ErrorKind::Input,
        }
    }
}

/// A read that failed because the bytes are not UTF-8 text is the input's fault
/// (`read_to_string` reports it as `InvalidData`); any other is the machine's.
pub fn io_kind(e: &std::io::Error) -> ErrorKind {
    if e.kind() == std::io::ErrorKind::InvalidData {
        ErrorKind::Input
    } else {
        ErrorKind::Io
    }
}

/// Reads a UTF-8 text file, as [`CommonError::Read`] on failure.
pub fn read_text(path: &Path) -> Result<String, CommonError> {
    std::fs::read_to_string(path).map_err(|source| CommonError::Read {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_file_is_io_and_a_non_utf8_file_is_input() {
        let dir = std::env::temp_dir().join(format!("manus-error-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let missing = read_text(&dir.join("no-such-file.ron")).unwrap_err();
        assert_eq!(missing.kind(), ErrorKind::Io);
        assert_eq!(missing.kind().exit_code(), 1);
        let latin1 = dir.join("latin1.ron");
        std::fs::write(&latin1, b"(name: \"caf\xe9\")").unwrap();
        let bad = read_text(&latin1).unwrap_err();
        assert_eq!(bad.kind(), ErrorKind::Input, "{bad}");
        assert_eq!(bad.kind().exit_code(), 2);
        assert!(bad.to_string().contains("latin1.ron"), "{bad}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
