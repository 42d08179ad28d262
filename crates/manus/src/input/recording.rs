//! EMG recordings from files: CSV (a header row, a time column, one column per channel) and
//! OpenSim `.sto`, into a [`Recording`] for `manus_emg::process`, with the gesture labels of a
//! labelled recording. The processing itself is `manus::emg` (the manus-emg crate).

use std::path::Path;

use crate::common_error::{io_kind, read_text, CommonError, ErrorKind};
use crate::emg::process::{self, ChannelMap, Recording};
use crate::input::sto::StoTable;

/// A recording and, when the file has a `label` column, one class label per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct EmgFile {
    pub recording: Recording,
    pub labels: Option<Vec<i64>>,
}

/// Names the time column may have, in CSV files (seconds).
pub const TIME_COLUMNS: [&str; 4] = ["time", "t", "t_s", "time_s"];

/// A recording that cannot be read (the file) or used (its content).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file cannot be read (a read that fails on bytes that are not UTF-8 is `Invalid`).
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    /// The content is not a recording manus reads, and why.
    #[error("{reason}")]
    Invalid { reason: String },
    /// A processing setting that cannot be used (the rate asked for).
    #[error(transparent)]
    Common(#[from] CommonError),
    /// The signal processing failed (a filter the sample rate cannot carry, a column missing).
    #[error(transparent)]
    Emg(#[from] crate::emg::process::EmgError),
}

impl RecordingError {
    /// Whether this is the input's fault or the machine's (a file that cannot be read).
    pub fn kind(&self) -> ErrorKind {
        match self {
            RecordingError::Io { source, .. } => io_kind(source),
            RecordingError::Common(e) => e.kind(),
            _ => ErrorKind::Input,
        }
    }
}

/// Reads a `.csv` or `.sto`/`.mot` recording.
pub fn read(path: &Path) -> Result<EmgFile, RecordingError> {
    let text = std::fs::read_to_string(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::InvalidData {
            // Bytes that are not UTF-8: the file's content is at fault, not the machine.
            RecordingError::Invalid {
                reason: format!("{}: not UTF-8 text: {source}", path.display()),
            }
        } else {
            RecordingError::Io {
                path: path.to_path_buf(),
                source,
            }
        }
    })?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let parsed = match ext.as_str() {
        "csv" => parse_csv(&text),
        "sto" | "mot" => StoTable::parse(&text)
            .map_err(|e| e.to_string())
            .map(from_sto),
        other => Err(format!(
            "`.{other}` is not a recording format manus reads; use .csv or .sto"
        )),
    };
    parsed.map_err(|e| RecordingError::Invalid {
        reason: format!("{}: {e}", path.display()),
    })
}

fn from_sto(t: StoTable) -> EmgFile {
    let mut channels: Vec<(String, Vec<f64>)> =
        t.columns.iter().map(|c| (c.clone(), Vec::new())).collect();
    for row in &t.rows {
        for (c, v) in channels.iter_mut().zip(row) {
            c.1.push(*v);
        }
    }
    let (labels, channels) = split_labels(channels);
    EmgFile {
        recording: Recording {
            time: t.time,
            channels,
        },
        labels,
    }
}

/// Named channels of samples.
type Channels = Vec<(String, Vec<f64>)>;

/// Takes an integer-valued `label` column out of the channels.
fn split_labels(channels: Channels) -> (Option<Vec<i64>>, Channels) {
    let mut labels = None;
    let mut rest = Vec::new();
    for (name, values) in channels {
        if name == "label" && values.iter().all(|v| v.fract() == 0.0) {
            labels = Some(values.iter().map(|v| *v as i64).collect());
        } else {
            rest.push((name, values));
        }
    }
    (labels, rest)
}

/// Parses CSV text: the first line names the columns, one of which is the time in seconds
/// ([`TIME_COLUMNS`]); every cell is a number (an empty cell or `NaN` is read as NaN, which the
/// recording checks then report by channel and time).
fn parse_csv(text: &str) -> Result<EmgFile, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or("the file is empty")?;
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
    let time_col = names
        .iter()
        .position(|n| TIME_COLUMNS.contains(&n.to_ascii_lowercase().as_str()))
        .ok_or_else(|| {
            format!(
                "no time column: name one of {} (seconds); the columns are {}",
                TIME_COLUMNS.join(", "),
                names.join(", ")
            )
        })?;
    let mut time = Vec::new();
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != names.len() {
            return Err(format!(
                "line {}: {} values, expected {} (one per column)",
                i + 1,
                cells.len(),
                names.len()
            ));
        }
        for (k, cell) in cells.iter().enumerate() {
            let cell = cell.trim();
            let v = if cell.is_empty() {
                f64::NAN
            } else {
                cell.parse::<f64>().map_err(|_| {
                    format!(
                        "line {}, column `{}`: `{cell}` is not a number",
                        i + 1,
                        names[k]
                    )
                })?
            };
            if k == time_col {
                time.push(v);
            } else {
                columns[k].push(v);
            }
        }
    }
    let channels: Vec<(String, Vec<f64>)> = names
        .into_iter()
        .zip(columns)
        .enumerate()
        .filter(|(k, _)| *k != time_col)
        .map(|(_, c)| c)
        .collect();
    let (labels, channels) = split_labels(channels);
    Ok(EmgFile {
        recording: Recording { time, channels },
        labels,
    })
}

/// Reads a RON channel map (`manus_emg::process::ChannelMap`: which column is which muscle, how
/// to normalise and process it).
pub fn read_channel_map(path: &Path) -> Result<ChannelMap, CommonError> {
    ChannelMap::from_ron(&read_text(path)?).map_err(|e| CommonError::invalid_file(path, e))
}

/// Activations from a recording, as `manus emg process` writes them.
#[derive(Debug, Clone, PartialEq)]
pub struct EmgActivations {
    /// One column per mapped muscle, at the asked rate over the recording's span shifted by the
    /// processing delay (the activation at t is the EMG at t - delay).
    pub table: StoTable,
    /// Per channel (its column name), the share of samples above the MVC value, clipped to 1.
    pub clipped: Vec<(String, f64)>,
}

/// Processes `file` with `map` (filters, normalisation, eq. 3) and resamples the activations at
/// `rate` [Hz]; `name` titles the table.
pub fn activations(
    file: &EmgFile,
    map: &ChannelMap,
    rate: f64,
    name: &str,
) -> Result<EmgActivations, RecordingError> {
    if !(rate.is_finite() && rate > 0.0) {
        return Err(CommonError::invalid_value(
            "--rate",
            format!("{rate} is not a positive frequency"),
        )
        .into());
    }
    let processed = process::process(&file.recording, map)?;
    let time = &file.recording.time;
    let delay = map.processing.delay;
    let (start, end) = match (time.first(), time.last()) {
        (Some(a), Some(b)) => (a + delay, b + delay),
        _ => {
            let reason = "the recording has no samples".to_string();
            return Err(RecordingError::Invalid { reason });
        }
    };
    let n = ((end - start) * rate).floor() as usize + 1;
    let frames: Vec<f64> = (0..n)
        .map(|k| start + k as f64 / rate)
        .filter(|t| *t <= end)
        .collect();
    let mut columns = Vec::new();
    let mut series = Vec::new();
    let mut clipped = Vec::new();
    for p in &processed {
        columns.push(p.muscle.clone());
        series.push(process::resample(time, &p.activation, &frames, delay)?);
        if p.clipped > 0.0 {
            clipped.push((p.column.clone(), p.clipped));
        }
    }
    let table = StoTable {
        name: name.to_string(),
        in_degrees: false,
        columns,
        rows: (0..frames.len())
            .map(|k| series.iter().map(|s| s[k]).collect())
            .collect(),
        time: frames,
    };
    Ok(EmgActivations { table, clipped })
}
