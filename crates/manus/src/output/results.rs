//! A simulated trial as files: OpenSim `.sto` tables, `summary.json`, `reserves_explained.csv`,
//! SVG plots and optionally the moment arms in long format. They are made by a
//! [`crate::output::sink::ResultSink`] as frames come, and a folder of them is replaced whole
//! or not at all. This module holds what they are made of: names, the summary, the diagnosis
//! table.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::anatomy::Model;
use crate::common_error::{CommonError, ErrorKind};
use crate::output::atomic::WriteError;
use crate::output::plot::PlotError;
use crate::output::stats::{RunStats, TIMING_SAMPLE};
use crate::sim::diagnosis::ReserveDiagnosis;
use crate::sim::simulate::SimConfig;

/// Result files as (name, bytes), in the order they are written.
pub type Files = Vec<(String, Vec<u8>)>;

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
pub(crate) const RESERVE_PLOT_DOFS: usize = 6;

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
    /// A folder that may not be replaced, a frame that does not fit the run.
    #[error(transparent)]
    Common(#[from] CommonError),
    /// A frame's posture the 3D page cannot draw.
    #[error(transparent)]
    Posture(#[from] crate::kinematics::PostureError),
}

impl ResultError {
    /// Whether this is the input's fault (a muscle that is not there, a folder that is not a
    /// result set) or the machine's (a file that cannot be written).
    pub fn kind(&self) -> ErrorKind {
        match self {
            ResultError::Plot(_) | ResultError::Write(_) => ErrorKind::Io,
            ResultError::Common(e) => e.kind(),
            ResultError::UnknownMuscle(..) | ResultError::Posture(_) => ErrorKind::Input,
        }
    }
}

/// One line per frame that used reserves (or was infeasible without them): the gap to what the
/// muscles can make, the certified lower bounds on any reserve (with the muscles as they are,
/// and a thousand times stronger), the shortfall |tau - R F| of the frame's forces (the reserve
/// used, or the torque left unmet), the cause, and the DoF torques the muscles fall short in (the direction's
/// three largest components).
pub(crate) fn reserves_explained_csv(
    dofs: &[String],
    time_of: &dyn Fn(usize) -> f64,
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
            time_of(d.frame),
            d.cause.name(),
            d.reach.distance,
            d.reach.certified_bound,
            d.reach.certified_bound_unbounded,
            d.shortfall,
            direction.join(" ")
        );
    }
    csv
}

/// How many diagnosed frames have each cause, by [`manus_optim::ReachCause::name`].
pub fn cause_counts(diagnoses: &[ReserveDiagnosis]) -> BTreeMap<&'static str, usize> {
    let mut counts = BTreeMap::new();
    for d in diagnoses {
        *counts.entry(d.cause.name()).or_default() += 1;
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

pub(crate) fn summary_json(
    model: &Model,
    config: &SimConfig,
    name: &str,
    stats: &RunStats,
    options: &ResultOptions,
    diagnoses: &[ReserveDiagnosis],
) -> String {
    let dofs = model.joint_name();
    let largest_reserve: serde_json::Map<String, serde_json::Value> = dofs
        .iter()
        .zip(&stats.largest_reserve)
        .filter(|(_, v)| v.abs() > manus_optim::RESERVE_THRESHOLD)
        .map(|(d, v)| (d.clone(), serde_json::json!(v)))
        .collect();
    // The passive moment of every joint that has a passive element or a band across it: its
    // largest value (signed) over the movement (passive_torques.sto has every frame).
    let passive: serde_json::Map<String, serde_json::Value> = dofs
        .iter()
        .zip(&stats.largest_passive)
        .enumerate()
        .filter(|(j, _)| crate::kinematics::passive::joint_has_passive(model, *j))
        .map(|(_, (d, v))| (d.clone(), serde_json::json!(v)))
        .collect();
    // The reaction of every DoF with a stop: its largest value (signed) over the movement
    // (stop_torques.sto has every frame).
    let stops = config.joint_stops && !model.stops().is_empty();
    let stop_torque: serde_json::Map<String, serde_json::Value> = dofs
        .iter()
        .zip(&stats.largest_stop)
        .enumerate()
        .filter(|(j, _)| stops && model.stops().iter().any(|s| s.joint.index() == *j))
        .map(|(_, (d, v))| (d.clone(), serde_json::json!(v)))
        .collect();
    // The drift of every joint that may settle: its largest value (signed, degrees) over the
    // movement (settle_drift.sto has every frame, in radians).
    let drift: serde_json::Map<String, serde_json::Value> = dofs
        .iter()
        .zip(&stats.largest_drift)
        .enumerate()
        .filter(|(j, _)| config.settle && model.joint_settle()[*j].is_some())
        .map(|(_, (d, v))| (d.clone(), serde_json::json!(v.to_degrees())))
        .collect();
    // Why frames needed reserves, or were infeasible without them (reserves_explained.csv has
    // each frame): frames whose gap is of geometry or capacity, frames the solver put reserves
    // on although the muscles could reach the torques ("reachable", a solver weakness), and
    // those not diagnosed (beyond MAX_DIAGNOSED_FRAMES, or the conic solve failed).
    let undiagnosed = stats.short_frames.saturating_sub(diagnoses.len());
    let reserve_causes = serde_json::json!({
        "frames": cause_counts(diagnoses),
        "undiagnosed_frames": undiagnosed,
        "largest_gap_nm": diagnoses.iter().map(|d| d.reach.distance).fold(0.0f64, f64::max),
        "frames_with_certified_gap": diagnoses.iter().filter(|d| d.reach.certified_bound > 0.0).count(),
    });
    let stage = |k: usize| {
        let (median, p99) = stats.latency(k);
        serde_json::json!({ "median_us": median, "p99_us": p99 })
    };
    let (total_median, _) = stats.latency(4);
    let dt = stats.dt();
    let mut value = serde_json::json!({
        "model": {
            "name": model.name(),
            "origin": options.model_origin,
            "n_dof": model.n_dof(),
            "n_muscles": model.n_muscles(),
        },
        "motion": { "name": name, "frames": stats.frames, "dt_s": dt },
        "config": {
            "solver": format!("{:?}", config.solver),
            "bounds": format!("{:?}", config.bounds),
            "reserve_cost": config.reserve_cost,
            "gravity": config.gravity,
            "criterion": format!("{:?}", config.criterion),
            "strain_mode": format!("{:?}", config.strain_mode),
            "joint_stops": config.joint_stops,
            "settle": config.settle,
        },
        "statuses": stats.statuses,
        "frames_with_reserves": stats.frames_with_reserves,
        "reserve_frame_runs": stats.reserve_runs,
        "activation_statuses": stats.activation_statuses,
        "largest_reserve_torque_nm": largest_reserve,
        "largest_passive_torque_nm": passive,
        "frames_on_stops": stats.frames_on_stops,
        "largest_stop_torque_nm": stop_torque,
        "largest_settle_drift_deg": drift,
        "reserve_causes": reserve_causes,
        "worst_torque_residual_nm": stats.worst_residual,
        "mean_static_iterations": stats.iterations as f64 / stats.frames.max(1) as f64,
        "latency": {
            "kinematics": stage(0),
            "inverse_dynamics": stage(1),
            "static_optimisation": stage(2),
            "activation": stage(3),
            "frame": stage(4),
            "real_time_factor": if total_median > 0.0 { dt * 1e6 / total_median } else { 0.0 },
        },
    });
    if stats.reserve_runs_unlisted > 0 {
        value["reserve_frame_runs_unlisted"] = serde_json::json!(stats.reserve_runs_unlisted);
    }
    if stats.frames > TIMING_SAMPLE {
        value["latency"]["sampled_frames"] = serde_json::json!(TIMING_SAMPLE);
    }
    let mut text = serde_json::to_string_pretty(&value).unwrap_or_default();
    text.push('\n');
    text
}
