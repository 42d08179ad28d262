//! Results written as frames are computed, in memory that does not grow with the number of
//! frames: a [`ResultSink`] takes each [`Frame`] of a run and
//! - streams every `.sto` table (and `moment_arms.csv`) row by row;
//! - keeps the summary as running statistics ([`RunStats`]): status counts, reserve runs,
//!   largest reserve and passive moment per DoF, activation statuses, worst residual; the
//!   latency medians and p99 from a uniform sample of at most [`crate::output::stats::TIMING_SAMPLE`] frames
//!   (exact for shorter runs);
//! - keeps the frames that needed reserves for the diagnosis evenly spaced: every s-th of them,
//!   s the smallest power of two that keeps at most [`MAX_DIAGNOSED_FRAMES`] (all of them when
//!   there are fewer), the same frames [`crate::sim::diagnosis::diagnose_reserves`] picks;
//! - keeps the plotted series decimated: below [`PLOT_BUCKETS`] x 2 frames every frame, beyond
//!   that buckets of 2^k frames with each bucket's minimum and maximum (drawn as an envelope)
//!   and mean (the heat map).
//!
//! A sink for a folder writes into a temporary folder beside it (`.NAME.manus-tmp-*`) and, when
//! the run is complete, puts it in place of the old one in two renames (old aside, new in, old
//! removed): the folder is never a mix of two runs. A run that fails or is dropped removes its
//! temporary folder; one killed between the renames, or before it could clean up, leaves debris
//! the next run into the same folder removes (or, for an old set moved aside, puts back) and
//! reports in [`Finished::notes`].

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::anatomy::Model;
use crate::common_error::CommonError;
use crate::kinematics::has_passive;
use crate::output::atomic::{WriteError, MARKER};
use crate::output::plot::{self, Dash, Line};
use crate::output::results::{
    Files, ResultError, ResultOptions, INDEX_FINGER_DOFS, INDEX_FINGER_MUSCLES,
};
use crate::output::stats::RunStats;
use crate::sim::diagnosis::{ReserveDiagnosis, MAX_DIAGNOSED_FRAMES};
use crate::sim::simulate::{Frame, SimConfig, Trial};

/// Plot points kept per series: a run of fewer than 2x this many frames keeps every frame;
/// a longer one buckets of 2, 4, ... frames (between this many and twice this many buckets).
pub const PLOT_BUCKETS: usize = 2000;
/// One file being written.
#[derive(Debug)]
enum Out {
    File(PathBuf, BufWriter<File>),
    Memory(Vec<u8>),
}

impl Out {
    fn writer(&mut self) -> &mut dyn Write {
        match self {
            Out::File(_, w) => w,
            Out::Memory(v) => v,
        }
    }
}

/// The values of a frame a table writes.
type Column = fn(&Frame) -> &Vec<f64>;

/// Where a sink puts its files.
#[derive(Debug)]
enum Store {
    Dir { out: PathBuf, tmp: PathBuf },
    Memory,
}

/// Evenly spaced frames of those that needed reserves (see the module docs): every
/// `stride`-th of them, with its index in the run.
#[derive(Debug)]
struct ReserveSample {
    stride: usize,
    ordinal: usize,
    /// (ordinal among the frames that fell short, index in the run, the frame)
    kept: Vec<(usize, usize, Frame)>,
}

impl ReserveSample {
    fn new() -> ReserveSample {
        ReserveSample {
            stride: 1,
            ordinal: 0,
            kept: Vec::new(),
        }
    }

    fn push(&mut self, k: usize, f: &Frame) {
        if !f.fell_short() {
            return;
        }
        let ordinal = self.ordinal;
        self.ordinal += 1;
        if ordinal % self.stride != 0 {
            return;
        }
        self.kept.push((ordinal, k, f.clone()));
        while self.kept.len() > MAX_DIAGNOSED_FRAMES {
            self.stride *= 2;
            let s = self.stride;
            self.kept.retain(|(o, _, _)| o % s == 0);
        }
    }
}

/// A series kept for a plot, decimated into buckets of `width` frames.
#[derive(Debug, Default, Clone)]
struct Series {
    width: usize,
    time: Vec<f64>,
    min: Vec<Vec<f64>>,
    max: Vec<Vec<f64>>,
    sum: Vec<Vec<f64>>,
    count: Vec<usize>,
}

impl Series {
    fn new() -> Series {
        Series {
            width: 1,
            ..Series::default()
        }
    }

    fn push(&mut self, time: f64, values: &[f64]) {
        let open = self.count.last().is_some_and(|c| *c < self.width);
        if open {
            let b = self.count.len() - 1;
            for (i, v) in values.iter().enumerate() {
                self.min[b][i] = self.min[b][i].min(*v);
                self.max[b][i] = self.max[b][i].max(*v);
                self.sum[b][i] += v;
            }
            self.count[b] += 1;
        } else {
            self.time.push(time);
            self.min.push(values.to_vec());
            self.max.push(values.to_vec());
            self.sum.push(values.to_vec());
            self.count.push(1);
        }
        // Merge when 2 x PLOT_BUCKETS buckets are full (an even number: pairs merge).
        if self.count.len() == 2 * PLOT_BUCKETS && self.count.last() == Some(&self.width) {
            self.merge();
        }
    }

    /// Halves the number of buckets (pairs merge), doubling their width.
    fn merge(&mut self) {
        let n = self.count.len() / 2;
        for b in 0..n {
            let (a, c) = (2 * b, 2 * b + 1);
            self.time[b] = self.time[a];
            for i in 0..self.min[a].len() {
                self.min[b][i] = self.min[a][i].min(self.min[c][i]);
                self.max[b][i] = self.max[a][i].max(self.max[c][i]);
                self.sum[b][i] = self.sum[a][i] + self.sum[c][i];
            }
            self.count[b] = self.count[a] + self.count[c];
        }
        for v in [&mut self.min, &mut self.max, &mut self.sum] {
            v.truncate(n);
        }
        self.time.truncate(n);
        self.count.truncate(n);
        self.width *= 2;
    }

    fn column(rows: &[Vec<f64>], i: usize) -> Vec<f64> {
        rows.iter().map(|r| r[i]).collect()
    }

    fn means(&self) -> Vec<Vec<f64>> {
        self.sum
            .iter()
            .zip(&self.count)
            .map(|(s, c)| s.iter().map(|v| v / *c as f64).collect())
            .collect()
    }
}

/// What a finished sink produced.
#[derive(Debug)]
pub struct Finished {
    /// The files written (a folder sink) or their names and bytes (an in-memory sink).
    pub written: Vec<PathBuf>,
    pub files: Vec<(String, Vec<u8>)>,
    pub diagnoses: Vec<ReserveDiagnosis>,
    pub stats: RunStats,
    /// What was found and cleaned up from an earlier, interrupted run.
    pub notes: Vec<String>,
}

/// Writes a run's results as its frames come (see the module docs).
#[derive(Debug)]
pub struct ResultSink {
    model: Arc<Model>,
    config: SimConfig,
    options: ResultOptions,
    name: String,
    declared: usize,
    store: Store,
    tables: Vec<(&'static str, Out, Column)>,
    moment_arms: Option<Out>,
    stats: RunStats,
    sample: ReserveSample,
    dof_plot: Vec<usize>,
    muscle_plot: Vec<usize>,
    /// angles [deg] and torques of the plotted DoF, forces and activations of the plotted
    /// muscles, every muscle's activation, every DoF's reserve [mN m].
    series: [Series; 6],
    row: String,
    notes: Vec<String>,
    finished: bool,
    /// The 3D page (`view.html`), when asked for.
    view: Option<Box<crate::output::view::Recorder>>,
}

impl ResultSink {
    /// A sink that writes into folder `out` (replacing a previous result set there only when
    /// the run is complete). `n_frames`: how many frames will be pushed (the tables' headers
    /// say it). A folder that exists and is neither empty nor a manus result set is refused.
    pub fn to_dir(
        out: &Path,
        model: &Arc<Model>,
        config: &SimConfig,
        options: &ResultOptions,
        name: &str,
        n_frames: usize,
    ) -> Result<ResultSink, ResultError> {
        let notes = crate::output::atomic::clean_debris(out)?;
        crate::output::atomic::check_replaceable(out)?;
        let tmp = crate::output::atomic::temporary_dir(out)?;
        let mut sink = ResultSink::new(
            model,
            config,
            options,
            name,
            n_frames,
            Store::Dir {
                out: out.to_path_buf(),
                tmp,
            },
        )?;
        sink.notes = notes;
        Ok(sink)
    }

    /// A sink that keeps its files in memory ([`Finished::files`]).
    pub fn in_memory(
        model: &Arc<Model>,
        config: &SimConfig,
        options: &ResultOptions,
        name: &str,
        n_frames: usize,
    ) -> Result<ResultSink, ResultError> {
        ResultSink::new(model, config, options, name, n_frames, Store::Memory)
    }

    fn new(
        model: &Arc<Model>,
        config: &SimConfig,
        options: &ResultOptions,
        name: &str,
        n_frames: usize,
        store: Store,
    ) -> Result<ResultSink, ResultError> {
        let muscles = model.muscle_name();
        let chosen: Vec<String> = if options.muscles.is_empty() {
            INDEX_FINGER_MUSCLES
                .iter()
                .filter(|m| model.muscle_id(m).is_some())
                .map(|m| m.to_string())
                .collect()
        } else {
            options.muscles.clone()
        };
        let mut muscle_plot = Vec::new();
        for m in &chosen {
            let id = model
                .muscle_id(m)
                .ok_or_else(|| ResultError::UnknownMuscle(m.clone(), muscles.join(", ")))?;
            muscle_plot.push(id.index());
        }
        let dof_plot: Vec<usize> = {
            let index: Vec<usize> = INDEX_FINGER_DOFS
                .iter()
                .filter_map(|d| model.joint_id(d))
                .map(|j| j.index())
                .collect();
            if index.is_empty() {
                (0..model.n_dof().min(6)).collect()
            } else {
                index
            }
        };
        let mut sink = ResultSink {
            model: Arc::clone(model),
            config: config.clone(),
            options: options.clone(),
            name: name.to_string(),
            declared: n_frames,
            store,
            tables: Vec::new(),
            moment_arms: None,
            stats: RunStats::new(model.n_dof()),
            sample: ReserveSample::new(),
            dof_plot,
            muscle_plot,
            series: std::array::from_fn(|_| Series::new()),
            row: String::new(),
            notes: Vec::new(),
            finished: false,
            view: None,
        };
        let dofs = model.joint_name().to_vec();
        let muscles = muscles.to_vec();
        type Get = Column;
        let mut specs: Vec<(&'static str, &str, &[String], Get)> = vec![
            ("kinematics.sto", "joint angles [rad]", &dofs, |f| &f.q),
            (
                "torques.sto",
                "inverse-dynamics joint torques [N m]",
                &dofs,
                |f| &f.torque,
            ),
        ];
        if has_passive(model) {
            specs.push((
                "passive_torques.sto",
                "passive joint moments [N m] (ligaments, capsule; + in the DoF's direction)",
                &dofs,
                |f| &f.passive_torque,
            ));
        }
        if config.joint_stops && !model.stops().is_empty() {
            specs.push((
                "stop_torques.sto",
                "joint stop reactions [N m] (a joint resting on an end of its range that is a \
                 stop; + in the DoF's direction)",
                &dofs,
                |f| &f.stop_torque,
            ));
        }
        if crate::sim::simulate::settles(model, config) {
            specs.push((
                "settle_drift.sto",
                "how far each joint settled from the movement's angle [rad] (a joint the model \
                 lets settle, JointSpec::settle: the hand's posture is kinematics.sto plus this)",
                &dofs,
                |f| &f.drift,
            ));
        }
        specs.extend([
            (
                "forces.sto",
                "muscle forces [N]",
                &muscles[..],
                (|f| &f.force) as Get,
            ),
            (
                "activations.sto",
                "muscle activations [0-1]",
                &muscles,
                |f| &f.activation,
            ),
            ("strains.sto", "fibre strains [-]", &muscles, |f| &f.strain),
            ("reserves.sto", "reserve torques [N m]", &dofs, |f| {
                &f.reserve
            }),
        ]);
        for (file, what, columns, get) in specs {
            let mut out = sink.open(file)?;
            let header = format!(
                "{} {what}\nversion=1\nnRows={n_frames}\nnColumns={}\ninDegrees=no\nendheader\ntime\t{}\n",
                sink.name,
                columns.len() + 1,
                columns.join("\t")
            );
            sink.write(&mut out, file, header.as_bytes())?;
            sink.tables.push((file, out, get));
        }
        if options.moment_arms {
            let mut out = sink.open("moment_arms.csv")?;
            sink.write(&mut out, "moment_arms.csv", b"time,dof,muscle,r_m\n")?;
            sink.moment_arms = Some(out);
        }
        Ok(sink)
    }

    fn open(&self, name: &str) -> Result<Out, ResultError> {
        match &self.store {
            Store::Memory => Ok(Out::Memory(Vec::new())),
            Store::Dir { tmp, .. } => {
                let path = tmp.join(name);
                let file = File::create(&path).map_err(|source| WriteError {
                    path: path.clone(),
                    source,
                })?;
                Ok(Out::File(path, BufWriter::new(file)))
            }
        }
    }

    fn write(&self, out: &mut Out, name: &str, bytes: &[u8]) -> Result<(), ResultError> {
        out.writer().write_all(bytes).map_err(|source| {
            ResultError::from(WriteError {
                path: self.path_of(name),
                source,
            })
        })
    }

    fn path_of(&self, name: &str) -> PathBuf {
        match &self.store {
            Store::Dir { out, .. } => out.join(name),
            Store::Memory => PathBuf::from(name),
        }
    }

    /// Also writes `view.html`, the run in 3D (`manus::output::view`), made from the same frames.
    pub fn with_view(mut self) -> Self {
        let model = Arc::clone(&self.model);
        self.view = Some(Box::new(crate::output::view::Recorder::new(
            model,
            &self.name,
            self.declared,
        )));
        self
    }

    /// Frames taken so far.
    pub fn frames(&self) -> usize {
        self.stats.frames
    }

    /// Takes the next frame.
    pub fn push(&mut self, f: &Frame) -> Result<(), ResultError> {
        let k = self.stats.frames;
        if k >= self.declared {
            return Err(CommonError::invalid_value(
                "frames",
                format!(
                    "more frames than the {} the sink was opened for",
                    self.declared
                ),
            )
            .into());
        }
        if let Some(v) = &mut self.view {
            v.push(f.into())?;
        }
        let mut tables = std::mem::take(&mut self.tables);
        let mut result = Ok(());
        for (file, out, get) in tables.iter_mut() {
            self.row.clear();
            let _ = write!(self.row, "{:.6}", f.time);
            for v in get(f) {
                let _ = write!(self.row, "\t{v:.9}");
            }
            self.row.push('\n');
            let row = std::mem::take(&mut self.row);
            result = result.and_then(|()| self.write(out, file, row.as_bytes()));
            self.row = row;
        }
        self.tables = tables;
        result?;
        if let Some(mut out) = self.moment_arms.take() {
            let (dofs, muscles) = (self.model.joint_name(), self.model.muscle_name());
            self.row.clear();
            for (i, m) in muscles.iter().enumerate() {
                for (j, d) in dofs.iter().enumerate() {
                    let r = f.moment_arm[(j, i)];
                    if r != 0.0 {
                        let _ = writeln!(self.row, "{:.6},{d},{m},{r:.9e}", f.time);
                    }
                }
            }
            let row = std::mem::take(&mut self.row);
            let done = self.write(&mut out, "moment_arms.csv", row.as_bytes());
            self.row = row;
            self.moment_arms = Some(out);
            done?;
        }
        self.stats.push(k, f);
        self.sample.push(k, f);
        let deg = 180.0 / std::f64::consts::PI;
        let pick = |index: &[usize], v: &[f64], scale: f64| -> Vec<f64> {
            index.iter().map(|&i| v[i] * scale).collect()
        };
        let [angles, torques, forces, activations, heat, reserves] = &mut self.series;
        angles.push(f.time, &pick(&self.dof_plot, &f.q, deg));
        torques.push(f.time, &pick(&self.dof_plot, &f.torque, 1.0));
        forces.push(f.time, &pick(&self.muscle_plot, &f.force, 1.0));
        activations.push(f.time, &pick(&self.muscle_plot, &f.activation, 1.0));
        heat.push(f.time, &f.activation);
        let mreserve: Vec<f64> = f.reserve.iter().map(|r| r * 1e3).collect();
        reserves.push(f.time, &mreserve);
        Ok(())
    }

    /// Diagnoses the kept reserve frames, writes the summary, the diagnosis and the plots, and
    /// (a folder sink) puts the folder in place.
    pub fn finish(mut self) -> Result<Finished, ResultError> {
        if self.stats.frames != self.declared {
            return Err(CommonError::invalid_value(
                "frames",
                format!(
                    "{} frames pushed, {} declared",
                    self.stats.frames, self.declared
                ),
            )
            .into());
        }
        let kept: Vec<(usize, &Frame)> = self.sample.kept.iter().map(|(_, k, f)| (*k, f)).collect();
        let diagnoses = crate::sim::diagnosis::diagnose_frames(&self.model, &kept);
        let mut extra: Vec<(String, Vec<u8>)> = Vec::new();
        if !diagnoses.is_empty() {
            let time_of: BTreeMap<usize, f64> = kept.iter().map(|(k, f)| (*k, f.time)).collect();
            extra.push((
                "reserves_explained.csv".into(),
                crate::output::results::reserves_explained_csv(
                    self.model.joint_name(),
                    &|k| time_of[&k],
                    &diagnoses,
                )
                .into(),
            ));
        }
        extra.push((
            "summary.json".into(),
            crate::output::results::summary_json(
                &self.model,
                &self.config,
                &self.name,
                &self.stats,
                &self.options,
                &diagnoses,
            )
            .into(),
        ));
        for (name, svg) in self.plots(&diagnoses)? {
            extra.push((name.to_string(), svg.into()));
        }
        if let Some(v) = self.view.take() {
            let title = format!("manus: {} on {}", self.name, self.model.name());
            extra.push((
                "view.html".into(),
                crate::output::view::page(&title, &[*v]).into(),
            ));
        }
        // Close the streamed files.
        let mut files = Vec::new();
        let mut written = Vec::new();
        for (name, out) in std::mem::take(&mut self.tables)
            .into_iter()
            .map(|(n, o, _)| (n.to_string(), o))
            .chain(
                self.moment_arms
                    .take()
                    .map(|o| ("moment_arms.csv".to_string(), o)),
            )
        {
            match out {
                Out::Memory(bytes) => files.push((name, bytes)),
                Out::File(path, mut w) => {
                    w.flush().map_err(|source| WriteError {
                        path: path.clone(),
                        source,
                    })?;
                    written.push(name);
                }
            }
        }
        match &self.store {
            Store::Memory => files.extend(extra),
            Store::Dir { tmp, out } => {
                for (name, bytes) in &extra {
                    let path = tmp.join(name);
                    std::fs::write(&path, bytes).map_err(|source| WriteError {
                        path: out.join(name),
                        source,
                    })?;
                    written.push(name.clone());
                }
                std::fs::write(tmp.join(MARKER), b"manus result set\n").map_err(|source| {
                    WriteError {
                        path: out.join(MARKER),
                        source,
                    }
                })?;
                crate::output::atomic::put_in_place(tmp, out)?;
            }
        }
        // The order `manus simulate` has always listed its files in.
        let written = match &self.store {
            Store::Dir { out, .. } => written.into_iter().map(|n| out.join(n)).collect(),
            Store::Memory => Vec::new(),
        };
        self.finished = true;
        Ok(Finished {
            written,
            files,
            diagnoses,
            stats: self.stats.clone(),
            notes: std::mem::take(&mut self.notes),
        })
    }

    fn plots(
        &self,
        diagnoses: &[ReserveDiagnosis],
    ) -> Result<Vec<(&'static str, String)>, ResultError> {
        let (model, name) = (&*self.model, &self.name);
        let dofs = model.joint_name();
        let muscles = model.muscle_name();
        let [angles, torques, forces, activations, heat, reserves] = &self.series;
        // A series as plain lines (every frame kept) or as min/max envelopes.
        let lines = |s: &Series, names: Vec<String>| -> Vec<Line> {
            let mut out = Vec::new();
            for (k, n) in names.iter().enumerate() {
                if s.width == 1 {
                    out.push((n.clone(), Series::column(&s.max, k), k, Dash::Solid));
                } else {
                    out.push((
                        format!("{n} (max)"),
                        Series::column(&s.max, k),
                        k,
                        Dash::Solid,
                    ));
                    out.push((
                        format!("{n} (min)"),
                        Series::column(&s.min, k),
                        k,
                        Dash::Dashed,
                    ));
                }
            }
            out
        };
        let draw = |title: String, y: &str, s: &Series, l: Vec<Line>| {
            let title = if s.width > 1 {
                format!("{title} (min and max per {} frames)", s.width)
            } else {
                title
            };
            let styled = plot::styled(&l);
            plot::styled_time_series_svg(&title, y, &s.time, &styled)
        };
        let dof_names: Vec<String> = self.dof_plot.iter().map(|&j| dofs[j].clone()).collect();
        let muscle_names: Vec<String> = self
            .muscle_plot
            .iter()
            .map(|&i| muscles[i].clone())
            .collect();
        let mut out = vec![
            (
                "angles.svg",
                draw(
                    format!("{name}: joint angles"),
                    "angle [deg]",
                    angles,
                    lines(angles, dof_names.clone()),
                )?,
            ),
            (
                "torques.svg",
                draw(
                    format!("{name}: joint torques (inverse dynamics)"),
                    "torque [N m]",
                    torques,
                    lines(torques, dof_names),
                )?,
            ),
            (
                "forces.svg",
                draw(
                    format!("{name}: muscle forces"),
                    "force [N]",
                    forces,
                    lines(forces, muscle_names.clone()),
                )?,
            ),
            (
                "activations.svg",
                draw(
                    format!("{name}: muscle activations"),
                    "activation [0-1]",
                    activations,
                    lines(activations, muscle_names),
                )?,
            ),
            (
                "activation_heatmap.svg",
                plot::heat_map_svg(
                    &format!("{name}: activations of all {} muscles", muscles.len()),
                    &heat.time,
                    muscles,
                    &heat.means(),
                    100,
                )?,
            ),
        ];
        // The reserve torques of the DoF that needed them (the six largest), beside the
        // certified least reserve of each diagnosed frame.
        let peak = |j: usize| self.stats.largest_reserve[j].abs();
        let mut reserve_dofs: Vec<usize> = (0..dofs.len())
            .filter(|&j| peak(j) > manus_optim::RESERVE_THRESHOLD)
            .collect();
        let n_reserve_dofs = reserve_dofs.len();
        reserve_dofs.sort_by(|&a, &b| peak(b).total_cmp(&peak(a)));
        reserve_dofs.truncate(crate::output::results::RESERVE_PLOT_DOFS);
        reserve_dofs.sort_unstable();
        if !reserve_dofs.is_empty() {
            let picked = Series {
                width: reserves.width,
                time: reserves.time.clone(),
                min: reserves
                    .min
                    .iter()
                    .map(|r| reserve_dofs.iter().map(|&j| r[j]).collect())
                    .collect(),
                max: reserves
                    .max
                    .iter()
                    .map(|r| reserve_dofs.iter().map(|&j| r[j]).collect())
                    .collect(),
                sum: Vec::new(),
                count: Vec::new(),
            };
            let names: Vec<String> = reserve_dofs.iter().map(|&j| dofs[j].clone()).collect();
            let mut l = lines(&picked, names);
            if diagnoses.len() == self.stats.short_frames {
                // Each diagnosed frame's bound in its bucket (the largest there).
                let mut least = vec![0.0; picked.time.len()];
                for d in diagnoses {
                    let b = d.frame / picked.width;
                    if b < least.len() {
                        least[b] = f64::max(least[b], d.reach.certified_bound.max(0.0) * 1e3);
                    }
                }
                l.push((
                    "certified least |reserve|".to_string(),
                    least,
                    l.len(),
                    Dash::Solid,
                ));
            }
            let title = if n_reserve_dofs > reserve_dofs.len() {
                format!(
                    "{name}: reserve torques ({} largest of {n_reserve_dofs} DoF)",
                    reserve_dofs.len()
                )
            } else {
                format!("{name}: reserve torques")
            };
            out.push((
                "reserves.svg",
                draw(title, "reserve torque [mN m]", &picked, l)?,
            ));
        }
        Ok(out)
    }
}

impl Drop for ResultSink {
    fn drop(&mut self) {
        if !self.finished {
            if let Store::Dir { tmp, .. } = &self.store {
                let _ = std::fs::remove_dir_all(tmp);
            }
        }
    }
}

/// The files of `trial` as (file name, bytes) and the diagnosis of its frames that fell short
/// (at most [`crate::sim::diagnosis::MAX_DIAGNOSED_FRAMES`], evenly spaced): exactly what [`write_simulation`] writes,
/// made in memory by the same [`ResultSink`].
pub fn result_files(
    model: &Arc<Model>,
    config: &SimConfig,
    trial: &Trial,
    options: &ResultOptions,
) -> Result<(Files, Vec<ReserveDiagnosis>), ResultError> {
    let mut sink = ResultSink::in_memory(model, config, options, &trial.name, trial.frames.len())?;
    for f in &trial.frames {
        sink.push(f)?;
    }
    let done = sink.finish()?;
    Ok((done.files, done.diagnoses))
}

/// What `manus simulate` writes for a trial held in memory: every result file into folder
/// `out`, replacing an earlier result set there only once the new one is complete. Returns
/// the sink's account (files written, diagnoses, statistics, what was cleaned up).
pub fn write_simulation(
    out: &Path,
    model: &Arc<Model>,
    config: &SimConfig,
    trial: &Trial,
    options: &ResultOptions,
) -> Result<Finished, ResultError> {
    let mut sink =
        ResultSink::to_dir(out, model, config, options, &trial.name, trial.frames.len())?;
    for f in &trial.frames {
        sink.push(f)?;
    }
    sink.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimated_series_keep_every_minimum_maximum_and_mean() {
        // A ramp with a spike: whatever the bucket width, the envelope holds the spike and the
        // means average to the ramp's mean.
        let n = 10 * PLOT_BUCKETS + 3;
        let mut s = Series::new();
        for k in 0..n {
            let v = if k == 7777 { 1e6 } else { k as f64 };
            s.push(k as f64 * 0.01, &[v, -v]);
        }
        assert!(s.width > 1 && s.count.len() <= 2 * PLOT_BUCKETS && s.count.len() >= PLOT_BUCKETS);
        assert_eq!(
            s.count.iter().sum::<usize>(),
            n,
            "no frame lost in the merges"
        );
        let b = 7777 / s.width;
        assert_eq!(s.max[b][0], 1e6);
        assert_eq!(s.min[b][1], -1e6);
        assert_eq!(s.min[b][0], (b * s.width) as f64);
        assert_eq!(s.time[b], (b * s.width) as f64 * 0.01);
        let total: f64 = s.sum.iter().map(|r| r[0]).sum();
        let expected: f64 = (0..n).map(|k| if k == 7777 { 1e6 } else { k as f64 }).sum();
        assert!((total - expected).abs() < 1e-6 * expected);
        // Short series are kept as they are.
        let mut short = Series::new();
        for k in 0..(2 * PLOT_BUCKETS - 1) {
            short.push(k as f64, &[k as f64]);
        }
        assert_eq!(short.width, 1);
        assert_eq!(short.max.len(), 2 * PLOT_BUCKETS - 1);
    }

    #[test]
    fn the_reserve_sample_keeps_every_s_th_frame_that_fell_short() {
        let model = crate::anatomy::default_model();
        let mut f = Frame::new(model.n_dof(), model.n_muscles(), model.stops().len());
        f.status = manus_optim::Status::SolvedWithReserves {
            dof: 0,
            torque: 1.0,
        };
        let mut sample = ReserveSample::new();
        for k in 0..1300 {
            sample.push(k, &f);
        }
        // 1300 frames: stride 4 keeps 325 (stride 2 would keep 650 > 500).
        assert_eq!(sample.stride, 4);
        let index: Vec<usize> = sample.kept.iter().map(|(_, k, _)| *k).collect();
        assert_eq!(index, (0..1300).step_by(4).collect::<Vec<_>>());
    }
}
