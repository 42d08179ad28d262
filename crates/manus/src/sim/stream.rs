//! `manus stream`: one posture per input line, one result line per frame, as soon as it is
//! computed (for haptic and VR loops).
//!
//! Input: comma-separated numbers in radians, either q (n_dof values) or q, qd, qdd (3 n_dof);
//! blank lines and lines starting with `#` are skipped. When only q is given, qd and qdd are
//! backward differences at the stream's rate (first and second order, zero until there are
//! enough frames), which is what a causal loop can have. Output: a header line, then per frame
//! `frame,time,status,max_reserve_nm,F_<muscle>...,a_<muscle>...`. A bad line (wrong count,
//! not a number, NaN, an angle outside its range) gives `error,<line>,<message>` and the
//! stream goes on, without advancing time or the differentiation history.

use std::fmt::Write as _;
use std::io::{BufRead, Write};
use std::sync::Arc;

use crate::anatomy::Model;
use crate::input::posture::PostureSpecError;
use crate::sim::simulate::{ConfigError, Frame, SimConfig, SimError, Simulator};

/// Per-line parsing and online differentiation state.
#[derive(Debug)]
pub struct Stream {
    model: Arc<Model>,
    sim: Simulator,
    dt: f64,
    frame: usize,
    values: Vec<f64>,
    // the last two accepted postures
    q1: Vec<f64>,
    q2: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    out: String,
    /// External loads from a loads file, by stream time, and the buffer they are put in.
    loads: Option<crate::input::loads::Loads>,
    load_buf: Vec<crate::kinematics::ExternalLoad>,
}

impl Stream {
    /// A stream at `rate` [Hz] (must be positive and finite).
    pub fn new(
        model: impl Into<Arc<Model>>,
        config: SimConfig,
        rate: f64,
    ) -> Result<Self, SimError> {
        let model: Arc<Model> = model.into();
        if !(rate.is_finite() && rate > 0.0) {
            return Err(SimError::Config(ConfigError::Invalid {
                setting: "rate",
                reason: format!("{rate} must be a positive number of frames per second"),
            }));
        }
        let n = model.n_dof();
        Ok(Stream {
            sim: Simulator::new(Arc::clone(&model), config)?,
            model,
            dt: 1.0 / rate,
            frame: 0,
            values: Vec::with_capacity(3 * n),
            q1: vec![0.0; n],
            q2: vec![0.0; n],
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            out: String::new(),
            loads: None,
            load_buf: Vec::new(),
        })
    }

    /// Adds external loads (`manus stream --loads FILE`), applied by stream time (frame / rate).
    pub fn with_loads(mut self, loads: crate::input::loads::Loads) -> Self {
        self.loads = Some(loads);
        self
    }

    /// The header line (no newline).
    pub fn header(&self) -> String {
        let mut h = String::from("frame,time,status,max_reserve_nm");
        for m in self.model.muscle_name() {
            let _ = write!(h, ",F_{m}");
        }
        for m in self.model.muscle_name() {
            let _ = write!(h, ",a_{m}");
        }
        h
    }

    /// The output line for input `line` (numbered `line_no` from 1), or None for a skipped line.
    pub fn line(&mut self, line_no: usize, line: &str) -> Option<&str> {
        let mut out = std::mem::take(&mut self.out);
        out.clear();
        let number = self.frame;
        let answered = match self.step_line(line) {
            None => false,
            Some(Ok(f)) => {
                write_frame(&mut out, number, f);
                true
            }
            Some(Err(message)) => {
                let _ = write!(out, "error,{line_no},{message}");
                true
            }
        };
        self.out = out;
        answered.then_some(self.out.as_str())
    }

    /// Frames computed so far (the next frame's number).
    pub fn frames(&self) -> usize {
        self.frame
    }

    /// Computes the frame of input `line`: None for a skipped line (blank, `#`), the reason for
    /// a bad one (time and the differentiation history do not advance then).
    pub fn step_line(&mut self, line: &str) -> Option<Result<&Frame, String>> {
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            return None;
        }
        Some(self.frame_of(text))
    }

    fn frame_of(&mut self, text: &str) -> Result<&Frame, String> {
        let n = self.model.n_dof();
        self.values.clear();
        for (k, field) in text.split(',').enumerate() {
            let v: f64 = field
                .trim()
                .parse()
                .map_err(|_| format!("value {} `{}` is not a number", k + 1, field.trim()))?;
            if !v.is_finite() {
                return Err(format!("value {} is {v}, not a finite number", k + 1));
            }
            self.values.push(v);
        }
        if self.values.len() != n && self.values.len() != 3 * n {
            return Err(format!(
                "{} values; expected {n} (q) or {} (q, qd, qdd) in radians",
                self.values.len(),
                3 * n
            ));
        }
        for j in self.model.joint_ids() {
            let v = self.values[j.index()];
            if !self.model.joint_in_range(j, v) {
                let [lo, hi] = self.model.joint_range()[j.index()];
                let err = PostureSpecError::OutOfRange {
                    dof: self.model.joint_name()[j.index()].clone(),
                    value_deg: v.to_degrees(),
                    min_deg: lo.to_degrees(),
                    max_deg: hi.to_degrees(),
                };
                return Err(err.to_string());
            }
        }
        self.q.copy_from_slice(&self.values[..n]);
        if self.values.len() == 3 * n {
            self.qd.copy_from_slice(&self.values[n..2 * n]);
            self.qdd.copy_from_slice(&self.values[2 * n..]);
        } else {
            let dt = self.dt;
            for j in 0..n {
                let (q, q1, q2) = (self.q[j], self.q1[j], self.q2[j]);
                self.qd[j] = if self.frame >= 1 { (q - q1) / dt } else { 0.0 };
                self.qdd[j] = if self.frame >= 2 {
                    (q - 2.0 * q1 + q2) / (dt * dt)
                } else {
                    0.0
                };
            }
        }
        let time = self.frame as f64 * self.dt;
        self.load_buf.clear();
        if let Some(l) = &self.loads {
            l.at(time, &mut self.load_buf);
        }
        let f = self
            .sim
            .step(time, &self.q, &self.qd, &self.qdd, &self.load_buf)
            .map_err(|e| e.to_string())?;
        std::mem::swap(&mut self.q2, &mut self.q1);
        self.q1.copy_from_slice(&self.q);
        self.frame += 1;
        Ok(f)
    }
}

/// `manus stream`'s line for frame `number`: frame, time, status, largest reserve, forces and
/// activations.
fn write_frame(out: &mut String, number: usize, f: &Frame) {
    let max_reserve = f.reserve.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let _ = write!(
        out,
        "{number},{:.6},{},{max_reserve:.6e}",
        f.time,
        f.status.name()
    );
    for x in &f.force {
        let _ = write!(out, ",{x:.6}");
    }
    for x in &f.activation {
        let _ = write!(out, ",{x:.6}");
    }
}

/// Runs a stream from `input` to `output`, flushing after every line.
pub fn run(
    model: impl Into<Arc<Model>>,
    config: SimConfig,
    rate: f64,
    loads: Option<crate::input::loads::Loads>,
    mut input: impl BufRead,
    mut output: impl Write,
) -> Result<StreamReport, StreamError> {
    let mut stream = Stream::new(model, config, rate).map_err(StreamError::Setup)?;
    if let Some(l) = loads {
        stream = stream.with_loads(l);
    }
    writeln!(output, "{}", stream.header()).map_err(StreamError::Io)?;
    let mut report = StreamReport::default();
    let mut bytes = Vec::new();
    for k in 1.. {
        bytes.clear();
        if input
            .read_until(b'\n', &mut bytes)
            .map_err(StreamError::Io)?
            == 0
        {
            break;
        }
        let start = std::time::Instant::now();
        let out = match std::str::from_utf8(&bytes) {
            Ok(line) => stream.line(k, line),
            // A line that is not text is a bad line like any other: said, and the stream goes on.
            Err(_) => {
                stream.out.clear();
                let _ = write!(stream.out, "error,{k},the line is not UTF-8 text");
                Some(stream.out.as_str())
            }
        };
        if let Some(out) = out {
            report.lines += 1;
            report.errors += usize::from(out.starts_with("error,"));
            writeln!(output, "{out}").map_err(StreamError::Io)?;
            output.flush().map_err(StreamError::Io)?;
            report.latency.add(start.elapsed());
        }
    }
    Ok(report)
}

/// What a stream did: lines answered, error lines among them, and the latency from reading a
/// line to writing its answer (a histogram of 2 % bins: constant memory however long the
/// stream).
#[derive(Debug, Default)]
pub struct StreamReport {
    pub lines: usize,
    pub errors: usize,
    pub latency: LatencyHistogram,
}

/// Durations in logarithmic bins (ratio 1.02, from 10 ns): quantiles to 2 %.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Vec<u64>,
    count: u64,
    max: std::time::Duration,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            bins: vec![0; 1400],
            count: 0,
            max: std::time::Duration::ZERO,
        }
    }
}

impl LatencyHistogram {
    const RATIO: f64 = 1.02;
    const FLOOR_NS: f64 = 10.0;

    pub fn add(&mut self, d: std::time::Duration) {
        let ns = (d.as_nanos() as f64).max(Self::FLOOR_NS);
        let k = ((ns / Self::FLOOR_NS).ln() / Self::RATIO.ln()) as usize;
        let last = self.bins.len() - 1;
        self.bins[k.min(last)] += 1;
        self.count += 1;
        self.max = self.max.max(d);
    }

    /// The `q`-quantile (0..1) [us]: the lower edge of its bin.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (k, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= target {
                return Self::FLOOR_NS * Self::RATIO.powi(k as i32) / 1e3;
            }
        }
        self.max.as_secs_f64() * 1e6
    }

    pub fn max_us(&self) -> f64 {
        self.max.as_secs_f64() * 1e6
    }
}

impl StreamReport {
    /// One line for stderr at the end of a stream.
    pub fn summary(&self) -> String {
        let h = &self.latency;
        format!(
            "stream: {} lines answered ({} errors); latency per line median {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
            self.lines,
            self.errors,
            h.quantile_us(0.5),
            h.quantile_us(0.99),
            h.quantile_us(0.999),
            h.max_us()
        )
    }
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StreamError {
    #[error("{0}")]
    Setup(SimError),
    #[error("stream: {0}")]
    Io(std::io::Error),
}
