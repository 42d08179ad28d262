//! Batch studies: many jobs (a model, operations on it, a movement, a config), each simulated
//! and summarised, each written to one file of its own. `manus batch --jobs FILE.ron` runs a
//! job file on one machine (rayon); the Python module's `manus.batch` runs the same jobs on a
//! Dask cluster through [`run_job_to`]. A finished job's file is what a re-run skips.
//!
//! A job file (RON):
//! ```text
//! (jobs: [
//!     (name: "fds2-up", motion: "open-close", operations: [Scale(muscle: "FDS2", factor: 1.2)]),
//!     (name: "hand42", model: Some("hand42"), motion: "pinch"),
//! ])
//! ```
//! Each job's file `<name>.json` holds its summary (statuses, reserves, stop reactions,
//! per-muscle peak and mean activation and peak force) and its arrays (time, activations and
//! forces per frame, 7 significant digits). It is written atomically, after the job has
//! succeeded: a job whose file exists is finished.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::common_error::read_text;
use crate::common_error::ErrorKind;
use crate::input::motions::{self, TableOptions};
use crate::input::source::ModelLoadError;
use crate::input::source::ModelSource;
use crate::sim::simulate::{Simulator, Trial};
use crate::study::job::{Job, JobRecord, JobSummary};

/// A job that failed: what it could not load, operate, simulate or write.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BatchError {
    #[error(transparent)]
    Model(#[from] ModelLoadError),
    #[error(transparent)]
    Surgery(#[from] crate::anatomy::surgery::SurgeryError),
    #[error(transparent)]
    Motion(#[from] crate::input::motions::MotionLoadError),
    #[error(transparent)]
    Config(#[from] crate::sim::simulate::ConfigError),
    #[error(transparent)]
    Simulation(#[from] crate::sim::simulate::SimError),
    /// A finished job's file that cannot be read.
    #[error(transparent)]
    Read(#[from] crate::common_error::CommonError),
    #[error(transparent)]
    Write(#[from] crate::output::atomic::WriteError),
}

impl BatchError {
    /// Whether this is the job's fault (its model, operations, movement, config) or the
    /// machine's (a file that cannot be read or written).
    pub fn kind(&self) -> ErrorKind {
        match self {
            BatchError::Model(e) => e.kind(),
            BatchError::Motion(e) => e.kind(),
            BatchError::Read(e) => e.kind(),
            BatchError::Write(_) => ErrorKind::Io,
            _ => ErrorKind::Input,
        }
    }
}

/// Runs one job: loads its model, applies its operations, simulates its movement.
pub fn run_job(job: &Job) -> Result<(JobSummary, Trial, Vec<String>), BatchError> {
    let source = match &job.model {
        None => ModelSource::Default,
        Some(m) => ModelSource::file_or_builtin(Path::new(m)),
    };
    let loaded = source.load()?;
    let (model, name) = if job.operations.is_empty() {
        let name = loaded.model.name().to_string();
        (loaded.model, name)
    } else {
        let spec = crate::study::surgery::operate(&loaded.spec, &job.operations)?;
        let model =
            crate::anatomy::compile(&spec).map_err(|source| ModelLoadError::InvalidModel {
                origin: format!("job `{}` after its operations", job.name),
                source,
            })?;
        let name = model.name().to_string();
        (std::sync::Arc::new(model), name)
    };
    let t = motions::load(&job.motion, &model, TableOptions::default())?;
    let mut sim = Simulator::new(std::sync::Arc::clone(&model), job.config.clone())?;
    let trial = sim.run(&t)?;
    let muscles = model.muscle_name().to_vec();
    let dofs = model.joint_name();
    let per_muscle = |f: &dyn Fn(usize) -> f64| -> BTreeMap<String, f64> {
        muscles
            .iter()
            .enumerate()
            .map(|(i, m)| (m.clone(), f(i)))
            .collect()
    };
    // Per DoF above the reserve threshold, the magnitude.
    let above_threshold = |per_dof: Vec<f64>| -> BTreeMap<String, f64> {
        dofs.iter()
            .zip(per_dof)
            .filter(|(_, x)| x.abs() > manus_optim::RESERVE_THRESHOLD)
            .map(|(d, x)| (d.clone(), x.abs()))
            .collect()
    };
    let frames = &trial.frames;
    let n = frames.len().max(1) as f64;
    let summary = JobSummary {
        name: job.name.clone(),
        model: name,
        motion: trial.name.clone(),
        frames: frames.len(),
        statuses: trial
            .status_counts()
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        frames_with_reserves: trial.frames_with_reserves(),
        largest_reserve_nm: above_threshold(trial.largest_reserve()),
        largest_stop_nm: above_threshold(trial.largest_stop_torque()),
        largest_drift_deg: trial
            .largest_drift()
            .iter()
            .zip(model.joint_name())
            .filter(|(d, _)| **d != 0.0)
            .map(|(d, name)| (name.clone(), d.abs().to_degrees()))
            .collect(),
        peak_activation: per_muscle(&|i| {
            frames.iter().map(|f| f.activation[i]).fold(0.0, f64::max)
        }),
        mean_activation: per_muscle(&|i| frames.iter().map(|f| f.activation[i]).sum::<f64>() / n),
        peak_force_n: per_muscle(&|i| frames.iter().map(|f| f.force[i]).fold(0.0, f64::max)),
        seed: job.seed,
    };
    Ok((summary, trial, muscles))
}

/// 7 significant digits: what a job file keeps of each number.
fn round7(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{x:.6e}").parse().unwrap_or(x)
}

/// The path of a job's file in `dir`.
pub fn job_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}.json"))
}

/// Runs `job` and writes its file into `dir` (atomically); returns its summary. A job whose
/// file is already there is not run again: its summary is read back (`resumed` says which).
pub fn run_job_to(dir: &Path, job: &Job) -> Result<(JobSummary, bool), BatchError> {
    let path = job_path(dir, &job.name);
    if path.exists() {
        let text = read_text(&path)?;
        if let Ok(record) = serde_json::from_str::<JobRecord>(&text) {
            if record.summary.name == job.name {
                return Ok((record.summary, true));
            }
        }
        // A file that is not this job's record is run again and replaced.
    }
    let (summary, trial, muscles) = run_job(job)?;
    let record = JobRecord {
        summary: summary.clone(),
        muscles,
        time: trial.frames.iter().map(|f| f.time).collect(),
        activations: trial
            .frames
            .iter()
            .map(|f| f.activation.iter().map(|&a| round7(a)).collect())
            .collect(),
        forces: trial
            .frames
            .iter()
            .map(|f| f.force.iter().map(|&x| round7(x)).collect())
            .collect(),
    };
    let text = serde_json::to_string(&record).expect("a job record serialises");
    crate::output::atomic::write_atomic(&path, text.as_bytes())?;
    Ok((summary, false))
}

/// What happened to one job of a batch.
#[derive(Debug)]
pub struct Outcome {
    pub name: String,
    /// The summary, whether it was `resumed` (read from an earlier run's file), or the error.
    pub result: Result<(JobSummary, bool), BatchError>,
}

/// Runs every job into `dir` on all cores (rayon), skipping those already finished; a failing
/// job is reported and the others go on. `progress` is called after each job with (done,
/// total). Outcomes are in job order.
pub fn run_batch(
    dir: &Path,
    jobs: &[Job],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Outcome> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let done = AtomicUsize::new(0);
    jobs.par_iter()
        .map(|job| {
            let result = run_job_to(dir, job);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len());
            Outcome {
                name: job.name.clone(),
                result,
            }
        })
        .collect()
}

/// What a batch did, for the terminal: "N jobs: R run, F already finished, E failed" and one
/// line per failed job with its error.
pub fn outcome_text(outcomes: &[Outcome]) -> (String, String) {
    let failed: Vec<&Outcome> = outcomes.iter().filter(|o| o.result.is_err()).collect();
    let resumed = outcomes
        .iter()
        .filter(|o| matches!(o.result, Ok((_, true))))
        .count();
    let counts = format!(
        "{} jobs: {} run, {resumed} already finished, {} failed",
        outcomes.len(),
        outcomes.len() - resumed - failed.len(),
        failed.len()
    );
    let mut errors = String::new();
    for o in failed {
        if let Err(e) = &o.result {
            errors.push_str(&format!("job `{}`: {e}\n", o.name));
        }
    }
    (counts, errors)
}

/// One CSV line per job: name, status (ok, resumed or failed), model, motion, frames, frames
/// with reserves, the largest activation over all muscles and which muscle, and the error.
pub fn summary_csv(outcomes: &[Outcome]) -> String {
    let quote = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    let mut out = String::from(
        "name,status,model,motion,frames,frames_with_reserves,peak_activation,peak_muscle,error\n",
    );
    for o in outcomes {
        let line = match &o.result {
            Ok((s, resumed)) => {
                let (muscle, peak) = s
                    .peak_activation
                    .iter()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map(|(m, a)| (m.as_str(), *a))
                    .unwrap_or(("", 0.0));
                format!(
                    "{},{},{},{},{},{},{peak:.6},{muscle},",
                    quote(&o.name),
                    if *resumed { "resumed" } else { "ok" },
                    quote(&s.model),
                    quote(&s.motion),
                    s.frames,
                    s.frames_with_reserves
                )
            }
            Err(e) => format!("{},failed,,,,,,,{}", quote(&o.name), quote(&e.to_string())),
        };
        out.push_str(&line);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::anatomy::surgery::Operation;
    use crate::sim::simulate::SimConfig;
    use crate::study::job::{check_names, JobError, JobFile};

    #[test]
    fn names_must_be_file_names_and_unique() {
        let job = |name: &str| Job {
            name: name.into(),
            model: None,
            operations: Vec::new(),
            motion: "pinch".into(),
            config: SimConfig::default(),
            seed: None,
        };
        assert!(check_names(&[job("a-1"), job("b_2.x")]).is_ok());
        assert!(matches!(
            check_names(&[job("../x")]),
            Err(JobError::BadName { index: 0, .. })
        ));
        assert!(matches!(
            check_names(&[job("a"), job("a")]),
            Err(JobError::Duplicate {
                first: 0,
                second: 1,
                ..
            })
        ));
        assert!(matches!(
            check_names(&[job("")]),
            Err(JobError::BadName { .. })
        ));
    }

    #[test]
    fn a_job_file_parses_with_defaults() {
        let file = JobFile::from_ron(
            r#"(jobs: [(name: "up", motion: "pinch", operations: [Scale(muscle: "FDS2", factor: 1.2)], seed: Some(3))])"#,
        )
        .unwrap();
        assert_eq!(file.jobs[0].config, SimConfig::default());
        assert_eq!(file.jobs[0].seed, Some(3));
        assert!(JobFile::from_ron("(jobs: [(name: \"x\")])").is_err());
    }

    #[test]
    fn a_job_runs_once_and_resumes_from_its_file() {
        let dir = std::env::temp_dir().join(format!("manus-batch-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let job = Job {
            name: "weak-fds2".into(),
            model: None,
            operations: vec![Operation::Scale {
                muscle: "FDS2".into(),
                factor: 0.8,
            }],
            motion: "pinch".into(),
            config: SimConfig::default(),
            seed: Some(7),
        };
        let (first, resumed) = run_job_to(&dir, &job).unwrap();
        assert!(!resumed);
        assert_eq!(first.frames, 201);
        // The pinch's straight fingers rest on their stops (the open holds).
        assert!(
            first.largest_stop_nm.contains_key("md2_flexion"),
            "{first:?}"
        );
        let (again, resumed) = run_job_to(&dir, &job).unwrap();
        assert!(resumed);
        assert_eq!(again, first);
        let record: JobRecord =
            serde_json::from_str(&std::fs::read_to_string(job_path(&dir, "weak-fds2")).unwrap())
                .unwrap();
        assert_eq!(record.activations.len(), 201);
        assert_eq!(record.muscles.len(), 38);
        // An unknown muscle fails the job with an input error and writes nothing.
        let bad = Job {
            name: "bad".into(),
            operations: vec![Operation::Scale {
                muscle: "XYZ".into(),
                factor: 2.0,
            }],
            ..job
        };
        let err = run_job_to(&dir, &bad).unwrap_err();
        assert_eq!(err.kind(), crate::ErrorKind::Input, "{err}");
        assert!(!job_path(&dir, "bad").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
