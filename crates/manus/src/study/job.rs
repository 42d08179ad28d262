//! A batch study's jobs: what one job is (a model, operations on it, a movement, a config), a
//! job file (RON, the format [`crate::study::batch`] runs), and what a finished job's file holds. The
//! format alone, so that what reads and checks it depends on nothing that runs it.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::anatomy::surgery::Operation;
use crate::common_error::{read_text, CommonError};
use crate::sim::simulate::SimConfig;

/// One job of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// Unique within the study: the job's file is `<name>.json` (letters, digits, `-`, `_`,
    /// `.`).
    pub name: String,
    /// A built-in model's name or a RON model file; the default model (hand38) if absent.
    #[serde(default)]
    pub model: Option<String>,
    /// Operations applied to the model first (scale, disable, transfer, tension).
    #[serde(default)]
    pub operations: Vec<Operation>,
    /// A built-in movement or a motion file.
    pub motion: String,
    /// The simulation config (defaults where absent).
    #[serde(default)]
    pub config: SimConfig,
    /// The seed the study drew this job with (recorded, not used: a job is deterministic).
    #[serde(default)]
    pub seed: Option<u64>,
}

/// A job file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobFile {
    pub jobs: Vec<Job>,
}

/// A job file that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum JobError {
    #[error("{0}")]
    Syntax(ron::error::SpannedError),
    #[error("job {index}: the name `{name}` is not usable as a file name (letters, digits, `-`, `_`, `.`; not empty)")]
    BadName { index: usize, name: String },
    #[error("job name `{name}` is used twice (jobs {first} and {second}); each job needs its own")]
    Duplicate {
        name: String,
        first: usize,
        second: usize,
    },
}

impl JobFile {
    /// Parses a RON job file and checks its names.
    pub fn from_ron(text: &str) -> Result<JobFile, JobError> {
        let file: JobFile = ron::from_str(text).map_err(JobError::Syntax)?;
        check_names(&file.jobs)?;
        Ok(file)
    }

    /// Reads a RON job file.
    pub fn read(path: &Path) -> Result<JobFile, CommonError> {
        JobFile::from_ron(&read_text(path)?).map_err(|e| CommonError::invalid_file(path, e))
    }
}

/// Checks that every job's name is a usable, unique file name.
pub fn check_names(jobs: &[Job]) -> Result<(), JobError> {
    let mut seen = BTreeMap::new();
    for (index, job) in jobs.iter().enumerate() {
        let ok = !job.name.is_empty()
            && !job.name.starts_with('.')
            && job
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
        if !ok {
            return Err(JobError::BadName {
                index,
                name: job.name.clone(),
            });
        }
        if let Some(first) = seen.insert(job.name.clone(), index) {
            return Err(JobError::Duplicate {
                name: job.name.clone(),
                first,
                second: index,
            });
        }
    }
    Ok(())
}

/// What a job produced, in its file and in a study's summary table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobSummary {
    pub name: String,
    pub model: String,
    pub motion: String,
    pub frames: usize,
    /// Frames per static status.
    pub statuses: BTreeMap<String, usize>,
    pub frames_with_reserves: usize,
    /// Per DoF with a reserve above the threshold, its largest |reserve| [N m].
    pub largest_reserve_nm: BTreeMap<String, f64>,
    /// Per DoF whose joint stops carried more than the reserve threshold, the largest |reaction|
    /// [N m] (files written before joint stops have none).
    #[serde(default)]
    pub largest_stop_nm: BTreeMap<String, f64>,
    /// Per DoF that settled from the movement's angle (`JointSpec::settle`), the largest
    /// |drift| [deg] (files written before settling joints have none).
    #[serde(default)]
    pub largest_drift_deg: BTreeMap<String, f64>,
    /// Per muscle: the largest activation over the movement.
    pub peak_activation: BTreeMap<String, f64>,
    /// Per muscle: the mean activation over the movement.
    pub mean_activation: BTreeMap<String, f64>,
    /// Per muscle: the largest force [N].
    pub peak_force_n: BTreeMap<String, f64>,
    pub seed: Option<u64>,
}

/// A job's summary and per-frame arrays, as its file holds them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    pub summary: JobSummary,
    pub muscles: Vec<String>,
    pub time: Vec<f64>,
    /// [frame][muscle]
    pub activations: Vec<Vec<f64>>,
    /// [frame][muscle] [N]
    pub forces: Vec<Vec<f64>>,
}
