//! External loads from a file, added to a movement (`manus simulate --loads FILE.ron`,
//! `manus stream --loads FILE.ron`): each load is a motion's `LoadSpec` (site force, wrench,
//! tip-to-tip contact) with the time window it acts in and a ramp.
//!
//! ```ron
//! (loads: {
//!     "tip press": (load: SiteForce(site: "IFtip", force: (0.0, 0.0, -2.0)), start: 0.5, end: Some(1.5), ramp: 0.1),
//! })
//! ```

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::anatomy::Model;
use crate::common_error::{read_text, CommonError};
use crate::input::motion::{resolve_load, LoadSpec};
use crate::input::trajectory::Trajectory;
use crate::kinematics::ExternalLoad;

/// The file: loads by name.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadsFile {
    pub loads: BTreeMap<String, TimedLoad>,
}

/// One load and when it acts: full from `start + ramp` to `end - ramp` [s], ramped in and out
/// along a minimum-jerk profile over `ramp` seconds (0: switched), absent outside [start, end]
/// (`end` None: to the end of the movement).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedLoad {
    pub load: LoadSpec,
    #[serde(default)]
    pub start: f64,
    #[serde(default)]
    pub end: Option<f64>,
    #[serde(default)]
    pub ramp: f64,
}

/// A loads file that cannot be used, naming the load.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LoadsError {
    /// The RON text does not parse as a loads file.
    #[error("{0}")]
    Syntax(ron::error::SpannedError),
    /// A load that does not fit the model (an unknown site or body, a number not finite).
    #[error("{reason}")]
    Load { load: String, reason: String },
    /// A time window that cannot be used.
    #[error("load `{load}`: the window start {start} s, end {end:?} s, ramp {ramp} s is not usable (finite start, ramp >= 0, end after start, two ramps fit inside)")]
    Window {
        load: String,
        start: f64,
        end: Option<f64>,
        ramp: f64,
    },
}

/// Loads resolved against a model, ready to be scaled by time.
#[derive(Debug, Clone)]
pub struct Loads {
    entries: Vec<(ExternalLoad, f64, f64, f64)>,
}

impl LoadsFile {
    pub fn from_ron(text: &str) -> Result<LoadsFile, LoadsError> {
        ron::from_str(text).map_err(LoadsError::Syntax)
    }

    /// Resolves every load against `model`; an unknown site or body, a non-finite number or a
    /// bad window is an error naming the load.
    pub fn resolve(&self, model: &Model) -> Result<Loads, LoadsError> {
        let mut entries = Vec::new();
        for (name, t) in &self.loads {
            let mut faults = Vec::new();
            let load = resolve_load(name, &t.load, model, &mut faults);
            if let Some(f) = faults.first() {
                return Err(LoadsError::Load {
                    load: name.clone(),
                    reason: f.to_string(),
                });
            }
            let end = t.end.unwrap_or(f64::INFINITY);
            if !(t.start.is_finite() && t.ramp.is_finite() && t.ramp >= 0.0 && end > t.start)
                || 2.0 * t.ramp > end - t.start
            {
                return Err(LoadsError::Window {
                    load: name.clone(),
                    start: t.start,
                    end: t.end,
                    ramp: t.ramp,
                });
            }
            if let Some(l) = load {
                entries.push((l, t.start, end, t.ramp));
            }
        }
        Ok(Loads { entries })
    }
}

impl Loads {
    /// The loads acting at `time` [s], appended to `out`.
    pub fn at(&self, time: f64, out: &mut Vec<ExternalLoad>) {
        let smooth = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
        };
        for (load, start, end, ramp) in &self.entries {
            let k = if time < *start || time > *end {
                0.0
            } else if *ramp == 0.0 {
                1.0
            } else {
                smooth((time - start) / ramp).min(smooth((end - time) / ramp))
            };
            if k > 0.0 {
                out.push(load.scaled(k));
            }
        }
    }

    /// Adds the loads to every frame of `t`.
    pub fn add_to(&self, t: &mut Trajectory) {
        for (k, time) in t.time.iter().enumerate() {
            self.at(*time, &mut t.loads[k]);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// Reads a RON loads file and resolves it against `model`.
pub fn read(path: &std::path::Path, model: &Model) -> Result<Loads, CommonError> {
    LoadsFile::from_ron(&read_text(path)?)
        .and_then(|f| f.resolve(model))
        .map_err(|e| CommonError::invalid_file(path, e))
}
