//! OpenSim storage files (`.sto`, `.mot`): a short header ending in `endheader`, then a
//! tab-separated table whose first column is `time`. Written so that OpenSim and pandas
//! (`pd.read_csv(f, sep="\t", skiprows=<header lines>)`) read them.

use std::fmt::Write;

/// A table of columns over time, as stored in an `.sto`/`.mot` file.
#[derive(Debug, Clone, PartialEq)]
pub struct StoTable {
    /// The first header line (OpenSim uses it as the table's name).
    pub name: String,
    /// Whether angles are in degrees (`inDegrees=yes`).
    pub in_degrees: bool,
    /// Column names after `time`.
    pub columns: Vec<String>,
    pub time: Vec<f64>,
    /// rows[frame][column]
    pub rows: Vec<Vec<f64>>,
}

/// A storage file that cannot be read, with where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StoError {
    #[error("no `endheader` line: not an OpenSim storage file")]
    NoHeaderEnd,
    #[error("no column header line after `endheader`")]
    NoColumns,
    #[error("the first column is `{0}`; it must be `time`")]
    NoTime(String),
    #[error("line {line}: {found} values, expected {expected} (one per column)")]
    RowLength {
        line: usize,
        found: usize,
        expected: usize,
    },
    #[error("line {line}, column `{column}`: `{text}` is not a number")]
    NotANumber {
        line: usize,
        column: String,
        text: String,
    },
}

impl StoTable {
    /// Formats the table; numbers with 9 significant decimals, NaN never written (callers
    /// check their data first).
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "{}", self.name);
        let _ = writeln!(out, "version=1");
        let _ = writeln!(out, "nRows={}", self.time.len());
        let _ = writeln!(out, "nColumns={}", self.columns.len() + 1);
        let _ = writeln!(
            out,
            "inDegrees={}",
            if self.in_degrees { "yes" } else { "no" }
        );
        let _ = writeln!(out, "endheader");
        let _ = writeln!(out, "time\t{}", self.columns.join("\t"));
        for (t, row) in self.time.iter().zip(&self.rows) {
            let _ = write!(out, "{t:.6}");
            for v in row {
                let _ = write!(out, "\t{v:.9}");
            }
            out.push('\n');
        }
        out
    }

    /// Parses `.sto`/`.mot` text. `inDegrees` defaults to no when the header does not say.
    pub fn parse(text: &str) -> Result<StoTable, StoError> {
        let mut lines = text.lines().enumerate();
        let mut name = String::new();
        let mut in_degrees = false;
        let mut first = true;
        loop {
            let Some((_, line)) = lines.next() else {
                return Err(StoError::NoHeaderEnd);
            };
            let line = line.trim();
            if line.eq_ignore_ascii_case("endheader") {
                break;
            }
            if let Some(v) = line.strip_prefix("inDegrees=") {
                in_degrees = v.trim().eq_ignore_ascii_case("yes");
            } else if first {
                name = line.to_string();
            }
            first = false;
        }
        let (_, header) = lines
            .find(|(_, l)| !l.trim().is_empty())
            .ok_or(StoError::NoColumns)?;
        let mut cols = header.split_whitespace().map(str::to_string);
        let time_col = cols.next().ok_or(StoError::NoColumns)?;
        if time_col != "time" {
            return Err(StoError::NoTime(time_col));
        }
        let columns: Vec<String> = cols.collect();
        let (mut time, mut rows) = (Vec::new(), Vec::new());
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let values: Vec<&str> = line.split_whitespace().collect();
            if values.len() != columns.len() + 1 {
                return Err(StoError::RowLength {
                    line: i + 1,
                    found: values.len(),
                    expected: columns.len() + 1,
                });
            }
            let mut row = Vec::with_capacity(columns.len());
            for (k, text) in values.iter().enumerate() {
                let v: f64 = text.parse().map_err(|_| StoError::NotANumber {
                    line: i + 1,
                    column: if k == 0 {
                        "time".into()
                    } else {
                        columns[k - 1].clone()
                    },
                    text: text.to_string(),
                })?;
                if k == 0 {
                    time.push(v);
                } else {
                    row.push(v);
                }
            }
            rows.push(row);
        }
        Ok(StoTable {
            name,
            in_degrees,
            columns,
            time,
            rows,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_reports_bad_lines() {
        let table = StoTable {
            name: "torques".into(),
            in_degrees: false,
            columns: vec!["a".into(), "b".into()],
            time: vec![0.0, 0.01],
            rows: vec![vec![1.5, -2.0], vec![0.25, 1e-3]],
        };
        let text = table.to_text();
        assert!(text.contains("endheader\ntime\ta\tb\n"));
        assert_eq!(StoTable::parse(&text).unwrap(), table);
        let bad = text.replace("0.250000000", "x");
        assert!(matches!(
            StoTable::parse(&bad),
            Err(StoError::NotANumber { line: 9, .. })
        ));
        assert_eq!(StoTable::parse("time\ta\n"), Err(StoError::NoHeaderEnd));
    }
}
