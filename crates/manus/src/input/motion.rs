//! Movements as data: a [`MotionSpec`] (RON) names key postures in degrees, phases that move
//! to them, and external loads; [`Motion::compile`] checks it against a model once, and
//! [`Motion::sample`] gives q, qd, qdd and the loads at any time, analytically.
//!
//! Each phase moves from the previous phase's posture (the base posture first) to its own
//! along a minimum-jerk (quintic) profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 (Flash & Hogan
//! 1985), so q, qd and qdd are continuous, with zero velocity and acceleration at every phase
//! boundary: the movement stops at each posture. A phase marked `through` does not stop at its
//! posture: it and the phases after it, up to the next phase without the mark, form one
//! stroke, the minimum-jerk trajectory through the postures as via-points at the phases' end
//! times (Flash & Hogan 1985's via-point solution): in each phase a quintic per DoF, with
//! position, velocity, acceleration, jerk and snap continuous at the via-points and velocity
//! and acceleration zero at the stroke's ends (`stroke_derivatives`). A person closing a hand
//! through three postures does not stop at the first two.
//!
//! Load scales are interpolated phase by phase along the minimum-jerk profile, from the
//! previous phase's values to this phase's (0 where a phase does not name a load), `through`
//! or not.

use std::collections::BTreeMap;

use crate::anatomy::Model;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::kinematics::{ExternalLoad, LoadFrame};

/// The default sampling step [s] (the paper's, section 3.2).
pub const DEFAULT_DT: f64 = 0.01;

/// A movement as a person writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Sampling step [s].
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Joint angles [deg] every posture starts from; DoF not named here take 0 clipped into
    /// their range.
    #[serde(default)]
    pub base: BTreeMap<String, f64>,
    /// Named key postures: joint angles [deg] over the base posture.
    pub postures: BTreeMap<String, BTreeMap<String, f64>>,
    /// Loads the phases can switch on, by name.
    #[serde(default)]
    pub loads: BTreeMap<String, LoadSpec>,
    /// The movement, in order.
    pub phases: Vec<PhaseSpec>,
}

fn default_dt() -> f64 {
    DEFAULT_DT
}

/// One phase: move to a posture over a duration, with load scales reached at its end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    pub name: String,
    /// [s]
    pub duration: f64,
    /// The posture reached at the end of the phase.
    pub to: String,
    /// Scale of each named load at the end of the phase (0 for loads not named).
    #[serde(default)]
    pub loads: BTreeMap<String, f64>,
    /// Pass through `to` without stopping (a via-point): this phase and the next move as one
    /// stroke (see the module docs). The last phase cannot be `through`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub through: bool,
}

/// An external load at full scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum LoadSpec {
    /// A force [N] at a site.
    SiteForce {
        site: String,
        force: [f64; 3],
        #[serde(default = "world")]
        frame: FrameSpec,
    },
    /// A contact between two sites (fingertips in a pinch): equal and opposite forces of
    /// `force` [N] along the line between them, pushing them apart.
    Contact { a: String, b: String, force: f64 },
    /// A moment [N m] and a force [N] at a body's origin.
    Wrench {
        body: String,
        moment: [f64; 3],
        force: [f64; 3],
        #[serde(default = "world")]
        frame: FrameSpec,
    },
}

/// Coordinates of a load's vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FrameSpec {
    World,
    Body,
}

fn world() -> FrameSpec {
    FrameSpec::World
}

/// Something in a motion spec that does not fit the model, or is not a movement.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MotionFault {
    #[error("posture `{posture}` sets `{dof}`, which is not a DoF of model `{model}`")]
    UnknownDof {
        posture: String,
        dof: String,
        model: String,
    },
    #[error("posture `{posture}`: {dof} = {value_deg} deg is outside its range [{min_deg:.1}, {max_deg:.1}] deg")]
    OutOfRange {
        posture: String,
        dof: String,
        value_deg: f64,
        min_deg: f64,
        max_deg: f64,
    },
    #[error("phase `{phase}` moves to `{posture}`, which is not a posture of the motion")]
    UnknownPosture { phase: String, posture: String },
    #[error("phase `{phase}` scales load `{load}`, which is not a load of the motion")]
    UnknownLoad { phase: String, load: String },
    #[error("load `{load}` is on {kind} `{name}`, which the model does not have")]
    UnknownLoadTarget {
        load: String,
        kind: &'static str,
        name: String,
    },
    #[error("{what} is {value}; it must be a positive, finite number")]
    NotPositive { what: String, value: f64 },
    #[error("{what} is not a finite number")]
    NonFinite { what: String },
    #[error("the motion has no phases")]
    NoPhases,
    #[error("phase `{phase}`: duration {duration} s is shorter than {MIN_PHASE} s")]
    TooShort { phase: String, duration: f64 },
    #[error("the motion lasts {duration} s at dt = {dt} s: {frames:.3e} frames, more than the {MAX_FRAMES:.0e} a motion may have")]
    TooManyFrames { duration: f64, dt: f64, frames: f64 },
    #[error("phase `{phase}` is marked `through`, but it is the last phase: there is nothing to pass on to; drop the mark")]
    ThroughAtEnd { phase: String },
    #[error("passing through the postures without stopping, {dof} reaches {value_deg:.4} deg in phase `{phase}`, outside its range [{min_deg:.1}, {max_deg:.1}] deg; let the movement stop at the postures around it (drop `through` there) or move the postures")]
    Overshoots {
        phase: String,
        dof: String,
        value_deg: f64,
        min_deg: f64,
        max_deg: f64,
    },
}

/// The shortest phase [s]: a shorter one (1e-320 s, say) overflows the minimum-jerk profile's
/// normalised time and would give NaN postures.
pub const MIN_PHASE: f64 = 1e-6;

/// Frames a motion may have, at most (10^9: 116 days at 100 Hz); more is a mistake in its
/// durations or time step.
pub const MAX_FRAMES: f64 = 1e9;

/// Every fault of a motion spec against a model.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionError {
    pub motion: String,
    pub model: String,
    pub faults: Vec<MotionFault>,
}

impl std::fmt::Display for MotionError {
    /// Unknown DoF are listed once each (a motion written for another model names many);
    /// every other fault on its own line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "motion `{}` does not fit model `{}`:",
            self.motion, self.model
        )?;
        let mut unknown: Vec<&str> = self
            .faults
            .iter()
            .filter_map(|x| match x {
                MotionFault::UnknownDof { dof, .. } => Some(dof.as_str()),
                _ => None,
            })
            .collect();
        unknown.sort();
        unknown.dedup();
        if !unknown.is_empty() {
            write!(
                f,
                "\n  - it sets {} DoF that model `{}` does not have: {}",
                unknown.len(),
                self.model,
                unknown.join(", ")
            )?;
        }
        for fault in &self.faults {
            if !matches!(fault, MotionFault::UnknownDof { .. }) {
                write!(f, "\n  - {fault}")?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for MotionError {}

/// A motion checked against a model.
#[derive(Debug, Clone)]
pub struct Motion {
    name: String,
    dt: f64,
    /// Start of each phase [s], and the end of the last.
    phase_start: Vec<f64>,
    phase_name: Vec<String>,
    /// Posture at the end of each phase [rad], and the base posture first: n_phases + 1.
    posture: Vec<Vec<f64>>,
    /// Velocity [rad/s] and acceleration [rad/s^2] at the end of each phase, the base posture
    /// first (n_phases + 1 by n_dof): zero where the movement stops, the stroke's solution at
    /// a `through` phase's posture.
    node_qd: Vec<Vec<f64>>,
    node_qdd: Vec<Vec<f64>>,
    /// Load scales at the end of each phase, base (all 0) first: n_phases + 1 by n_loads.
    load_scale: Vec<Vec<f64>>,
    /// Loads at full scale.
    load: Vec<ExternalLoad>,
}

/// One sample of a motion.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionSample {
    pub time: f64,
    pub phase: usize,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// The loads at this time (scaled), ready for [`crate::kinematics::inverse_dynamics`].
    pub loads: Vec<ExternalLoad>,
}

impl MotionSpec {
    pub fn from_ron(text: &str) -> Result<Self, manus_anatomy::ParseError> {
        ron::from_str(text).map_err(|e| manus_anatomy::ParseError {
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        })
    }

    /// Total duration [s].
    pub fn duration(&self) -> f64 {
        self.phases.iter().map(|p| p.duration).sum()
    }
}

impl Motion {
    /// Checks `spec` against `model` (every fault is reported) and resolves names and units.
    pub fn compile(spec: &MotionSpec, model: &Model) -> Result<Motion, MotionError> {
        let mut faults = Vec::new();
        if !(spec.dt > 0.0 && spec.dt.is_finite()) {
            faults.push(MotionFault::NotPositive {
                what: "dt".into(),
                value: spec.dt,
            });
        }
        if spec.phases.is_empty() {
            faults.push(MotionFault::NoPhases);
        }
        let neutral = model.neutral_posture();
        let apply = |name: &str,
                     angles: &BTreeMap<String, f64>,
                     q: &mut Vec<f64>,
                     faults: &mut Vec<MotionFault>| {
            for (dof, &deg) in angles {
                let Some(j) = model.joint_id(dof) else {
                    faults.push(MotionFault::UnknownDof {
                        posture: name.into(),
                        dof: dof.clone(),
                        model: model.name().into(),
                    });
                    continue;
                };
                if !deg.is_finite() {
                    faults.push(MotionFault::NonFinite {
                        what: format!("posture `{name}`: {dof}"),
                    });
                    continue;
                }
                let [lo, hi] = model.joint_range()[j.index()];
                let rad = deg.to_radians();
                if !model.joint_in_range(j, rad) {
                    faults.push(MotionFault::OutOfRange {
                        posture: name.into(),
                        dof: dof.clone(),
                        value_deg: deg,
                        min_deg: lo.to_degrees(),
                        max_deg: hi.to_degrees(),
                    });
                }
                q[j.index()] = rad.clamp(lo, hi);
            }
        };
        let mut base = neutral;
        apply("base", &spec.base, &mut base, &mut faults);
        let mut postures = BTreeMap::new();
        for (name, angles) in &spec.postures {
            let mut q = base.clone();
            apply(name, angles, &mut q, &mut faults);
            postures.insert(name.as_str(), q);
        }

        let load_names: Vec<&String> = spec.loads.keys().collect();
        let mut load = Vec::new();
        for (name, l) in &spec.loads {
            if let Some(resolved) = resolve_load(name, l, model, &mut faults) {
                load.push(resolved);
            }
        }

        let mut phase_start = vec![0.0];
        let mut posture = vec![base.clone()];
        let mut load_scale = vec![vec![0.0; load_names.len()]];
        for phase in &spec.phases {
            if !(phase.duration > 0.0 && phase.duration.is_finite()) {
                faults.push(MotionFault::NotPositive {
                    what: format!("phase `{}`: duration", phase.name),
                    value: phase.duration,
                });
            } else if phase.duration < MIN_PHASE {
                faults.push(MotionFault::TooShort {
                    phase: phase.name.clone(),
                    duration: phase.duration,
                });
            }
            phase_start.push(phase_start.last().copied().unwrap_or(0.0) + phase.duration);
            match postures.get(phase.to.as_str()) {
                Some(q) => posture.push(q.clone()),
                None => {
                    faults.push(MotionFault::UnknownPosture {
                        phase: phase.name.clone(),
                        posture: phase.to.clone(),
                    });
                    posture.push(base.clone());
                }
            }
            let mut scales = vec![0.0; load_names.len()];
            for (l, &s) in &phase.loads {
                match load_names.iter().position(|n| *n == l) {
                    Some(k) if s.is_finite() => scales[k] = s,
                    Some(_) => faults.push(MotionFault::NonFinite {
                        what: format!("phase `{}`: scale of load `{l}`", phase.name),
                    }),
                    None => faults.push(MotionFault::UnknownLoad {
                        phase: phase.name.clone(),
                        load: l.clone(),
                    }),
                }
            }
            load_scale.push(scales);
        }
        if let Some(last) = spec.phases.last().filter(|p| p.through) {
            faults.push(MotionFault::ThroughAtEnd {
                phase: last.name.clone(),
            });
        }
        let duration = phase_start.last().copied().unwrap_or(0.0);
        if faults.is_empty() && duration / spec.dt + 1.0 > MAX_FRAMES {
            faults.push(MotionFault::TooManyFrames {
                duration,
                dt: spec.dt,
                frames: duration / spec.dt + 1.0,
            });
        }
        let error = |faults| MotionError {
            motion: spec.name.clone(),
            model: model.name().into(),
            faults,
        };
        if !faults.is_empty() {
            return Err(error(faults));
        }
        let n_dof = base.len();
        let (mut node_qd, mut node_qdd) = (
            vec![vec![0.0; n_dof]; posture.len()],
            vec![vec![0.0; n_dof]; posture.len()],
        );
        // Each stroke: phases first..=last, all but the last `through`.
        let mut first = 0;
        for (p, phase) in spec.phases.iter().enumerate() {
            if phase.through {
                continue;
            }
            if p > first {
                let durations: Vec<f64> = (first..=p)
                    .map(|k| phase_start[k + 1] - phase_start[k])
                    .collect();
                for j in 0..n_dof {
                    let x: Vec<f64> = (first..=p + 1).map(|k| posture[k][j]).collect();
                    let (v, a) = stroke_derivatives(&durations, &x);
                    for (i, k) in (first + 1..=p).enumerate() {
                        node_qd[k][j] = v[i];
                        node_qdd[k][j] = a[i];
                    }
                }
            }
            first = p + 1;
        }
        let motion = Motion {
            name: spec.name.clone(),
            dt: spec.dt,
            phase_start,
            phase_name: spec.phases.iter().map(|p| p.name.clone()).collect(),
            posture,
            node_qd,
            node_qdd,
            load_scale,
            load,
        };
        let overshoots = motion.overshoots(model);
        if overshoots.is_empty() {
            Ok(motion)
        } else {
            Err(error(overshoots))
        }
    }

    /// Where a stroke through via-points leaves a DoF's range: the largest excursion of each
    /// DoF in each phase that passes through or into a via-point, on a grid of
    /// [`OVERSHOOT_SAMPLES`] points per phase (a phase that stops at both ends moves
    /// monotonically between two postures in range and is not checked).
    fn overshoots(&self, model: &Model) -> Vec<MotionFault> {
        let mut faults = Vec::new();
        let mut sample = self.new_sample();
        for (p, phase) in self.phase_name.iter().enumerate() {
            let moving = |k: usize| {
                self.node_qd[k]
                    .iter()
                    .chain(&self.node_qdd[k])
                    .any(|v| *v != 0.0)
            };
            if !moving(p) && !moving(p + 1) {
                continue;
            }
            let (t0, t1) = (self.phase_start[p], self.phase_start[p + 1]);
            let mut worst: Vec<Option<f64>> = vec![None; model.n_dof()];
            for k in 0..=OVERSHOOT_SAMPLES {
                let t = t0 + (t1 - t0) * k as f64 / OVERSHOOT_SAMPLES as f64;
                self.sample_in(p, t, &mut sample);
                for ((j, w), id) in worst.iter_mut().enumerate().zip(model.joint_ids()) {
                    let q = sample.q[j];
                    if model.joint_in_range(id, q) {
                        continue;
                    }
                    let [lo, hi] = model.joint_range()[j];
                    let excess = |q: f64| (lo - q).max(q - hi);
                    if w.is_none_or(|w| excess(q) > excess(w)) {
                        *w = Some(q);
                    }
                }
            }
            for (j, w) in worst.into_iter().enumerate() {
                if let Some(q) = w {
                    let [lo, hi] = model.joint_range()[j];
                    faults.push(MotionFault::Overshoots {
                        phase: phase.clone(),
                        dof: model.joint_name()[j].clone(),
                        value_deg: q.to_degrees(),
                        min_deg: lo.to_degrees(),
                        max_deg: hi.to_degrees(),
                    });
                }
            }
        }
        faults
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Sampling step [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Total duration [s].
    pub fn duration(&self) -> f64 {
        *self.phase_start.last().unwrap_or(&0.0)
    }

    /// Frames at t = k dt for k = 0 ..= round(duration / dt).
    pub fn n_frames(&self) -> usize {
        (self.duration() / self.dt).round() as usize + 1
    }

    pub fn phase_names(&self) -> &[String] {
        &self.phase_name
    }

    /// Phase start times [s], and the end of the last phase.
    pub fn phase_starts(&self) -> &[f64] {
        &self.phase_start
    }

    /// A sample buffer sized for this motion.
    pub fn new_sample(&self) -> MotionSample {
        let n = self.posture[0].len();
        MotionSample {
            time: 0.0,
            phase: 0,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            loads: self.load.clone(),
        }
    }

    /// The state at frame `k` (t = k dt, clamped to the motion's end), into `out` without
    /// allocating.
    pub fn sample_frame(&self, k: usize, out: &mut MotionSample) {
        self.sample(k as f64 * self.dt, out)
    }

    /// The state at time `t` [s] (clamped to [0, duration]), into `out` without allocating.
    pub fn sample(&self, t: f64, out: &mut MotionSample) {
        let t = t.clamp(0.0, self.duration());
        // The phase containing t; the last phase owns its end.
        let n_phases = self.phase_name.len();
        let p = (0..n_phases)
            .find(|&p| t < self.phase_start[p + 1])
            .unwrap_or(n_phases.saturating_sub(1));
        self.sample_in(p, t, out);
    }

    /// The state at time `t` [s], taken as a time of phase `p`.
    fn sample_in(&self, p: usize, t: f64, out: &mut MotionSample) {
        let (t0, t1) = (self.phase_start[p], self.phase_start[p + 1]);
        let duration = t1 - t0;
        let tau = ((t - t0) / duration).clamp(0.0, 1.0);
        let (s, ds, dds) = minimum_jerk(tau);
        let (from, to) = (&self.posture[p], &self.posture[p + 1]);
        let ends = [
            (&self.node_qd[p], &self.node_qdd[p]),
            (&self.node_qd[p + 1], &self.node_qdd[p + 1]),
        ];
        for j in 0..out.q.len() {
            let delta = to[j] - from[j];
            let mut q = [from[j] + delta * s, delta * ds, delta * dds];
            let data = [
                ends[0].0[j] * duration,
                ends[0].1[j] * duration * duration,
                ends[1].0[j] * duration,
                ends[1].1[j] * duration * duration,
            ];
            if data.iter().any(|d| *d != 0.0) {
                let basis = hermite_derivative_basis(tau);
                for (d, b) in data.iter().zip(basis) {
                    for k in 0..3 {
                        q[k] += d * b[k];
                    }
                }
            }
            out.q[j] = q[0];
            out.qd[j] = q[1] / duration;
            out.qdd[j] = q[2] / (duration * duration);
        }
        for (k, load) in out.loads.iter_mut().enumerate() {
            let (a, b) = (self.load_scale[p][k], self.load_scale[p + 1][k]);
            *load = self.load[k].scaled(a + (b - a) * s);
        }
        out.time = t;
        out.phase = p;
    }
}

/// s, ds/dtau, d2s/dtau2 of the minimum-jerk profile 10 tau^3 - 15 tau^4 + 6 tau^5.
pub fn minimum_jerk(tau: f64) -> (f64, f64, f64) {
    let t2 = tau * tau;
    let s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - tau) * (1.0 - tau);
    let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau);
    (s, ds, dds)
}

/// Grid points per phase on which [`Motion::compile`] checks that a stroke through via-points
/// stays in range: between two grid points a quintic passes its sampled extreme by at most
/// (T / 200)^2 / 8 times its largest second derivative (T the phase's duration), for the
/// fixtures' strokes below 0.01 deg.
pub const OVERSHOOT_SAMPLES: usize = 200;

/// The quintic Hermite basis functions of the end data (V0, A0, V1, A1) = (v0 T, a0 T^2, v1 T,
/// a1 T^2) on tau in [0, 1], each with its first and second derivatives in tau; with the
/// value part x0 + (x1 - x0) s(tau) of [`minimum_jerk`] they make the quintic that has value,
/// slope and curvature x0, V0, A0 at tau = 0 and x1, V1, A1 at tau = 1.
fn hermite_derivative_basis(t: f64) -> [[f64; 3]; 4] {
    let (t2, t3, t4) = (t * t, t * t * t, t * t * t * t);
    let t5 = t4 * t;
    [
        // V0: tau - 6 tau^3 + 8 tau^4 - 3 tau^5
        [
            t - 6.0 * t3 + 8.0 * t4 - 3.0 * t5,
            1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t4,
            -36.0 * t + 96.0 * t2 - 60.0 * t3,
        ],
        // A0: (tau^2 - 3 tau^3 + 3 tau^4 - tau^5) / 2
        [
            0.5 * (t2 - 3.0 * t3 + 3.0 * t4 - t5),
            0.5 * (2.0 * t - 9.0 * t2 + 12.0 * t3 - 5.0 * t4),
            0.5 * (2.0 - 18.0 * t + 36.0 * t2 - 20.0 * t3),
        ],
        // V1: -4 tau^3 + 7 tau^4 - 3 tau^5
        [
            -4.0 * t3 + 7.0 * t4 - 3.0 * t5,
            -12.0 * t2 + 28.0 * t3 - 15.0 * t4,
            -24.0 * t + 84.0 * t2 - 60.0 * t3,
        ],
        // A1: (tau^3 - 2 tau^4 + tau^5) / 2
        [
            0.5 * (t3 - 2.0 * t4 + t5),
            0.5 * (3.0 * t2 - 8.0 * t3 + 5.0 * t4),
            0.5 * (6.0 * t - 24.0 * t2 + 20.0 * t3),
        ],
    ]
}

/// Jerk and snap [per s^3, s^4] at the start and end of the quintic of one phase of duration
/// `t` from x0 to x1 with end velocities and accelerations v0, a0, v1, a1.
fn phase_jerk_snap(t: f64, [x0, v0, a0, x1, v1, a1]: [f64; 6]) -> ([f64; 2], [f64; 2]) {
    let (dx, v0, a0, v1, a1) = (x1 - x0, v0 * t, a0 * t * t, v1 * t, a1 * t * t);
    let c3 = 10.0 * dx - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
    let c4 = -15.0 * dx + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
    let c5 = 6.0 * dx - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1;
    let (t3, t4) = (t * t * t, t * t * t * t);
    (
        [6.0 * c3 / t3, 24.0 * c4 / t4],
        [
            (6.0 * c3 + 24.0 * c4 + 60.0 * c5) / t3,
            (24.0 * c4 + 120.0 * c5) / t4,
        ],
    )
}

/// The minimum-jerk trajectory of one DoF through the via-points `x` (n + 1 values: start,
/// n - 1 via-points, end) reached after the phase `durations` (n), at rest at both ends: the
/// velocity and acceleration at each via-point (n - 1 each). Minimising the integral of the
/// squared jerk with the positions fixed at the via-points makes each phase a quintic and
/// jerk and snap continuous at the via-points (the Euler-Lagrange conditions; Flash & Hogan
/// 1985): 2 (n - 1) linear equations in the 2 (n - 1) unknowns, solved here. The problem is
/// strictly convex in them, so the system is regular for any positive durations (which
/// [`Motion::compile`] checks before it calls this).
pub(crate) fn stroke_derivatives(durations: &[f64], x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = durations.len();
    debug_assert_eq!(x.len(), n + 1, "a stroke of n phases has n + 1 postures");
    if n < 2 {
        return (Vec::new(), Vec::new());
    }
    let m = 2 * (n - 1);
    // The mismatch of jerk and snap at each via-point, affine in z = (v_1, a_1, ..., v_n-1,
    // a_n-1): its columns from unit z with the positions zeroed, its offset from z = 0.
    let mismatch = |z: &[f64], x: &[f64]| -> Vec<f64> {
        let node = |k: usize| -> (f64, f64) {
            if k == 0 || k == n {
                (0.0, 0.0)
            } else {
                (z[2 * (k - 1)], z[2 * (k - 1) + 1])
            }
        };
        let mut r = vec![0.0; m];
        for k in 1..n {
            let (vl, al) = node(k - 1);
            let (vk, ak) = node(k);
            let (vr, ar) = node(k + 1);
            let (_, end) = phase_jerk_snap(durations[k - 1], [x[k - 1], vl, al, x[k], vk, ak]);
            let (start, _) = phase_jerk_snap(durations[k], [x[k], vk, ak, x[k + 1], vr, ar]);
            r[2 * (k - 1)] = end[0] - start[0];
            r[2 * (k - 1) + 1] = end[1] - start[1];
        }
        r
    };
    let zeros = vec![0.0; n + 1];
    let offset = mismatch(&vec![0.0; m], x);
    let mut matrix = nalgebra::DMatrix::zeros(m, m);
    let mut unit = vec![0.0; m];
    for c in 0..m {
        unit[c] = 1.0;
        for (r, value) in mismatch(&unit, &zeros).into_iter().enumerate() {
            matrix[(r, c)] = value;
        }
        unit[c] = 0.0;
    }
    let rhs = nalgebra::DVector::from_iterator(m, offset.iter().map(|v| -v));
    let z = matrix
        .lu()
        .solve(&rhs)
        .expect("the minimum-jerk via-point system is regular for positive durations");
    (
        (0..n - 1).map(|i| z[2 * i]).collect(),
        (0..n - 1).map(|i| z[2 * i + 1]).collect(),
    )
}

/// Resolves a load of a motion or loads file against `model`; a fault (unknown site or body,
/// non-finite number) is pushed to `faults` and gives `None`.
pub fn resolve_load(
    name: &str,
    l: &LoadSpec,
    model: &Model,
    faults: &mut Vec<MotionFault>,
) -> Option<ExternalLoad> {
    let mut load = None;
    let frame = |f: FrameSpec| match f {
        FrameSpec::World => LoadFrame::World,
        FrameSpec::Body => LoadFrame::Body,
    };
    let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
    match l {
        LoadSpec::SiteForce {
            site,
            force,
            frame: f,
        } => {
            if !finite(force) {
                faults.push(MotionFault::NonFinite {
                    what: format!("load `{name}`"),
                });
            }
            match model.site_id(site) {
                Some(s) => {
                    load = Some(ExternalLoad::SiteForce {
                        site: s,
                        force: Vector3::from(*force),
                        frame: frame(*f),
                    })
                }
                None => faults.push(MotionFault::UnknownLoadTarget {
                    load: name.to_string(),
                    kind: "site",
                    name: site.clone(),
                }),
            }
        }
        LoadSpec::Contact { a, b, force } => {
            if !force.is_finite() {
                faults.push(MotionFault::NonFinite {
                    what: format!("load `{name}`"),
                });
            }
            let mut site = |n: &String| {
                let id = model.site_id(n);
                if id.is_none() {
                    faults.push(MotionFault::UnknownLoadTarget {
                        load: name.to_string(),
                        kind: "site",
                        name: n.clone(),
                    });
                }
                id
            };
            if let (Some(a), Some(b)) = (site(a), site(b)) {
                load = Some(ExternalLoad::Contact {
                    a,
                    b,
                    force: *force,
                });
            }
        }
        LoadSpec::Wrench {
            body,
            moment,
            force,
            frame: f,
        } => {
            if !finite(force) || !finite(moment) {
                faults.push(MotionFault::NonFinite {
                    what: format!("load `{name}`"),
                });
            }
            match model.body_id(body) {
                Some(b) => {
                    load = Some(ExternalLoad::Wrench {
                        body: b,
                        moment: Vector3::from(*moment),
                        force: Vector3::from(*force),
                        frame: frame(*f),
                    })
                }
                None => faults.push(MotionFault::UnknownLoadTarget {
                    load: name.to_string(),
                    kind: "body",
                    name: body.clone(),
                }),
            }
        }
    }
    load
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_jerk_profile_has_its_boundary_values_and_derivatives() {
        assert_eq!(minimum_jerk(0.0), (0.0, 0.0, 0.0));
        let (s, ds, dds) = minimum_jerk(1.0);
        assert!((s - 1.0).abs() < 1e-15 && ds.abs() < 1e-15 && dds.abs() < 1e-15);
        let (s, ds, _) = minimum_jerk(0.5);
        assert!((s - 0.5).abs() < 1e-15 && (ds - 1.875).abs() < 1e-15);
        // Derivatives against central differences.
        for k in 1..20 {
            let t = k as f64 / 20.0;
            let h = 1e-6;
            let (a, b) = (minimum_jerk(t + h), minimum_jerk(t - h));
            let (_, ds, dds) = minimum_jerk(t);
            assert!(((a.0 - b.0) / (2.0 * h) - ds).abs() < 1e-8);
            assert!(((a.1 - b.1) / (2.0 * h) - dds).abs() < 1e-7);
        }
    }

    /// A stroke from a spec: phases of `durations` through the values `x` of one DoF.
    fn stroke(durations: &[f64], x: &[f64]) -> Motion {
        let model = manus_anatomy::default_model();
        let dof = "mcp2_flexion";
        let postures = x
            .iter()
            .enumerate()
            .map(|(k, v)| (format!("p{k}"), BTreeMap::from([(dof.to_string(), *v)])))
            .collect();
        let spec = MotionSpec {
            name: "stroke".into(),
            description: String::new(),
            dt: 0.01,
            base: BTreeMap::from([(dof.to_string(), x[0])]),
            postures,
            loads: BTreeMap::new(),
            phases: durations
                .iter()
                .enumerate()
                .map(|(k, d)| PhaseSpec {
                    name: format!("to p{}", k + 1),
                    duration: *d,
                    to: format!("p{}", k + 1),
                    loads: BTreeMap::new(),
                    through: k + 1 < durations.len(),
                })
                .collect(),
        };
        Motion::compile(&spec, &model).unwrap()
    }

    /// The integral of the squared jerk of one DoF over a motion (composite Simpson on each
    /// phase, jerk from central differences of the exact acceleration).
    fn jerk_cost(m: &Motion, j: usize) -> f64 {
        let mut s = m.new_sample();
        let (h, n) = (1e-5, 400);
        let mut cost = 0.0;
        for p in 0..m.phase_name.len() {
            let (t0, t1) = (m.phase_start[p], m.phase_start[p + 1]);
            let dt = (t1 - t0) / n as f64;
            for k in 0..=n {
                let t = (t0 + k as f64 * dt).clamp(t0 + h, t1 - h);
                m.sample_in(p, t + h, &mut s);
                let a = s.qdd[j];
                m.sample_in(p, t - h, &mut s);
                let jerk = (a - s.qdd[j]) / (2.0 * h);
                let w = if k == 0 || k == n {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                cost += w * jerk * jerk * dt / 3.0;
            }
        }
        cost
    }

    #[test]
    fn a_stroke_through_its_midpoint_is_one_minimum_jerk_movement() {
        // 0 -> 30 -> 60 deg in two phases of 0.35 s: by symmetry the minimum-jerk trajectory
        // through the midpoint at half time is the single minimum-jerk movement over 0.7 s.
        let m = stroke(&[0.35, 0.35], &[0.0, 30.0, 60.0]);
        let j = manus_anatomy::default_model()
            .joint_id("mcp2_flexion")
            .unwrap()
            .index();
        let mut s = m.new_sample();
        for k in 0..=70 {
            let t = k as f64 * 0.01;
            m.sample(t, &mut s);
            let (x, dx, ddx) = minimum_jerk(t / 0.7);
            let d = 60f64.to_radians();
            assert!((s.q[j] - d * x).abs() < 1e-12, "t {t}");
            assert!((s.qd[j] - d * dx / 0.7).abs() < 1e-10, "t {t}");
            assert!((s.qdd[j] - d * ddx / 0.49).abs() < 1e-8, "t {t}");
        }
        // At the via-point it moves at the movement's peak speed, where stopping there gives 0.
        m.sample(0.35, &mut s);
        assert!((s.qd[j] - 1.875 * 60f64.to_radians() / 0.7).abs() < 1e-10);
    }

    #[test]
    fn a_stroke_is_smooth_to_the_snap_at_its_via_points_and_at_rest_at_its_ends() {
        let durations = [0.2, 0.35, 0.15, 0.3];
        let x = [0.0, 25.0, 70.0, 40.0, 5.0];
        let m = stroke(&durations, &x);
        let j = manus_anatomy::default_model()
            .joint_id("mcp2_flexion")
            .unwrap()
            .index();
        let mut s = m.new_sample();
        // Jerk and snap on each side of a via-point from one-sided differences of the exact
        // acceleration within its phase.
        let side = |p: usize, t: f64, dir: f64, s: &mut MotionSample| -> (f64, f64) {
            let h = 1e-4;
            let mut a = [0.0; 3];
            for (k, ak) in a.iter_mut().enumerate() {
                m.sample_in(p, t + dir * h * k as f64, s);
                *ak = s.qdd[j];
            }
            // Second-order one-sided differences: error O(h^2 snap') and O(h crackle).
            let jerk = dir * (-3.0 * a[0] + 4.0 * a[1] - a[2]) / (2.0 * h);
            let snap = (a[0] - 2.0 * a[1] + a[2]) / (h * h);
            (jerk, snap)
        };
        for (k, xk) in x.iter().enumerate().take(durations.len()).skip(1) {
            let t = m.phase_start[k];
            m.sample_in(k - 1, t, &mut s);
            let left = (s.q[j], s.qd[j], s.qdd[j]);
            m.sample_in(k, t, &mut s);
            let right = (s.q[j], s.qd[j], s.qdd[j]);
            assert!((left.0 - xk.to_radians()).abs() < 1e-12 && (right.0 - left.0).abs() < 1e-12);
            assert!(
                (right.1 - left.1).abs() < 1e-9 && (right.2 - left.2).abs() < 1e-7,
                "{k}"
            );
            assert!(left.1 != 0.0, "the stroke does not stop at via-point {k}");
            let (jl, sl) = side(k - 1, t, -1.0, &mut s);
            let (jr, sr) = side(k, t, 1.0, &mut s);
            assert!(
                (jl - jr).abs() < 1e-3 * (1.0 + jl.abs()),
                "jerk at {k}: {jl} vs {jr}"
            );
            assert!(
                (sl - sr).abs() < 2e-2 * (1.0 + sl.abs()),
                "snap at {k}: {sl} vs {sr}"
            );
        }
        for t in [0.0, m.duration()] {
            m.sample(t, &mut s);
            assert!(s.qd[j].abs() < 1e-12 && s.qdd[j].abs() < 1e-10, "at {t}");
        }
    }

    #[test]
    fn no_other_velocities_and_accelerations_at_the_via_points_have_less_jerk() {
        // The solution minimises the integral of the squared jerk over the via-point velocities
        // and accelerations: perturbations of them all cost more.
        let durations = [0.25, 0.2, 0.3];
        let x = [10.0, 35.0, 20.0, 60.0];
        let mut m = stroke(&durations, &x);
        let j = manus_anatomy::default_model()
            .joint_id("mcp2_flexion")
            .unwrap()
            .index();
        let best = jerk_cost(&m, j);
        let (v, a) = (m.node_qd.clone(), m.node_qdd.clone());
        // A low-discrepancy sequence in [-1, 1) (golden-ratio steps): deterministic and varied.
        let mut step = 0.0f64;
        let mut uniform = || {
            step += 0.618_033_988_749_895;
            step.fract() * 2.0 - 1.0
        };
        for _ in 0..20 {
            for k in 1..durations.len() {
                m.node_qd[k][j] = v[k][j] * (1.0 + 0.05 * uniform());
                m.node_qdd[k][j] = a[k][j] + 0.5 * uniform();
            }
            let cost = jerk_cost(&m, j);
            assert!(cost > best, "{cost} <= {best}");
        }
        // Stopping at the via-points, the fixtures' old way, costs more still.
        for k in 1..durations.len() {
            m.node_qd[k][j] = 0.0;
            m.node_qdd[k][j] = 0.0;
        }
        assert!(jerk_cost(&m, j) > 1.5 * best);
    }

    #[test]
    fn a_stroke_that_leaves_the_range_or_ends_in_through_is_refused() {
        let model = manus_anatomy::default_model();
        // MCP 0 -> 0 -> 90 deg: the stroke dips below 0 before it rises (its range starts at 0).
        let text = r#"(name: "dip", postures: {"a": {}, "b": {"mcp2_flexion": 90.0}},
            phases: [(name: "wait", to: "a", duration: 0.3, through: true), (name: "rise", to: "b", duration: 0.2)])"#;
        let err = Motion::compile(&MotionSpec::from_ron(text).unwrap(), &model).unwrap_err();
        assert!(
            matches!(&err.faults[..], [MotionFault::Overshoots { dof, value_deg, .. }] if dof == "mcp2_flexion" && *value_deg < 0.0),
            "{err}"
        );
        assert!(err.to_string().contains("drop `through`"), "{err}");
        let text = r#"(name: "end", postures: {"a": {}}, phases: [(name: "p", to: "a", duration: 0.3, through: true)])"#;
        let err = Motion::compile(&MotionSpec::from_ron(text).unwrap(), &model).unwrap_err();
        assert!(
            matches!(&err.faults[..], [MotionFault::ThroughAtEnd { .. }]),
            "{err}"
        );
    }
}
