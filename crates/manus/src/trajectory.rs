//! A movement as frames (time, q, qd, qdd, loads): from a [`Motion`] (analytic), or from a
//! table of joint angles read from an OpenSim `.mot`/`.sto` or a CSV file.
//!
//! From a table, q is used as given and qd, qdd come from a Savitzky-Golay filter: a cubic
//! least-squares fit over 11 samples (0.1 s at 100 Hz) around each frame, shifted inside the
//! data at the ends (Savitzky & Golay 1964). It is zero-phase in the interior, and exact for
//! cubic motions.

use nalgebra::{DMatrix, DVector};

use crate::anatomy::Model;
use crate::kinematics::ExternalLoad;
use crate::motion::Motion;
use crate::sto::StoTable;

/// Frames of a movement, ready for the pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub name: String,
    /// [s]
    pub time: Vec<f64>,
    /// [frame][dof] [rad]
    pub q: Vec<Vec<f64>>,
    pub qd: Vec<Vec<f64>>,
    pub qdd: Vec<Vec<f64>>,
    /// [frame][load]
    pub loads: Vec<Vec<ExternalLoad>>,
    /// What was filled in or ignored on the way.
    pub warnings: Vec<String>,
}

/// A table of joint angles that is not a usable movement, with the frame and column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    #[error("frame {frame} (t = {time} s): time does not increase")]
    TimeNotIncreasing { frame: usize, time: f64 },
    #[error("frame {frame} (t = {time} s): step {step} s differs from the first step {dt} s; resample to an even step")]
    UnevenTime {
        frame: usize,
        time: f64,
        step: f64,
        dt: f64,
    },
    #[error("frame {frame} (t = {time} s), column `{column}`: value is not a finite number")]
    NonFinite {
        frame: usize,
        time: f64,
        column: String,
    },
    #[error("frame {frame} (t = {time} s): {dof} = {value_deg:.3} deg is outside its range [{min_deg:.1}, {max_deg:.1}] deg (pass --clamp to clamp it with a warning)")]
    OutOfRange {
        frame: usize,
        time: f64,
        dof: String,
        value_deg: f64,
        min_deg: f64,
        max_deg: f64,
    },
    #[error(
        "{frames} frames: at least {SG_WINDOW} are needed to derive velocities and accelerations"
    )]
    TooShort { frames: usize },
}

/// Samples in the Savitzky-Golay window.
const SG_WINDOW: usize = 11;
/// Degree of its polynomial.
const SG_ORDER: usize = 3;

impl Trajectory {
    /// All frames of a compiled motion (t = k dt), with its loads.
    pub fn from_motion(motion: &Motion) -> Trajectory {
        let mut s = motion.new_sample();
        let n = motion.n_frames();
        let mut t = Trajectory {
            name: motion.name().to_string(),
            time: Vec::with_capacity(n),
            q: Vec::with_capacity(n),
            qd: Vec::with_capacity(n),
            qdd: Vec::with_capacity(n),
            loads: Vec::with_capacity(n),
            warnings: Vec::new(),
        };
        for k in 0..n {
            motion.sample_frame(k, &mut s);
            t.time.push(s.time);
            t.q.push(s.q.clone());
            t.qd.push(s.qd.clone());
            t.qdd.push(s.qdd.clone());
            t.loads.push(s.loads.clone());
        }
        t
    }

    /// Joint angles from a table whose columns name DoF (in degrees when `table.in_degrees`).
    /// Unknown columns are ignored and missing DoF take 0 clipped into range, each with a
    /// warning; angles outside a range are an error, or clamped with a warning if `clamp`.
    pub fn from_table(
        table: &StoTable,
        model: &Model,
        clamp: bool,
    ) -> Result<Trajectory, TrajectoryError> {
        let n = table.time.len();
        if n < SG_WINDOW {
            return Err(TrajectoryError::TooShort { frames: n });
        }
        let mut warnings = Vec::new();
        let mut column_of = vec![None; model.n_dof()];
        let mut unknown = Vec::new();
        for (c, name) in table.columns.iter().enumerate() {
            match model.joint_id(name) {
                Some(j) => column_of[j.index()] = Some(c),
                None => unknown.push(name.as_str()),
            }
        }
        if !unknown.is_empty() {
            warnings.push(format!(
                "columns not DoF of model `{}`, ignored: {}",
                model.name(),
                unknown.join(", ")
            ));
        }
        let missing: Vec<&str> = model
            .joint_ids()
            .filter(|j| column_of[j.index()].is_none())
            .map(|j| model.joint_name()[j.index()].as_str())
            .collect();
        if !missing.is_empty() {
            warnings.push(format!(
                "DoF missing from the file, held at 0 clipped into range: {}",
                missing.join(", ")
            ));
        }
        let dt = table.time[1] - table.time[0];
        for f in 1..n {
            let step = table.time[f] - table.time[f - 1];
            // Written so that a NaN step fails too.
            if step <= 0.0 || step.is_nan() {
                return Err(TrajectoryError::TimeNotIncreasing {
                    frame: f,
                    time: table.time[f],
                });
            }
            if (step - dt).abs() > 1e-6 * dt.max(1e-9) + 1e-9 {
                return Err(TrajectoryError::UnevenTime {
                    frame: f,
                    time: table.time[f],
                    step,
                    dt,
                });
            }
        }
        let mut q = vec![vec![0.0; model.n_dof()]; n];
        let neutral = model.neutral_posture();
        let mut clamped = 0usize;
        for (f, row) in table.rows.iter().enumerate() {
            if !table.time[f].is_finite() {
                return Err(TrajectoryError::NonFinite {
                    frame: f,
                    time: table.time[f],
                    column: "time".into(),
                });
            }
            for j in model.joint_ids() {
                let [lo, hi] = model.joint_range()[j.index()];
                let v = match column_of[j.index()] {
                    None => neutral[j.index()],
                    Some(c) => {
                        let raw = row[c];
                        if !raw.is_finite() {
                            return Err(TrajectoryError::NonFinite {
                                frame: f,
                                time: table.time[f],
                                column: table.columns[c].clone(),
                            });
                        }
                        let rad = if table.in_degrees {
                            raw.to_radians()
                        } else {
                            raw
                        };
                        if !model.joint_in_range(j, rad) {
                            if !clamp {
                                return Err(TrajectoryError::OutOfRange {
                                    frame: f,
                                    time: table.time[f],
                                    dof: table.columns[c].clone(),
                                    value_deg: rad.to_degrees(),
                                    min_deg: lo.to_degrees(),
                                    max_deg: hi.to_degrees(),
                                });
                            }
                            clamped += 1;
                        }
                        rad.clamp(lo, hi)
                    }
                };
                q[f][j.index()] = v;
            }
        }
        if clamped > 0 {
            warnings.push(format!(
                "{clamped} angles outside their DoF's range were clamped"
            ));
        }
        let (qd, qdd) = savitzky_golay_derivatives(&q, dt);
        Ok(Trajectory {
            name: table.name.clone(),
            time: table.time.clone(),
            q,
            qd,
            qdd,
            loads: vec![Vec::new(); n],
            warnings,
        })
    }

    pub fn n_frames(&self) -> usize {
        self.time.len()
    }
}

/// First and second derivatives of each column of `q` (frames x dof, even step `dt`) by a
/// cubic Savitzky-Golay fit over [`SG_WINDOW`] samples.
fn savitzky_golay_derivatives(q: &[Vec<f64>], dt: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let n = q.len();
    let half = SG_WINDOW / 2;
    // Weights for each position of the evaluated sample within the window: the rows of the
    // least-squares pseudo-inverse for the first and second polynomial coefficients.
    let weights: Vec<(DVector<f64>, DVector<f64>)> = (0..SG_WINDOW)
        .map(|pos| {
            let a = DMatrix::from_fn(SG_WINDOW, SG_ORDER + 1, |r, c| {
                ((r as f64 - pos as f64) * dt).powi(c as i32)
            });
            let ata = a.transpose() * &a;
            // The window has more samples than coefficients and distinct abscissae, so A^T A
            // is positive definite.
            let pinv = ata
                .cholesky()
                .expect("Savitzky-Golay normal matrix is SPD")
                .inverse()
                * a.transpose();
            (pinv.row(1).transpose(), pinv.row(2).transpose() * 2.0)
        })
        .collect();
    let mut qd = vec![vec![0.0; q[0].len()]; n];
    let mut qdd = qd.clone();
    for f in 0..n {
        let start = f.saturating_sub(half).min(n - SG_WINDOW);
        let (w1, w2) = &weights[f - start];
        for j in 0..q[0].len() {
            let (mut d1, mut d2) = (0.0, 0.0);
            for k in 0..SG_WINDOW {
                d1 += w1[k] * q[start + k][j];
                d2 += w2[k] * q[start + k][j];
            }
            qd[f][j] = d1;
            qdd[f][j] = d2;
        }
    }
    (qd, qdd)
}

/// Joint torques of every frame of `t` by inverse dynamics alone (no muscles) under `gravity`
/// [m/s^2], with the movement's external loads [frame][dof] (N m).
pub fn joint_torques(
    model: &Model,
    t: &Trajectory,
    gravity: &nalgebra::Vector3<f64>,
) -> Result<Vec<Vec<f64>>, crate::Error> {
    use crate::kinematics::{forward, inverse_dynamics, DynamicsData, KinematicsData};
    if !gravity.iter().all(|x| x.is_finite()) {
        return Err(crate::Error::invalid_value(
            "gravity",
            "must be three finite numbers [m/s^2]",
        ));
    }
    let mut kin = KinematicsData::new(model);
    let mut dy = DynamicsData::new(model);
    let mut out = Vec::with_capacity(t.n_frames());
    for f in 0..t.n_frames() {
        forward(model, &mut kin, &t.q[f])?;
        inverse_dynamics(
            model,
            &kin,
            &mut dy,
            &t.qd[f],
            &t.qdd[f],
            gravity,
            &t.loads[f],
        )?;
        out.push(dy.torque().to_vec());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn savitzky_golay_is_exact_for_cubics_everywhere() {
        let dt = 0.01;
        let q: Vec<Vec<f64>> = (0..40)
            .map(|k| {
                let t = k as f64 * dt;
                vec![1.0 + 2.0 * t - 3.0 * t * t + 4.0 * t * t * t]
            })
            .collect();
        let (qd, qdd) = savitzky_golay_derivatives(&q, dt);
        for k in 0..40 {
            let t = k as f64 * dt;
            assert!(
                (qd[k][0] - (2.0 - 6.0 * t + 12.0 * t * t)).abs() < 1e-9,
                "{k}"
            );
            assert!((qdd[k][0] - (-6.0 + 24.0 * t)).abs() < 1e-6, "{k}");
        }
    }
}
