//! A movement as frames (time, q, qd, qdd, loads): from a [`Motion`] (analytic), or from a
//! table of joint angles read from an OpenSim `.mot`/`.sto` or a CSV file.
//!
//! From a table, q is used as given and qd, qdd come from a Savitzky-Golay filter: a cubic
//! least-squares fit over 11 samples (0.1 s at 100 Hz) around each frame, shifted inside the
//! data at the ends (Savitzky & Golay 1964). It is zero-phase in the interior, and exact for
//! cubic motions.

use nalgebra::{DMatrix, DVector};

use crate::anatomy::Model;
use crate::input::motion::Motion;
use crate::input::sto::StoTable;
use crate::kinematics::ExternalLoad;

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
        let (mut mapper, mut warnings) =
            RowMapper::new(model, &table.columns, table.in_degrees, clamp);
        let mut q = vec![vec![0.0; model.n_dof()]; n];
        for (f, row) in table.rows.iter().enumerate() {
            mapper.map(table.time[f], row, &mut q[f])?;
        }
        warnings.extend(mapper.clamped_warning());
        let (qd, qdd) = savitzky_golay_derivatives(&q, mapper.dt);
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

/// Turns table rows into postures of a model: which column is which DoF, units, finite and
/// range checks (or clamping), an evenly increasing time. Shared by [`Trajectory::from_table`]
/// and the streamed [`TableFrames`], so that both accept and refuse the same tables.
#[derive(Debug)]
struct RowMapper<'m> {
    model: &'m Model,
    column_of: Vec<Option<usize>>,
    columns: Vec<String>,
    neutral: Vec<f64>,
    in_degrees: bool,
    clamp: bool,
    clamped: usize,
    frame: usize,
    previous: f64,
    /// The first step [s] (every step must equal it).
    dt: f64,
}

impl<'m> RowMapper<'m> {
    /// The mapper for a table with `columns` (after `time`), and the warnings about unknown
    /// columns and missing DoF.
    fn new(
        model: &'m Model,
        columns: &[String],
        in_degrees: bool,
        clamp: bool,
    ) -> (RowMapper<'m>, Vec<String>) {
        let mut warnings = Vec::new();
        let mut column_of = vec![None; model.n_dof()];
        let (mut unknown, mut coupled) = (Vec::new(), Vec::new());
        for (c, name) in columns.iter().enumerate() {
            match model.joint_id(name) {
                Some(j) => column_of[j.index()] = Some(c),
                None if model.coupled_name().contains(name) => coupled.push(name.as_str()),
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
        if !coupled.is_empty() {
            warnings.push(format!(
                "columns of coupled joints, ignored (their angles follow their drivers'): {}",
                coupled.join(", ")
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
        let mapper = RowMapper {
            model,
            column_of,
            columns: columns.to_vec(),
            neutral: model.neutral_posture(),
            in_degrees,
            clamp,
            clamped: 0,
            frame: 0,
            previous: 0.0,
            dt: 0.0,
        };
        (mapper, warnings)
    }

    /// The posture [rad] of the next row (at `time`, with `values` per column) into `q`.
    fn map(&mut self, time: f64, values: &[f64], q: &mut [f64]) -> Result<(), TrajectoryError> {
        let f = self.frame;
        if f > 0 {
            let step = time - self.previous;
            // Written so that a NaN step fails too.
            if step <= 0.0 || step.is_nan() {
                return Err(TrajectoryError::TimeNotIncreasing { frame: f, time });
            }
            if f == 1 {
                self.dt = step;
            }
            let dt = self.dt;
            if (step - dt).abs() > 1e-6 * dt.max(1e-9) + 1e-9 {
                return Err(TrajectoryError::UnevenTime {
                    frame: f,
                    time,
                    step,
                    dt,
                });
            }
        }
        if !time.is_finite() {
            return Err(TrajectoryError::NonFinite {
                frame: f,
                time,
                column: "time".into(),
            });
        }
        let model = self.model;
        for j in model.joint_ids() {
            let [lo, hi] = model.joint_range()[j.index()];
            q[j.index()] = match self.column_of[j.index()] {
                None => self.neutral[j.index()],
                Some(c) => {
                    let raw = values[c];
                    if !raw.is_finite() {
                        return Err(TrajectoryError::NonFinite {
                            frame: f,
                            time,
                            column: self.columns[c].clone(),
                        });
                    }
                    let rad = if self.in_degrees {
                        raw.to_radians()
                    } else {
                        raw
                    };
                    if !model.joint_in_range(j, rad) {
                        if !self.clamp {
                            return Err(TrajectoryError::OutOfRange {
                                frame: f,
                                time,
                                dof: self.columns[c].clone(),
                                value_deg: rad.to_degrees(),
                                min_deg: lo.to_degrees(),
                                max_deg: hi.to_degrees(),
                            });
                        }
                        self.clamped += 1;
                    }
                    rad.clamp(lo, hi)
                }
            };
        }
        self.previous = time;
        self.frame += 1;
        Ok(())
    }

    fn clamped_warning(&self) -> Option<String> {
        (self.clamped > 0).then(|| {
            format!(
                "{} angles outside their DoF's range were clamped",
                self.clamped
            )
        })
    }
}

/// Savitzky-Golay weights for an even step `dt`: for each position of the evaluated sample in
/// the [`SG_WINDOW`]-sample window, the rows of the least-squares pseudo-inverse for the first
/// and (times 2) second polynomial coefficients: the first and second derivatives.
fn savitzky_golay_weights(dt: f64) -> Vec<(DVector<f64>, DVector<f64>)> {
    (0..SG_WINDOW)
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
        .collect()
}

/// The first sample of the window frame `f` of `n` is derived from.
fn window_start(f: usize, n: usize) -> usize {
    f.saturating_sub(SG_WINDOW / 2).min(n - SG_WINDOW)
}

/// The derivatives of one frame from its window `rows` (the [`SG_WINDOW`] postures from
/// [`window_start`]), into `qd` and `qdd`.
fn derive<'a>(
    weights: &(DVector<f64>, DVector<f64>),
    rows: &dyn Fn(usize) -> &'a [f64],
    qd: &mut [f64],
    qdd: &mut [f64],
) {
    let (w1, w2) = weights;
    for j in 0..qd.len() {
        let (mut d1, mut d2) = (0.0, 0.0);
        for k in 0..SG_WINDOW {
            d1 += w1[k] * rows(k)[j];
            d2 += w2[k] * rows(k)[j];
        }
        qd[j] = d1;
        qdd[j] = d2;
    }
}

/// First and second derivatives of each column of `q` (frames x dof, even step `dt`) by a
/// cubic Savitzky-Golay fit over [`SG_WINDOW`] samples.
fn savitzky_golay_derivatives(q: &[Vec<f64>], dt: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let n = q.len();
    let weights = savitzky_golay_weights(dt);
    let mut qd = vec![vec![0.0; q[0].len()]; n];
    let mut qdd = qd.clone();
    for f in 0..n {
        let start = window_start(f, n);
        derive(
            &weights[f - start],
            &|k| &q[start + k],
            &mut qd[f],
            &mut qdd[f],
        );
    }
    (qd, qdd)
}

/// One frame of a movement as a [`crate::input::motions::FrameSource`] gives it.
#[derive(Debug, Clone, Copy)]
pub struct FrameRef<'a> {
    /// [s]
    pub time: f64,
    /// [rad], [rad/s], [rad/s^2]
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub qdd: &'a [f64],
    /// The movement's own external loads at this frame.
    pub loads: &'a [ExternalLoad],
}

/// A table of joint angles read from a file in two passes, in memory that does not grow with
/// its length: the first checks every row (the same checks as [`Trajectory::from_table`]) and
/// counts them, the second gives the frames with the same Savitzky-Golay derivatives, from a
/// window of [`SG_WINDOW`] rows.
#[derive(Debug)]
pub struct TableFrames<'m> {
    path: std::path::PathBuf,
    name: String,
    n: usize,
    rows: crate::input::sto::TableRows<std::io::BufReader<std::fs::File>>,
    mapper: RowMapper<'m>,
    weights: Vec<(DVector<f64>, DVector<f64>)>,
    /// The window: (time, posture) of the rows from `base` on.
    window: std::collections::VecDeque<(f64, Vec<f64>)>,
    base: usize,
    next: usize,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    warnings: Vec<String>,
}

/// Why a streamed table cannot be used: the table's own fault, or its rows'.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TableFramesError {
    #[error("{}: {source}", path.display())]
    Table {
        path: std::path::PathBuf,
        source: crate::input::sto::StoError,
    },
    #[error("{}: {source}", path.display())]
    Rows {
        path: std::path::PathBuf,
        source: TrajectoryError,
    },
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

impl<'m> TableFrames<'m> {
    /// Opens the table at `path` (`format`) for `model`, checking every row.
    pub fn open(
        path: &std::path::Path,
        format: crate::input::sto::TableFormat,
        model: &'m Model,
        clamp: bool,
    ) -> Result<TableFrames<'m>, TableFramesError> {
        let table_err = |source| TableFramesError::Table {
            path: path.to_path_buf(),
            source,
        };
        let rows_err = |source| TableFramesError::Rows {
            path: path.to_path_buf(),
            source,
        };
        let open = || -> Result<crate::input::sto::TableRows<_>, TableFramesError> {
            let file = std::fs::File::open(path).map_err(|source| TableFramesError::Read {
                path: path.to_path_buf(),
                source,
            })?;
            crate::input::sto::TableRows::open(std::io::BufReader::new(file), format)
                .map_err(table_err)
        };
        // Pass 1: every row checked and counted.
        let mut rows = open()?;
        let header = rows.header().clone();
        let (mut mapper, mut warnings) =
            RowMapper::new(model, &header.columns, header.in_degrees, clamp);
        let mut q = vec![0.0; model.n_dof()];
        let mut n = 0usize;
        while let Some(row) = rows.next_row() {
            let row = row.map_err(table_err)?;
            mapper
                .map(row.time, &row.values, &mut q)
                .map_err(rows_err)?;
            n += 1;
        }
        if n < SG_WINDOW {
            return Err(rows_err(TrajectoryError::TooShort { frames: n }));
        }
        warnings.extend(mapper.clamped_warning());
        let dt = mapper.dt;
        // Pass 2 reads the rows again as frames are asked for.
        let rows = open()?;
        let (mapper, _) = RowMapper::new(model, &header.columns, header.in_degrees, clamp);
        Ok(TableFrames {
            path: path.to_path_buf(),
            name: header.name,
            n,
            rows,
            mapper,
            weights: savitzky_golay_weights(dt),
            window: std::collections::VecDeque::with_capacity(SG_WINDOW + 1),
            base: 0,
            next: 0,
            qd: vec![0.0; model.n_dof()],
            qdd: vec![0.0; model.n_dof()],
            warnings,
        })
    }

    /// The next frame, None after the last.
    pub fn next_frame(&mut self) -> Option<Result<FrameRef<'_>, TableFramesError>> {
        let f = self.next;
        if f >= self.n {
            return None;
        }
        let start = window_start(f, self.n);
        // Drop the rows before the window, read the rows up to its end.
        while self.base < start {
            self.window.pop_front();
            self.base += 1;
        }
        while self.base + self.window.len() < start + SG_WINDOW {
            let row = match self.rows.next_row() {
                Some(Ok(row)) => row,
                Some(Err(source)) => {
                    return Some(Err(TableFramesError::Table {
                        path: self.path.clone(),
                        source,
                    }))
                }
                None => {
                    return Some(Err(TableFramesError::Rows {
                        path: self.path.clone(),
                        source: TrajectoryError::TooShort {
                            frames: self.base + self.window.len(),
                        },
                    }))
                }
            };
            let mut q = vec![0.0; self.qd.len()];
            if let Err(source) = self.mapper.map(row.time, &row.values, &mut q) {
                // The file changed between the passes.
                return Some(Err(TableFramesError::Rows {
                    path: self.path.clone(),
                    source,
                }));
            }
            self.window.push_back((row.time, q));
        }
        let window = &self.window;
        let offset = start - self.base;
        derive(
            &self.weights[f - start],
            &|k| &window[offset + k].1,
            &mut self.qd,
            &mut self.qdd,
        );
        self.next += 1;
        let (time, q) = &self.window[f - self.base];
        Some(Ok(FrameRef {
            time: *time,
            q,
            qd: &self.qd,
            qdd: &self.qdd,
            loads: &[],
        }))
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// What was filled in or ignored (unknown columns, missing DoF, clamped angles).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }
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
