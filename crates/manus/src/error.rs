//! The facade's one error type: whatever a library call or the `manus` command can meet, with
//! its [`ErrorKind`] (bad input, or a failure of the machine), so that a caller (the CLI's exit
//! code, the Python module's exception class) decides in one place.

use crate::anatomy::surgery::SurgeryError;
pub use crate::common_error::{CommonError, ErrorKind};
use crate::emg::process::EmgError;
use crate::input::motions::MotionLoadError;
use crate::input::posture::PostureSpecError;
use crate::input::recording::RecordingError;
use crate::input::source::ModelLoadError;
use crate::kinematics::dynamics::DynamicsError;
use crate::kinematics::PostureError;
use crate::output::atomic::{SetError, WriteError};
use crate::output::plot::PlotError;
use crate::output::results::ResultError;
use crate::sim::force_set::ForceSetQueryError;
use crate::sim::simulate::{ConfigError, SimError};
use crate::sim::stream::StreamError;
use crate::study::surgery::StudyError;

/// Anything manus can fail at, naming the item and what to do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error(transparent)]
    ModelLoad(#[from] ModelLoadError),
    #[error(transparent)]
    Motion(#[from] MotionLoadError),
    #[error(transparent)]
    Posture(#[from] PostureSpecError),
    #[error(transparent)]
    Kinematics(#[from] PostureError),
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Simulation(#[from] SimError),
    #[error(transparent)]
    Results(#[from] ResultError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Set(#[from] SetError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Emg(#[from] EmgError),
    #[error(transparent)]
    Surgery(#[from] SurgeryError),
    /// Boxed: a study's error is large, and every `Result` of this crate carries `Error`.
    #[error(transparent)]
    Study(Box<StudyError>),
    #[error(transparent)]
    Stream(#[from] StreamError),
    #[error(transparent)]
    ForceSet(#[from] ForceSetQueryError),
    #[error(transparent)]
    Relaxed(#[from] crate::sim::relaxed::RelaxedError),
    #[error(transparent)]
    Jobs(#[from] crate::study::job::JobError),
    #[error(transparent)]
    Batch(#[from] crate::study::batch::BatchError),
    #[error(transparent)]
    Osim(#[from] crate::present::osim::OsimError),
    /// Standard output cannot be written (a reader that went away is
    /// [`Error::is_closed_pipe`]).
    #[error("cannot write to standard output: {0}")]
    Stdout(std::io::Error),
}

impl Error {
    /// A value (an option, an argument) that cannot be used, and why.
    pub fn invalid_value(name: impl Into<String>, reason: impl Into<String>) -> Error {
        CommonError::invalid_value(name, reason).into()
    }

    /// Whether the failure is only that the reader of standard output went away (`manus ... |
    /// head -1`): a command then stops quietly, as Unix tools do.
    pub fn is_closed_pipe(&self) -> bool {
        let broken = |e: &std::io::Error| e.kind() == std::io::ErrorKind::BrokenPipe;
        match self {
            Error::Stdout(e) | Error::Stream(StreamError::Io(e)) => broken(e),
            _ => false,
        }
    }

    /// Whether this is the input's fault or the machine's.
    pub fn kind(&self) -> ErrorKind {
        use ErrorKind::{Input, Io};
        match self {
            Error::Common(e) => e.kind(),
            Error::ModelLoad(e) => e.kind(),
            Error::Recording(e) => e.kind(),
            Error::Motion(e) => e.kind(),
            Error::Results(e) => e.kind(),
            Error::Set(e) => e.kind(),
            Error::Batch(e) => e.kind(),
            Error::Study(e) => match e.as_ref() {
                StudyError::Results(e) => e.kind(),
                StudyError::Plot(_) => Io,
                _ => Input,
            },
            Error::Write(_) | Error::Plot(_) | Error::Stdout(_) => Io,
            Error::Stream(StreamError::Io(_)) => Io,
            _ => Input,
        }
    }
}

impl From<StudyError> for Error {
    fn from(e: StudyError) -> Error {
        Error::Study(Box::new(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_model_file_that_is_not_utf8_is_bad_input() {
        let dir = std::env::temp_dir().join(format!("manus-error-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("model.ron");
        std::fs::write(&path, b"\xff\xfe(").unwrap();
        let err: Error = ModelLoadError::from(crate::anatomy::load(&path).unwrap_err()).into();
        assert_eq!(err.kind(), ErrorKind::Input, "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
