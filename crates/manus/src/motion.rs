//! Movements as data: a [`MotionSpec`] (RON) names key postures in degrees, phases that move
//! to them, and external loads; [`Motion::compile`] checks it against a model once, and
//! [`Motion::sample`] gives q, qd, qdd and the loads at any time, analytically.
//!
//! Each phase moves from the previous phase's posture (the base posture first) to its own
//! along a minimum-jerk (quintic) profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 (Flash & Hogan
//! 1985), so q, qd and qdd are continuous, with zero velocity and acceleration at every phase
//! boundary. Load scales are interpolated the same way, from the previous phase's values to
//! this phase's (0 where a phase does not name a load).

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
        let duration = phase_start.last().copied().unwrap_or(0.0);
        if faults.is_empty() && duration / spec.dt + 1.0 > MAX_FRAMES {
            faults.push(MotionFault::TooManyFrames {
                duration,
                dt: spec.dt,
                frames: duration / spec.dt + 1.0,
            });
        }
        if !faults.is_empty() {
            return Err(MotionError {
                motion: spec.name.clone(),
                model: model.name().into(),
                faults,
            });
        }
        Ok(Motion {
            name: spec.name.clone(),
            dt: spec.dt,
            phase_start,
            phase_name: spec.phases.iter().map(|p| p.name.clone()).collect(),
            posture,
            load_scale,
            load,
        })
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
        let (t0, t1) = (self.phase_start[p], self.phase_start[p + 1]);
        let duration = t1 - t0;
        let tau = ((t - t0) / duration).clamp(0.0, 1.0);
        let (s, ds, dds) = minimum_jerk(tau);
        let (from, to) = (&self.posture[p], &self.posture[p + 1]);
        for j in 0..out.q.len() {
            let delta = to[j] - from[j];
            out.q[j] = from[j] + delta * s;
            out.qd[j] = delta * ds / duration;
            out.qdd[j] = delta * dds / (duration * duration);
        }
        for (k, load) in out.loads.iter_mut().enumerate() {
            let (a, b) = (self.load_scale[p][k], self.load_scale[p + 1][k]);
            *load = scaled(&self.load[k], a + (b - a) * s);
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

/// `load` with its forces and moments multiplied by `k`.
pub fn scaled(load: &ExternalLoad, k: f64) -> ExternalLoad {
    match *load {
        ExternalLoad::SiteForce { site, force, frame } => ExternalLoad::SiteForce {
            site,
            force: force * k,
            frame,
        },
        ExternalLoad::PointForce {
            body,
            point,
            force,
            frame,
        } => ExternalLoad::PointForce {
            body,
            point,
            force: force * k,
            frame,
        },
        ExternalLoad::Wrench {
            body,
            moment,
            force,
            frame,
        } => ExternalLoad::Wrench {
            body,
            moment: moment * k,
            force: force * k,
            frame,
        },
        ExternalLoad::Contact { a, b, force } => ExternalLoad::Contact {
            a,
            b,
            force: force * k,
        },
    }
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
}
