//! A run's running statistics, kept as its frames come in memory that does not grow with the
//! run: what `summary.json` and the terminal summary report (status counts, reserve runs,
//! largest reserve, passive and stop moment per DoF, activation statuses, worst residual, and
//! the latency medians and p99 from a uniform sample of at most [`TIMING_SAMPLE`] frames).

use std::collections::BTreeMap;
use std::time::Duration;

use manus_optim::Status;

use crate::sim::simulate::Frame;

/// Frames whose stage times the latency figures are taken from, at most (a uniform sample of
/// a longer run, seeded: the same run gives the same sample).
pub const TIMING_SAMPLE: usize = 100_000;
/// Runs of frames with reserves listed in `summary.json`, at most (the rest are counted).
pub const MAX_RESERVE_RUNS: usize = 10_000;

/// Running statistics of a run: what `summary.json` and the terminal summary report.
#[derive(Debug, Clone, Default)]
pub struct RunStats {
    pub frames: usize,
    pub first_time: f64,
    pub last_time: f64,
    pub statuses: BTreeMap<&'static str, usize>,
    pub frames_with_reserves: usize,
    /// Frames that needed reserves, as [first, last] runs (the first [`MAX_RESERVE_RUNS`]).
    pub reserve_runs: Vec<[usize; 2]>,
    /// Runs beyond [`MAX_RESERVE_RUNS`], not listed.
    pub reserve_runs_unlisted: usize,
    /// Frames that fell short (reserves used, or infeasible without them).
    pub short_frames: usize,
    pub activation_statuses: BTreeMap<&'static str, usize>,
    /// Per DoF, the reserve largest in magnitude, with its sign [N m].
    pub largest_reserve: Vec<f64>,
    /// Per DoF, the passive moment largest in magnitude, with its sign [N m].
    pub largest_passive: Vec<f64>,
    /// Per DoF, the stop reaction largest in magnitude, with its sign [N m].
    pub largest_stop: Vec<f64>,
    /// Frames in which some stop carries more than [`manus_optim::RESERVE_THRESHOLD`].
    pub frames_on_stops: usize,
    /// Per DoF, the drift from the movement's angle largest in magnitude, with its sign [rad].
    pub largest_drift: Vec<f64>,
    /// The frame with the largest reserve: (time, DoF, torque).
    pub worst_reserve: Option<(f64, usize, f64)>,
    pub worst_residual: f64,
    pub iterations: usize,
    /// Stage times (kinematics, inverse dynamics, static optimisation, activation, total) of
    /// the sampled frames.
    timing: Vec<[Duration; 5]>,
    seen_for_timing: u64,
    rng: u64,
}

impl RunStats {
    pub(crate) fn new(n_dof: usize) -> RunStats {
        RunStats {
            largest_reserve: vec![0.0; n_dof],
            largest_passive: vec![0.0; n_dof],
            largest_stop: vec![0.0; n_dof],
            largest_drift: vec![0.0; n_dof],
            rng: 0x9E37_79B9_7F4A_7C15,
            ..RunStats::default()
        }
    }

    pub(crate) fn push(&mut self, k: usize, f: &Frame) {
        if self.frames == 0 {
            self.first_time = f.time;
        }
        self.frames += 1;
        self.last_time = f.time;
        *self.statuses.entry(f.status.name()).or_default() += 1;
        if let Status::SolvedWithReserves { dof, torque } = f.status {
            self.frames_with_reserves += 1;
            let listed = self.reserve_runs.len();
            match self.reserve_runs.last_mut() {
                Some(run) if run[1] + 1 == k => run[1] = k,
                _ if listed < MAX_RESERVE_RUNS => self.reserve_runs.push([k, k]),
                _ => self.reserve_runs_unlisted += 1,
            }
            if self
                .worst_reserve
                .is_none_or(|(_, _, t)| torque.abs() > t.abs())
            {
                self.worst_reserve = Some((f.time, dof, torque));
            }
        }
        self.short_frames += usize::from(f.fell_short());
        for s in &f.activation_status {
            *self.activation_statuses.entry(s.name()).or_default() += 1;
        }
        for (big, r) in self.largest_reserve.iter_mut().zip(&f.reserve) {
            if r.abs() > big.abs() {
                *big = *r;
            }
        }
        for (big, p) in self.largest_passive.iter_mut().zip(&f.passive_torque) {
            if p.abs() > big.abs() {
                *big = *p;
            }
        }
        let mut on_stop = false;
        for (big, p) in self.largest_stop.iter_mut().zip(&f.stop_torque) {
            on_stop |= p.abs() > manus_optim::RESERVE_THRESHOLD;
            if p.abs() > big.abs() {
                *big = *p;
            }
        }
        self.frames_on_stops += usize::from(on_stop);
        for (big, d) in self.largest_drift.iter_mut().zip(&f.drift) {
            if d.abs() > big.abs() {
                *big = *d;
            }
        }
        self.worst_residual = self.worst_residual.max(f.torque_residual);
        self.iterations += f.iterations;
        // Reservoir sampling (Vitter's algorithm R) with a xorshift generator.
        let t = &f.times;
        let times = [
            t.kinematics,
            t.inverse_dynamics,
            t.static_optimisation,
            t.activation,
            t.total(),
        ];
        self.seen_for_timing += 1;
        if self.timing.len() < TIMING_SAMPLE {
            self.timing.push(times);
        } else {
            self.rng ^= self.rng << 13;
            self.rng ^= self.rng >> 7;
            self.rng ^= self.rng << 17;
            let slot = self.rng % self.seen_for_timing;
            if (slot as usize) < TIMING_SAMPLE {
                self.timing[slot as usize] = times;
            }
        }
    }

    /// Median and p99 [us] of stage `k` (0 kinematics, 1 inverse dynamics, 2 static
    /// optimisation, 3 activation, 4 the whole frame) over the sampled frames.
    pub fn latency(&self, k: usize) -> (f64, f64) {
        median_p99(self.timing.iter().map(|t| t[k]))
    }

    /// The mean time step [s].
    pub fn dt(&self) -> f64 {
        if self.frames > 1 {
            (self.last_time - self.first_time) / (self.frames - 1) as f64
        } else {
            0.0
        }
    }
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
