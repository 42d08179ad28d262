//! `manus bench`: per-stage latency of the simulator on this machine, and the fast static
//! solver against clarabel (kept across frames) on the same frames, measured in the same run.

use std::fmt::Write as _;
use std::sync::Arc;
use std::time::Duration;

use crate::anatomy::Model;
use crate::input::trajectory::Trajectory;
use crate::output::stats::median_p99;
use crate::sim::simulate::{Frame, SimConfig, SimError, Simulator, SolverKind};

/// The name of the static-optimisation stage in [`BenchReport::stages`].
const STATIC_STAGE: &str = "static optimisation";

/// Latency figures of one benchmark run [us].
#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    pub frames: usize,
    /// (stage, median, p99) for each stage and the whole frame (last).
    pub stages: Vec<(&'static str, f64, f64)>,
    /// Static-optimisation (median, p99) with clarabel kept across frames [us]; `None` when
    /// the reference was not run.
    pub clarabel: Option<(f64, f64)>,
}

impl BenchReport {
    /// Median latency of a whole frame [us].
    pub fn frame_median(&self) -> f64 {
        self.stages.last().map(|s| s.1).unwrap_or(0.0)
    }

    /// Fast static solve versus clarabel's, as a ratio of medians (`None` without the
    /// reference).
    pub fn so_speedup(&self) -> Option<f64> {
        let fast = self
            .stages
            .iter()
            .find(|s| s.0 == STATIC_STAGE)
            .map(|s| s.1)
            .unwrap_or(0.0);
        let (clarabel, _) = self.clarabel?;
        Some(if fast > 0.0 { clarabel / fast } else { 0.0 })
    }

    pub fn to_text(&self, model: &Model, motion: &str, config: &SimConfig) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "manus bench: `{motion}` on `{}` ({} DoF, {} muscles), {} frames, one core, \
             bounds {:?}, reserves {}",
            model.name(),
            model.n_dof(),
            model.n_muscles(),
            self.frames,
            config.bounds,
            match config.reserve_cost {
                Some(c) => format!("cost {c:e}"),
                None => "off".into(),
            }
        );
        let _ = writeln!(
            s,
            "{:<24} {:>12} {:>12}",
            "stage", "median [us]", "p99 [us]"
        );
        for (name, median, p99) in &self.stages {
            let _ = writeln!(s, "{name:<24} {median:>12.2} {p99:>12.2}");
        }
        if let Some((median, p99)) = self.clarabel {
            let _ = writeln!(
                s,
                "{:<24} {median:>12.2} {p99:>12.2}",
                "static opt. (clarabel)"
            );
        }
        let m = self.frame_median();
        if m > 0.0 {
            let _ = writeln!(s, "frames per second: {:.0}", 1e6 / m);
            let _ = writeln!(s, "real-time factor at 100 Hz: {:.1}", 1e4 / m);
            let _ = writeln!(s, "real-time factor at 1 kHz: {:.2}", 1e3 / m);
        }
        if let Some(speedup) = self.so_speedup() {
            let _ = writeln!(s, "so_speedup_vs_clarabel: {speedup:.1}");
        }
        s
    }
}

/// Runs `t` through the simulator `passes` times with the fast solver (after one warm-up pass)
/// and, if `with_clarabel`, once with clarabel, and reports the latencies.
pub fn run(
    model: &Arc<Model>,
    t: &Trajectory,
    config: &SimConfig,
    passes: usize,
    with_clarabel: bool,
) -> Result<BenchReport, SimError> {
    let fast_config = SimConfig {
        solver: SolverKind::Fast,
        ..config.clone()
    };
    let mut sim = Simulator::new(Arc::clone(model), fast_config)?;
    sim.run(t)?;
    let mut frames: Vec<Frame> = Vec::with_capacity(passes * t.n_frames());
    for _ in 0..passes.max(1) {
        frames.extend(sim.run(t)?.frames);
    }
    let clarabel = if with_clarabel {
        let clarabel_config = SimConfig {
            solver: SolverKind::Clarabel,
            ..config.clone()
        };
        let mut reference = Simulator::new(Arc::clone(model), clarabel_config)?;
        let trial = reference.run(t)?;
        Some(median_p99(
            trial.frames.iter().map(|f| f.times.static_optimisation),
        ))
    } else {
        None
    };
    let stage = |name: &'static str, get: fn(&Frame) -> Duration| {
        let (median, p99) = median_p99(frames.iter().map(get));
        (name, median, p99)
    };
    Ok(BenchReport {
        frames: frames.len(),
        stages: vec![
            stage("kinematics + R", |f| f.times.kinematics),
            stage("inverse dynamics", |f| f.times.inverse_dynamics),
            stage(STATIC_STAGE, |f| f.times.static_optimisation),
            stage("activation/strain", |f| f.times.activation),
            stage("whole frame", |f| f.times.total()),
        ],
        clarabel,
    })
}

/// Frame rates of [`crate::sim::simulate::run_many`] on one core and on `threads` cores, from one
/// measurement of each.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchScaling {
    pub trials: usize,
    pub frames_per_trial: usize,
    pub threads: usize,
    /// Frames per second, all trials, wall clock.
    pub one_core_fps: f64,
    pub many_core_fps: f64,
}

impl BatchScaling {
    /// many-core rate / (threads x one-core rate): 1 is perfect scaling.
    pub fn efficiency(&self) -> f64 {
        self.many_core_fps / (self.threads as f64 * self.one_core_fps)
    }

    pub fn to_text(&self) -> String {
        format!(
            "run_many: {} trials of {} frames\n  1 thread:  {:.0} frames/s\n  {} threads: {:.0} \
             frames/s ({:.2}x, efficiency {:.2})\n",
            self.trials,
            self.frames_per_trial,
            self.one_core_fps,
            self.threads,
            self.many_core_fps,
            self.many_core_fps / self.one_core_fps,
            self.efficiency()
        )
    }
}

/// The most frames [`batch_scaling`] holds, all trials together (run_many keeps every frame,
/// ~9 kB each for hand38: about 2 GB).
pub const MAX_BATCH_FRAMES: usize = 250_000;

/// `t` played `repeats` times in a row (time continuing), for trials of a chosen length.
pub fn repeated(t: &Trajectory, repeats: usize) -> Trajectory {
    let n = t.n_frames();
    let dt = if n > 1 { t.time[1] - t.time[0] } else { 0.01 };
    let span = t.time.last().copied().unwrap_or(0.0) - t.time.first().copied().unwrap_or(0.0) + dt;
    let mut out = Trajectory {
        name: format!("{} x{repeats}", t.name),
        time: Vec::with_capacity(n * repeats),
        q: Vec::with_capacity(n * repeats),
        qd: Vec::with_capacity(n * repeats),
        qdd: Vec::with_capacity(n * repeats),
        loads: Vec::with_capacity(n * repeats),
        warnings: t.warnings.clone(),
    };
    for r in 0..repeats {
        out.time.extend(t.time.iter().map(|x| x + r as f64 * span));
        out.q.extend(t.q.iter().cloned());
        out.qd.extend(t.qd.iter().cloned());
        out.qdd.extend(t.qdd.iter().cloned());
        out.loads.extend(t.loads.iter().cloned());
    }
    out
}

/// Frames a trial of [`batch_scaling`] has at least (the movement is repeated to reach them).
pub const BATCH_TRIAL_FRAMES: usize = 1000;

/// Runs `trials` copies of `t`, repeated to at least [`BATCH_TRIAL_FRAMES`] frames, through
/// [`crate::sim::simulate::run_many`] in a rayon pool of one thread and in one of `threads`, after a
/// warm-up, and reports both frame rates. No trials or threads, or more than
/// [`MAX_BATCH_FRAMES`] frames in all, is an error naming `--batch` / `--threads`.
pub fn batch_scaling(
    model: &Arc<Model>,
    t: &Trajectory,
    config: &SimConfig,
    trials: usize,
    threads: usize,
) -> Result<BatchScaling, crate::Error> {
    if threads == 0 || trials == 0 {
        return Err(crate::Error::invalid_value(
            "--batch/--threads",
            "both take a positive number",
        ));
    }
    let t = &repeated(t, BATCH_TRIAL_FRAMES.div_ceil(t.n_frames().max(1)));
    // run_many keeps every frame of every trial.
    if trials.saturating_mul(t.n_frames()) > MAX_BATCH_FRAMES {
        return Err(crate::Error::invalid_value(
            "--batch",
            format!(
                "{trials} trials of {} frames is more than the {MAX_BATCH_FRAMES} frames a batch \
                 benchmark holds in memory; use fewer trials",
                t.n_frames()
            ),
        ));
    }
    let jobs = vec![t.clone(); trials];
    let rate = |n: usize| -> Result<f64, crate::Error> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| crate::Error::invalid_value("--batch", e.to_string()))?;
        let run = || pool.install(|| crate::sim::simulate::run_many(model, config, &jobs));
        // Warm-up (page faults, caches), then the timed run.
        for r in run() {
            r?;
        }
        let start = std::time::Instant::now();
        for r in run() {
            r?;
        }
        Ok((jobs.len() * t.n_frames()) as f64 / start.elapsed().as_secs_f64())
    };
    Ok(BatchScaling {
        trials: jobs.len(),
        frames_per_trial: t.n_frames(),
        threads,
        one_core_fps: rate(1)?,
        many_core_fps: rate(threads)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_movement_continues_in_time_and_repeats_its_postures() {
        let model = crate::anatomy::default_model();
        let t = crate::input::motions::load("pinch", &model, Default::default()).unwrap();
        let r = repeated(&t, 3);
        let n = t.n_frames();
        assert_eq!(r.n_frames(), 3 * n);
        let dt = t.time[1] - t.time[0];
        for k in 1..r.n_frames() {
            assert!((r.time[k] - r.time[k - 1] - dt).abs() < 1e-9, "frame {k}");
        }
        assert_eq!(r.q[2 * n + 7], t.q[7]);
        assert_eq!(r.qdd[n + 3], t.qdd[3]);
    }
}
