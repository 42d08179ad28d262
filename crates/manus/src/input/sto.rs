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
    #[error("the file is empty: a CSV table starts with a header line `time,<column>,...`")]
    Empty,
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
    #[error("line {line}: not UTF-8 text")]
    NotText { line: usize },
    #[error("line {line}: cannot read: {message}")]
    Read { line: usize, message: String },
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
        TableRows::sto(text.as_bytes())?.collect_table()
    }
}

/// The format of a table of numbers over time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    /// OpenSim storage (`.sto`, `.mot`): a header up to `endheader`, then whitespace-separated.
    Sto,
    /// CSV: a header line `time,<column>,...`, then comma-separated rows; angles in degrees
    /// if `in_degrees`.
    Csv { in_degrees: bool },
}

/// The header of a table being read.
#[derive(Debug, Clone, PartialEq)]
pub struct TableHeader {
    pub name: String,
    pub in_degrees: bool,
    /// Column names after `time`.
    pub columns: Vec<String>,
}

/// One row of a table: its line number (1-based), time and values.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    pub line: usize,
    pub time: f64,
    pub values: Vec<f64>,
}

/// A table read one row at a time from any reader, in memory that does not grow with its
/// length ([`StoTable::parse`] collects one).
#[derive(Debug)]
pub struct TableRows<R> {
    reader: R,
    format: TableFormat,
    header: TableHeader,
    line: usize,
    text: String,
}

impl<R: std::io::BufRead> TableRows<R> {
    /// An OpenSim storage table.
    pub fn sto(reader: R) -> Result<TableRows<R>, StoError> {
        TableRows::open(reader, TableFormat::Sto)
    }

    /// Reads the header of a table of `format`.
    pub fn open(reader: R, format: TableFormat) -> Result<TableRows<R>, StoError> {
        let mut t = TableRows {
            reader,
            format,
            header: TableHeader {
                name: String::new(),
                in_degrees: false,
                columns: Vec::new(),
            },
            line: 0,
            text: String::new(),
        };
        match format {
            TableFormat::Sto => {
                let mut first = true;
                loop {
                    if !t.next_line()? {
                        return Err(StoError::NoHeaderEnd);
                    }
                    let line = t.text.trim();
                    if line.eq_ignore_ascii_case("endheader") {
                        break;
                    }
                    if let Some(v) = line.strip_prefix("inDegrees=") {
                        t.header.in_degrees = v.trim().eq_ignore_ascii_case("yes");
                    } else if first {
                        t.header.name = line.to_string();
                    }
                    first = false;
                }
                loop {
                    if !t.next_line()? {
                        return Err(StoError::NoColumns);
                    }
                    if !t.text.trim().is_empty() {
                        break;
                    }
                }
                let mut cols = t.text.split_whitespace().map(str::to_string);
                let time_col = cols.next().ok_or(StoError::NoColumns)?;
                if time_col != "time" {
                    return Err(StoError::NoTime(time_col));
                }
                t.header.columns = cols.collect();
            }
            TableFormat::Csv { in_degrees } => {
                t.header.name = "csv".into();
                t.header.in_degrees = in_degrees;
                loop {
                    if !t.next_line()? {
                        return Err(StoError::Empty);
                    }
                    if !t.text.trim().is_empty() {
                        break;
                    }
                }
                let mut cols = t.text.split(',').map(|c| c.trim().to_string());
                let time_col = cols.next().unwrap_or_default();
                if time_col != "time" {
                    return Err(StoError::NoTime(time_col));
                }
                t.header.columns = cols.collect();
            }
        }
        Ok(t)
    }

    pub fn header(&self) -> &TableHeader {
        &self.header
    }

    /// Reads the next line into `self.text`; false at the end. A line that is not UTF-8 text
    /// is an error naming it.
    fn next_line(&mut self) -> Result<bool, StoError> {
        self.text.clear();
        self.line += 1;
        match self.reader.read_line(&mut self.text) {
            Ok(0) => Ok(false),
            Ok(_) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
                Err(StoError::NotText { line: self.line })
            }
            Err(e) => Err(StoError::Read {
                line: self.line,
                message: e.to_string(),
            }),
        }
    }

    /// The next row, None at the end.
    pub fn next_row(&mut self) -> Option<Result<TableRow, StoError>> {
        loop {
            match self.next_line() {
                Err(e) => return Some(Err(e)),
                Ok(false) => return None,
                Ok(true) if self.text.trim().is_empty() => continue,
                Ok(true) => return Some(self.parse_row()),
            }
        }
    }

    fn parse_row(&self) -> Result<TableRow, StoError> {
        let values: Vec<&str> = match self.format {
            TableFormat::Sto => self.text.split_whitespace().collect(),
            TableFormat::Csv { .. } => self
                .text
                .trim_end_matches(['\n', '\r'])
                .split(',')
                .map(str::trim)
                .collect(),
        };
        let n = self.header.columns.len() + 1;
        if values.len() != n {
            return Err(StoError::RowLength {
                line: self.line,
                found: values.len(),
                expected: n,
            });
        }
        let mut row = TableRow {
            line: self.line,
            time: 0.0,
            values: Vec::with_capacity(n - 1),
        };
        for (k, text) in values.iter().enumerate() {
            let v: f64 = text.parse().map_err(|_| StoError::NotANumber {
                line: self.line,
                column: if k == 0 {
                    "time".into()
                } else {
                    self.header.columns[k - 1].clone()
                },
                text: text.to_string(),
            })?;
            if k == 0 {
                row.time = v;
            } else {
                row.values.push(v);
            }
        }
        Ok(row)
    }

    /// Every remaining row, as a table.
    pub fn collect_table(mut self) -> Result<StoTable, StoError> {
        let (mut time, mut rows) = (Vec::new(), Vec::new());
        while let Some(row) = self.next_row() {
            let row = row?;
            time.push(row.time);
            rows.push(row.values);
        }
        Ok(StoTable {
            name: self.header.name,
            in_degrees: self.header.in_degrees,
            columns: self.header.columns,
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
