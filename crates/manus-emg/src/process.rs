//! From a recording to normalised EMG and activation: checks, filtering, rectification,
//! envelope, normalisation, electromechanical delay and resampling to frame times.

use serde::{Deserialize, Serialize};

use crate::filter::{butterworth, Band, DesignError};
use crate::{EmgToActivation, InvalidShapeFactor};

/// A recording: sample times [s] and named channels of equal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub time: Vec<f64>,
    pub channels: Vec<(String, Vec<f64>)>,
}

/// What a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Input {
    /// Raw sEMG: band-pass, rectify, low-pass, normalise.
    #[default]
    Raw,
    /// Already an amplitude envelope (e.g. Ottobock MyoBock electrodes): normalise only.
    Envelope,
}

/// How a channel's normalised EMG is scaled to [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Normalise {
    /// Divide by this envelope value of a maximal voluntary contraction (in the channel's
    /// units after processing).
    Mvc(f64),
    /// Divide by the largest value of the processed trial.
    TrialMax,
}

/// One channel of a recording and the muscle it stands for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Column name in the recording.
    pub column: String,
    /// The model muscle it is compared with.
    pub muscle: String,
    #[serde(default)]
    pub input: Input,
    #[serde(default = "trial_max")]
    pub normalise: Normalise,
    /// The amplifier's rail in the channel's units: samples at or above it are saturated.
    /// Without it, a run of the channel's largest value held flat is taken as saturation.
    #[serde(default)]
    pub rail: Option<f64>,
}

fn trial_max() -> Normalise {
    Normalise::TrialMax
}

/// Filter settings, shared by the channels of a map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Processing {
    /// Band-pass edges [Hz] for raw EMG (20-450 Hz: the sEMG band De Luca et al. 2010, J Biomech
    /// 43:1573-1579, recommend).
    pub band_pass: (f64, f64),
    pub band_pass_order: usize,
    /// Envelope low-pass [Hz] (6 Hz, the usual choice for activation envelopes, Lloyd & Besier
    /// 2003).
    pub low_pass: f64,
    pub low_pass_order: usize,
    /// Electromechanical delay [s]: the activation at time t is the EMG at t - delay
    /// (40 ms; Cavanagh & Komi 1979, Eur J Appl Physiol 42:159-163, measured 40-55 ms in the
    /// elbow flexors).
    pub delay: f64,
    /// Shape factor A of eq. 3 (the paper's -1).
    pub shape: f64,
    /// Shortest run of samples held exactly flat at the top that counts as saturation [s].
    pub saturation_run: f64,
}

impl Default for Processing {
    fn default() -> Self {
        Processing {
            band_pass: (20.0, 450.0),
            band_pass_order: 4,
            low_pass: 6.0,
            low_pass_order: 4,
            delay: 0.04,
            shape: EmgToActivation::PAPER_SHAPE,
            saturation_run: 0.02,
        }
    }
}

/// Which recording columns are which muscles, and how to process them (a RON file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    /// The recording's sample rate [Hz]; the time column must agree within 1%.
    pub sample_rate: f64,
    pub channels: Vec<ChannelSpec>,
    #[serde(default)]
    pub processing: Processing,
}

impl ChannelMap {
    pub fn from_ron(text: &str) -> Result<ChannelMap, ron::error::SpannedError> {
        ron::from_str(text)
    }
}

/// Why a recording cannot be processed. Every variant names the channel (and time) concerned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EmgError {
    #[error("channel `{column}` (muscle {muscle}) is not in the recording; its columns are: {available}")]
    MissingChannel {
        column: String,
        muscle: String,
        available: String,
    },
    #[error("channel `{column}`: {count} non-finite sample(s) from t = {time:.3} s; remove or interpolate them")]
    NonFinite {
        column: String,
        time: f64,
        count: usize,
    },
    #[error("channel `{column}` is saturated (flat at {level} for {duration:.3} s from t = {time:.3} s); lower the amplifier gain or drop that part")]
    Saturated {
        column: String,
        level: f64,
        time: f64,
        duration: f64,
    },
    #[error("the recording's time column gives {measured:.2} Hz, the channel map says {declared} Hz; fix `sample_rate`")]
    SampleRate { declared: f64, measured: f64 },
    #[error("the time column is not increasing at sample {index} (t = {time} s)")]
    Time { index: usize, time: f64 },
    #[error("the recording has {0} samples; processing needs more than the filters' edge padding")]
    TooShort(usize),
    #[error("channel `{column}` has {samples} samples but the time column {times}")]
    Length {
        column: String,
        samples: usize,
        times: usize,
    },
    #[error("channel `{column}`: {source}")]
    Design { column: String, source: DesignError },
    #[error(transparent)]
    Shape(#[from] InvalidShapeFactor),
    #[error("channel `{column}`: the processed signal is zero everywhere; it cannot be normalised to its maximum")]
    Flat { column: String },
    #[error("channel `{column}`: MVC value {value} must be finite and positive")]
    Mvc { column: String, value: f64 },
    #[error("frame time {time:.3} s (minus the {delay} s delay) is outside the recording ({start:.3}-{end:.3} s)")]
    OutOfRange {
        time: f64,
        delay: f64,
        start: f64,
        end: f64,
    },
}

/// One processed channel at the recording's sample times.
#[derive(Debug, Clone, PartialEq)]
pub struct Processed {
    pub column: String,
    pub muscle: String,
    /// Normalised EMG u in [0, 1].
    pub excitation: Vec<f64>,
    /// Activation a = eq. 3 (u).
    pub activation: Vec<f64>,
    /// Fraction of samples whose normalised value exceeded 1 and was clipped (an MVC below
    /// the trial's effort).
    pub clipped: f64,
}

/// Checks the recording against the map: every channel present, finite, not saturated, and the
/// time column increasing at the declared rate.
pub fn check(rec: &Recording, map: &ChannelMap) -> Result<(), EmgError> {
    if rec.time.len() < 2 {
        return Err(EmgError::TooShort(rec.time.len()));
    }
    for (i, w) in rec.time.windows(2).enumerate() {
        if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
            return Err(EmgError::Time {
                index: i + 1,
                time: w[1],
            });
        }
    }
    let mut dt: Vec<f64> = rec.time.windows(2).map(|w| w[1] - w[0]).collect();
    dt.sort_by(f64::total_cmp);
    let measured = 1.0 / dt[dt.len() / 2];
    if (measured - map.sample_rate).abs() > 0.01 * map.sample_rate {
        return Err(EmgError::SampleRate {
            declared: map.sample_rate,
            measured,
        });
    }
    for c in &map.channels {
        let x = channel(rec, c)?;
        if x.len() != rec.time.len() {
            return Err(EmgError::Length {
                column: c.column.clone(),
                samples: x.len(),
                times: rec.time.len(),
            });
        }
        if let Some(first) = x.iter().position(|v| !v.is_finite()) {
            return Err(EmgError::NonFinite {
                column: c.column.clone(),
                time: rec.time[first],
                count: x.iter().filter(|v| !v.is_finite()).count(),
            });
        }
        let top = match c.rail {
            Some(r) => r,
            None => x.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        };
        let min_run = ((map.processing.saturation_run * map.sample_rate).ceil() as usize).max(3);
        let mut run = 0;
        for (k, v) in x.iter().enumerate() {
            let at_top = if c.rail.is_some() {
                *v >= top
            } else {
                *v == top
            };
            run = if at_top && top > 0.0 { run + 1 } else { 0 };
            if run == min_run {
                let start = k + 1 - run;
                let end = x[start..]
                    .iter()
                    .position(|v| {
                        !(if c.rail.is_some() {
                            *v >= top
                        } else {
                            *v == top
                        })
                    })
                    .map_or(x.len(), |p| start + p);
                return Err(EmgError::Saturated {
                    column: c.column.clone(),
                    level: top,
                    time: rec.time[start],
                    duration: (end - start) as f64 / map.sample_rate,
                });
            }
        }
    }
    Ok(())
}

fn channel<'a>(rec: &'a Recording, c: &ChannelSpec) -> Result<&'a [f64], EmgError> {
    rec.channels
        .iter()
        .find(|(name, _)| name == &c.column)
        .map(|(_, x)| x.as_slice())
        .ok_or_else(|| EmgError::MissingChannel {
            column: c.column.clone(),
            muscle: c.muscle.clone(),
            available: rec
                .channels
                .iter()
                .map(|(n, _)| n.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// Checks, then processes every channel of the map: raw channels are band-passed, rectified
/// and low-passed (all zero-phase), envelopes are taken as they are; then each is normalised
/// (MVC or trial maximum), clipped to [0, 1] and mapped to activation by eq. 3.
pub fn process(rec: &Recording, map: &ChannelMap) -> Result<Vec<Processed>, EmgError> {
    check(rec, map)?;
    let p = &map.processing;
    let eq3 = EmgToActivation::new(p.shape)?;
    let fs = map.sample_rate;
    let mut out = Vec::new();
    for c in &map.channels {
        let x = channel(rec, c)?;
        let envelope = match c.input {
            Input::Envelope => x.to_vec(),
            Input::Raw => envelope(x, fs, p).map_err(|e| match e {
                EmgError::Design { source, .. } => EmgError::Design {
                    column: c.column.clone(),
                    source,
                },
                other => other,
            })?,
        };
        let scale = match c.normalise {
            Normalise::Mvc(v) => {
                if !(v.is_finite() && v > 0.0) {
                    return Err(EmgError::Mvc {
                        column: c.column.clone(),
                        value: v,
                    });
                }
                v
            }
            Normalise::TrialMax => {
                let m = envelope.iter().copied().fold(0.0, f64::max);
                if m <= 0.0 {
                    return Err(EmgError::Flat {
                        column: c.column.clone(),
                    });
                }
                m
            }
        };
        let mut clipped = 0usize;
        let excitation: Vec<f64> = envelope
            .iter()
            .map(|v| {
                let u = v / scale;
                if u > 1.0 {
                    clipped += 1;
                }
                u.clamp(0.0, 1.0)
            })
            .collect();
        let activation = excitation.iter().map(|&u| eq3.activation(u)).collect();
        out.push(Processed {
            column: c.column.clone(),
            muscle: c.muscle.clone(),
            excitation,
            activation,
            clipped: clipped as f64 / x.len().max(1) as f64,
        });
    }
    Ok(out)
}

/// The amplitude envelope of raw sEMG `x` sampled at `fs` Hz: zero-phase band-pass, full-wave
/// rectification, zero-phase low-pass (not normalised; an MVC trial's envelope gives the
/// [`Normalise::Mvc`] value).
pub fn envelope(x: &[f64], fs: f64, p: &Processing) -> Result<Vec<f64>, EmgError> {
    let design = |order, band| {
        butterworth(order, band, fs).map_err(|source| EmgError::Design {
            column: String::new(),
            source,
        })
    };
    let bp = design(
        p.band_pass_order,
        Band::BandPass(p.band_pass.0, p.band_pass.1),
    )?;
    let lp = design(p.low_pass_order, Band::LowPass(p.low_pass))?;
    let too_short = || EmgError::TooShort(x.len());
    let band = bp.filtfilt(x).ok_or_else(too_short)?;
    let rectified: Vec<f64> = band.iter().map(|v| v.abs()).collect();
    lp.filtfilt(&rectified).ok_or_else(too_short)
}

/// `signal` (at the recording's `time`) at each of `frames` minus `delay` [s], by linear
/// interpolation: the activation at frame time t is the EMG at t - delay.
pub fn resample(
    time: &[f64],
    signal: &[f64],
    frames: &[f64],
    delay: f64,
) -> Result<Vec<f64>, EmgError> {
    let (start, end) = (
        time.first().copied().unwrap_or(0.0),
        time.last().copied().unwrap_or(0.0),
    );
    if time.len() != signal.len() || time.is_empty() {
        return Err(EmgError::OutOfRange {
            time: frames.first().copied().unwrap_or(0.0),
            delay,
            start,
            end,
        });
    }
    let mut out = Vec::with_capacity(frames.len());
    let mut k = 0;
    for &t in frames {
        let s = t - delay;
        if !(s >= start && s <= end) {
            return Err(EmgError::OutOfRange {
                time: t,
                delay,
                start,
                end,
            });
        }
        // Frames are usually increasing; restart the search if not.
        if k > 0 && time[k] > s {
            k = 0;
        }
        while k + 1 < time.len() - 1 && time[k + 1] <= s {
            k += 1;
        }
        let (t0, t1) = (time[k], time[(k + 1).min(time.len() - 1)]);
        let w = if t1 > t0 { (s - t0) / (t1 - t0) } else { 0.0 };
        let (y0, y1) = (signal[k], signal[(k + 1).min(time.len() - 1)]);
        out.push(y0 + w * (y1 - y0));
    }
    Ok(out)
}
