//! A simulated trial as files: OpenSim `.sto` tables, `summary.json`, SVG plots and optionally
//! the moment arms in long format. Every file's bytes are made before the first is written, and
//! each is written atomically, so a failure leaves no half-written result.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use manus_muscle::InverseStatus;
use manus_optim::{ReachCause, Status};

use crate::anatomy::Model;
use crate::kinematics::has_passive;
use crate::output::{write_atomic, WriteError};
use crate::plot::{self, PlotError};
use crate::simulate::{
    diagnose_reserves, Frame, ReserveDiagnosis, SimConfig, Trial, MAX_DIAGNOSED_FRAMES,
};
use crate::sto::StoTable;

/// The index finger's muscles, plotted by default (the paper's figures show the index finger).
pub const INDEX_FINGER_MUSCLES: [&str; 6] = ["FDS2", "FDP2", "EDC", "EIP", "DI1", "PI1"];
/// The index finger's DoF, plotted by default.
pub const INDEX_FINGER_DOFS: [&str; 4] = [
    "mcp2_flexion",
    "mcp2_abduction",
    "pm2_flexion",
    "md2_flexion",
];

/// DoF drawn in `reserves.svg` (those with the largest peaks).
const RESERVE_PLOT_DOFS: usize = 6;

/// What to write beside the standard files.
#[derive(Debug, Clone, Default)]
pub struct ResultOptions {
    /// Also write `moment_arms.csv` (time, dof, muscle, r_m; nonzero entries).
    pub moment_arms: bool,
    /// Muscles to plot (default [`INDEX_FINGER_MUSCLES`] that the model has).
    pub muscles: Vec<String>,
    /// Where the model came from, for `summary.json`.
    pub model_origin: String,
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ResultError {
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error("no muscle named `{0}` to plot; the model's muscles are: {1}")]
    UnknownMuscle(String, String),
}

/// Median and 99th percentile of `durations` [us].
pub fn median_p99(durations: impl Iterator<Item = Duration>) -> (f64, f64) {
    let mut v: Vec<f64> = durations.map(|d| d.as_secs_f64() * 1e6).collect();
    if v.is_empty() {
        return (0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[((v.len() * 99) / 100).min(v.len() - 1)])
}

/// A short name of a frame's static status, for tables and JSON.
pub fn status_name(s: &Status) -> &'static str {
    match s {
        Status::Solved => "Solved",
        Status::SolvedWithReserves { .. } => "SolvedWithReserves",
        Status::Infeasible { .. } => "Infeasible",
        Status::MaxIterations => "MaxIterations",
        Status::FellBack => "FellBack",
        Status::NumericalError => "NumericalError",
    }
}

/// A short name of how an activation was found.
pub fn inverse_status_name(s: &InverseStatus) -> &'static str {
    match s {
        InverseStatus::Solved { .. } => "Solved",
        InverseStatus::BelowPassiveFloor { .. } => "BelowPassiveFloor",
        InverseStatus::AboveMaximum { .. } => "AboveMaximum",
        InverseStatus::NoExactSolution { .. } => "NoExactSolution",
        InverseStatus::InvalidInput => "InvalidInput",
    }
}

/// The files of `trial` as (file name, bytes), in the order they are written; the frames that
/// fell short are diagnosed here (at most [`MAX_DIAGNOSED_FRAMES`]).
pub fn result_files(
    model: &Model,
    config: &SimConfig,
    trial: &Trial,
    options: &ResultOptions,
) -> Result<Vec<(String, Vec<u8>)>, ResultError> {
    let diagnoses = diagnose_reserves(model, config, trial, MAX_DIAGNOSED_FRAMES);
    result_files_diagnosed(model, config, trial, options, &diagnoses)
}

/// [`result_files`] with the reserve diagnosis already made (by [`diagnose_reserves`] with the
/// same model, configuration and trial), for callers that also use it.
pub fn result_files_diagnosed(
    model: &Model,
    config: &SimConfig,
    trial: &Trial,
    options: &ResultOptions,
    diagnoses: &[ReserveDiagnosis],
) -> Result<Vec<(String, Vec<u8>)>, ResultError> {
    let frames = &trial.frames;
    let time: Vec<f64> = frames.iter().map(|f| f.time).collect();
    let dofs = model.joint_name().to_vec();
    let muscles = model.muscle_name().to_vec();
    let table = |what: &str, columns: &[String], rows: Vec<Vec<f64>>| StoTable {
        name: format!("{} {what}", trial.name),
        in_degrees: false,
        columns: columns.to_vec(),
        time: time.clone(),
        rows,
    };
    let per =
        |get: &dyn Fn(&Frame) -> Vec<f64>| -> Vec<Vec<f64>> { frames.iter().map(get).collect() };
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut sto = |name: &str, t: StoTable| files.push((name.to_string(), t.to_text().into()));
    sto(
        "kinematics.sto",
        table("joint angles [rad]", &dofs, per(&|f| f.q.clone())),
    );
    sto(
        "torques.sto",
        table(
            "inverse-dynamics joint torques [N m]",
            &dofs,
            per(&|f| f.torque.clone()),
        ),
    );
    if has_passive(model) {
        sto(
            "passive_torques.sto",
            table(
                "passive joint moments [N m] (ligaments, capsule; + in the DoF's direction)",
                &dofs,
                per(&|f| f.passive_torque.clone()),
            ),
        );
    }
    sto(
        "forces.sto",
        table("muscle forces [N]", &muscles, per(&|f| f.force.clone())),
    );
    sto(
        "activations.sto",
        table(
            "muscle activations [0-1]",
            &muscles,
            per(&|f| f.activation.clone()),
        ),
    );
    sto(
        "strains.sto",
        table("fibre strains [-]", &muscles, per(&|f| f.strain.clone())),
    );
    sto(
        "reserves.sto",
        table("reserve torques [N m]", &dofs, per(&|f| f.reserve.clone())),
    );
    if options.moment_arms {
        let mut csv = String::from("time,dof,muscle,r_m\n");
        for f in frames {
            for (i, m) in muscles.iter().enumerate() {
                for (j, d) in dofs.iter().enumerate() {
                    let r = f.moment_arm[(j, i)];
                    if r != 0.0 {
                        let _ = writeln!(csv, "{:.6},{d},{m},{r:.9e}", f.time);
                    }
                }
            }
        }
        files.push(("moment_arms.csv".into(), csv.into()));
    }
    if !diagnoses.is_empty() {
        files.push((
            "reserves_explained.csv".into(),
            reserves_explained_csv(&dofs, trial, diagnoses).into(),
        ));
    }
    files.push((
        "summary.json".into(),
        summary(model, config, trial, options, diagnoses).into(),
    ));

    // Plots.
    let chosen: Vec<String> = if options.muscles.is_empty() {
        INDEX_FINGER_MUSCLES
            .iter()
            .filter(|m| model.muscle_id(m).is_some())
            .map(|m| m.to_string())
            .collect()
    } else {
        options.muscles.clone()
    };
    let mut muscle_index = Vec::new();
    for name in &chosen {
        let id = model
            .muscle_id(name)
            .ok_or_else(|| ResultError::UnknownMuscle(name.clone(), muscles.join(", ")))?;
        muscle_index.push(id.index());
    }
    let dof_index: Vec<usize> = {
        let index: Vec<usize> = INDEX_FINGER_DOFS
            .iter()
            .filter_map(|d| model.joint_id(d))
            .map(|j| j.index())
            .collect();
        if index.is_empty() {
            (0..dofs.len().min(6)).collect()
        } else {
            index
        }
    };
    let series = |index: &[usize], names: &[String], get: &dyn Fn(usize, usize) -> f64| {
        index
            .iter()
            .map(|&i| {
                (
                    names[i].clone(),
                    (0..frames.len()).map(|k| get(k, i)).collect(),
                )
            })
            .collect::<Vec<(String, Vec<f64>)>>()
    };
    let deg = 180.0 / std::f64::consts::PI;
    let plots = [
        (
            "angles.svg",
            plot::time_series_svg(
                &format!("{}: joint angles", trial.name),
                "angle [deg]",
                &time,
                &series(&dof_index, &dofs, &|k, j| frames[k].q[j] * deg),
            )?,
        ),
        (
            "torques.svg",
            plot::time_series_svg(
                &format!("{}: joint torques (inverse dynamics)", trial.name),
                "torque [N m]",
                &time,
                &series(&dof_index, &dofs, &|k, j| frames[k].torque[j]),
            )?,
        ),
        (
            "forces.svg",
            plot::time_series_svg(
                &format!("{}: muscle forces", trial.name),
                "force [N]",
                &time,
                &series(&muscle_index, &muscles, &|k, i| frames[k].force[i]),
            )?,
        ),
        (
            "activations.svg",
            plot::time_series_svg(
                &format!("{}: muscle activations", trial.name),
                "activation [0-1]",
                &time,
                &series(&muscle_index, &muscles, &|k, i| frames[k].activation[i]),
            )?,
        ),
        (
            "activation_heatmap.svg",
            plot::heat_map_svg(
                &format!(
                    "{}: activations of all {} muscles",
                    trial.name,
                    muscles.len()
                ),
                &time,
                &muscles,
                &frames
                    .iter()
                    .map(|f| f.activation.clone())
                    .collect::<Vec<_>>(),
                100,
            )?,
        ),
    ];
    for (name, svg) in plots {
        files.push((name.into(), svg.into()));
    }
    // The reserve torques of the DoF that needed them, beside the certified least reserve of
    // each diagnosed frame (its 2-norm over all DoF): where the model falls short, and that no
    // solver could do with less.
    let peak = |j: usize| {
        frames
            .iter()
            .map(|f| f.reserve[j].abs())
            .fold(0.0, f64::max)
    };
    let mut reserve_dofs: Vec<usize> = (0..dofs.len())
        .filter(|&j| peak(j) > manus_optim::RESERVE_THRESHOLD)
        .collect();
    let n_reserve_dofs = reserve_dofs.len();
    // The six largest, for a readable plot (reserves.sto has them all).
    reserve_dofs.sort_by(|&a, &b| peak(b).total_cmp(&peak(a)));
    reserve_dofs.truncate(RESERVE_PLOT_DOFS);
    reserve_dofs.sort_unstable();
    if !reserve_dofs.is_empty() {
        let mut lines = series(&reserve_dofs, &dofs, &|k, j| frames[k].reserve[j] * 1e3);
        if diagnoses.len() == frames.iter().filter(|f| f.fell_short()).count() {
            let mut least = vec![0.0; frames.len()];
            for d in diagnoses.iter() {
                least[d.frame] = d.reach.certified_bound.max(0.0) * 1e3;
            }
            lines.push(("certified least |reserve|".to_string(), least));
        }
        files.push((
            "reserves.svg".into(),
            plot::time_series_svg(
                &if n_reserve_dofs > reserve_dofs.len() {
                    format!(
                        "{}: reserve torques ({} largest of {n_reserve_dofs} DoF)",
                        trial.name,
                        reserve_dofs.len()
                    )
                } else {
                    format!("{}: reserve torques", trial.name)
                },
                "reserve torque [mN m]",
                &time,
                &lines,
            )?
            .into(),
        ));
    }
    Ok(files)
}

/// Writes `files` into `dir` (created if needed), each atomically; returns the paths.
pub fn write_files(dir: &Path, files: &[(String, Vec<u8>)]) -> Result<Vec<PathBuf>, WriteError> {
    let mut written = Vec::with_capacity(files.len());
    for (name, bytes) in files {
        let path = dir.join(name);
        write_atomic(&path, bytes)?;
        written.push(path);
    }
    Ok(written)
}

/// What `manus simulate` does after the run: diagnoses the frames that needed reserves
/// (at most [`crate::simulate::MAX_DIAGNOSED_FRAMES`]) and writes every result file of the
/// trial into `out`. Returns the files written and the diagnoses (for a summary).
pub fn write_simulation(
    out: &Path,
    model: &Model,
    config: &SimConfig,
    trial: &Trial,
    options: &ResultOptions,
) -> Result<(Vec<PathBuf>, Vec<ReserveDiagnosis>), crate::Error> {
    let diagnoses = crate::simulate::diagnose_reserves(
        model,
        config,
        trial,
        crate::simulate::MAX_DIAGNOSED_FRAMES,
    );
    let files = result_files_diagnosed(model, config, trial, options, &diagnoses)?;
    Ok((write_files(out, &files)?, diagnoses))
}

/// One line per frame that used reserves (or was infeasible without them): the gap to what the
/// muscles can make, the certified lower bounds on any reserve (with the muscles as they are,
/// and a thousand times stronger), the shortfall |tau - R F| of the frame's forces (the reserve
/// used, or the torque left unmet), the cause, and the DoF torques the muscles fall short in (the direction's
/// three largest components).
fn reserves_explained_csv(
    dofs: &[String],
    trial: &Trial,
    diagnoses: &[ReserveDiagnosis],
) -> String {
    let mut csv = String::from(
        "time,cause,gap_nm,certified_lower_bound_nm,certified_lower_bound_1000x_stronger_nm,shortfall_nm,direction\n",
    );
    for d in diagnoses {
        let mut parts: Vec<(usize, f64)> = d.reach.direction.iter().copied().enumerate().collect();
        parts.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        let direction: Vec<String> = parts
            .iter()
            .take(3)
            .filter(|(_, w)| w.abs() >= 0.05)
            .map(|(j, w)| format!("{}:{w:+.2}", dofs[*j]))
            .collect();
        let _ = writeln!(
            csv,
            "{:.6},{},{:.9e},{:.9e},{:.9e},{:.9e},{}",
            trial.frames[d.frame].time,
            cause_name(d.cause),
            d.reach.distance,
            d.reach.certified_bound,
            d.reach.certified_bound_unbounded,
            d.shortfall,
            direction.join(" ")
        );
    }
    csv
}

/// How many diagnosed frames have each cause, by [`cause_name`].
pub fn cause_counts(diagnoses: &[ReserveDiagnosis]) -> BTreeMap<&'static str, usize> {
    let mut counts = BTreeMap::new();
    for d in diagnoses {
        *counts.entry(cause_name(d.cause)).or_default() += 1;
    }
    counts
}

/// [`cause_counts`] as text, "geometry 199, capacity 2" ("none" if no frame was diagnosed).
pub fn cause_counts_text(diagnoses: &[ReserveDiagnosis]) -> String {
    let list: Vec<String> = cause_counts(diagnoses)
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    if list.is_empty() {
        "none".into()
    } else {
        list.join(", ")
    }
}

/// The name of a [`ReachCause`] in the result files.
pub fn cause_name(c: ReachCause) -> &'static str {
    match c {
        ReachCause::Reachable => "reachable",
        ReachCause::Geometry => "geometry",
        ReachCause::Capacity => "capacity",
    }
}

fn summary(
    model: &Model,
    config: &SimConfig,
    trial: &Trial,
    options: &ResultOptions,
    diagnoses: &[ReserveDiagnosis],
) -> String {
    let frames = &trial.frames;
    let dofs = model.joint_name();
    let counts = trial.status_counts();
    // Frames that needed reserves, as [first, last] runs.
    let mut reserve_runs: Vec<[usize; 2]> = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        if matches!(f.status, Status::SolvedWithReserves { .. }) {
            match reserve_runs.last_mut() {
                Some(run) if run[1] + 1 == k => run[1] = k,
                _ => reserve_runs.push([k, k]),
            }
        }
    }
    let n_reserve_frames = trial.frames_with_reserves();
    let mut activation_counts = BTreeMap::<&str, usize>::new();
    for f in frames {
        for s in &f.activation_status {
            *activation_counts.entry(inverse_status_name(s)).or_default() += 1;
        }
    }
    let largest_reserve: serde_json::Map<String, serde_json::Value> = dofs
        .iter()
        .zip(trial.largest_reserve())
        .filter(|(_, v)| v.abs() > manus_optim::RESERVE_THRESHOLD)
        .map(|(d, v)| (d.clone(), serde_json::json!(v)))
        .collect();
    // The passive moment of every joint that has a passive element: its largest value (signed)
    // over the movement (passive_torques.sto has every frame).
    let passive: serde_json::Map<String, serde_json::Value> = dofs
        .iter()
        .zip(trial.largest_passive_torque())
        .enumerate()
        .filter(|(j, _)| model.joint_passive()[*j].is_some())
        .map(|(_, (d, v))| (d.clone(), serde_json::json!(v)))
        .collect();
    // Why frames needed reserves, or were infeasible without them (reserves_explained.csv has
    // each frame): frames whose gap is of geometry or capacity, frames the solver put reserves
    // on although the muscles could reach the torques ("reachable", a solver weakness), and
    // those not diagnosed (beyond MAX_DIAGNOSED_FRAMES, or the conic solve failed).
    let short_frames = frames.iter().filter(|f| f.fell_short()).count();
    let undiagnosed = short_frames.saturating_sub(diagnoses.len());
    let reserve_causes = serde_json::json!({
        "frames": cause_counts(diagnoses),
        "undiagnosed_frames": undiagnosed,
        "largest_gap_nm": diagnoses.iter().map(|d| d.reach.distance).fold(0.0f64, f64::max),
        "frames_with_certified_gap": diagnoses.iter().filter(|d| d.reach.certified_bound > 0.0).count(),
    });
    let stage = |get: &dyn Fn(&Frame) -> Duration| {
        let (median, p99) = median_p99(frames.iter().map(get));
        serde_json::json!({ "median_us": median, "p99_us": p99 })
    };
    let (total_median, _) = median_p99(frames.iter().map(|f| f.times.total()));
    let dt = if frames.len() > 1 {
        (frames[frames.len() - 1].time - frames[0].time) / (frames.len() - 1) as f64
    } else {
        0.0
    };
    let worst_residual = frames
        .iter()
        .map(|f| f.torque_residual)
        .fold(0.0f64, f64::max);
    let value = serde_json::json!({
        "model": {
            "name": model.name(),
            "origin": options.model_origin,
            "n_dof": model.n_dof(),
            "n_muscles": model.n_muscles(),
        },
        "motion": { "name": trial.name, "frames": frames.len(), "dt_s": dt },
        "config": {
            "solver": format!("{:?}", config.solver),
            "bounds": format!("{:?}", config.bounds),
            "reserve_cost": config.reserve_cost,
            "gravity": config.gravity,
            "criterion": format!("{:?}", config.criterion),
            "strain_mode": format!("{:?}", config.strain_mode),
        },
        "statuses": counts,
        "frames_with_reserves": n_reserve_frames,
        "reserve_frame_runs": reserve_runs,
        "activation_statuses": activation_counts,
        "largest_reserve_torque_nm": largest_reserve,
        "largest_passive_torque_nm": passive,
        "reserve_causes": reserve_causes,
        "worst_torque_residual_nm": worst_residual,
        "mean_static_iterations": frames.iter().map(|f| f.iterations).sum::<usize>() as f64
            / frames.len().max(1) as f64,
        "latency": {
            "kinematics": stage(&|f| f.times.kinematics),
            "inverse_dynamics": stage(&|f| f.times.inverse_dynamics),
            "static_optimisation": stage(&|f| f.times.static_optimisation),
            "activation": stage(&|f| f.times.activation),
            "frame": stage(&|f| f.times.total()),
            "real_time_factor": if total_median > 0.0 { dt * 1e6 / total_median } else { 0.0 },
        },
    });
    let mut text = serde_json::to_string_pretty(&value).unwrap_or_default();
    text.push('\n');
    text
}
