//! Writing an experiment's files: CSV tables and the JSON summary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::LabError;

/// Creates the output folder.
pub fn ensure_dir(dir: &Path) -> Result<(), LabError> {
    std::fs::create_dir_all(dir).map_err(LabError::io(dir))
}

/// A CSV table built in memory and written at once.
#[derive(Debug)]
pub struct Csv {
    text: String,
}

impl Csv {
    /// A table with this header.
    pub fn new(header: &[&str]) -> Self {
        Self {
            text: header.join(",") + "\n",
        }
    }

    /// Appends one row (fields are written as given; commas and quotes are
    /// quoted).
    pub fn row(&mut self, fields: &[String]) {
        for (i, f) in fields.iter().enumerate() {
            if i > 0 {
                self.text.push(',');
            }
            if f.contains([',', '"', '\n']) {
                let _ = write!(self.text, "\"{}\"", f.replace('"', "\"\""));
            } else {
                self.text.push_str(f);
            }
        }
        self.text.push('\n');
    }

    /// Writes the table to `dir/name`.
    pub fn write(&self, dir: &Path, name: &str) -> Result<PathBuf, LabError> {
        let path = dir.join(name);
        std::fs::write(&path, &self.text).map_err(LabError::io(&path))?;
        Ok(path)
    }
}

/// Writes `summary.json` into `dir` (pretty) and returns the value.
pub fn write_summary(dir: &Path, summary: &serde_json::Value) -> Result<(), LabError> {
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|source| LabError::Json {
        path: path.clone(),
        source,
    })?;
    std::fs::write(&path, text + "\n").map_err(LabError::io(&path))
}

/// Formats a float for CSV.
pub fn f(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.6}")
    } else {
        format!("{x}")
    }
}

/// Rounds to `digits` decimals for the JSON summary (non-finite becomes null).
pub fn round(x: f64, digits: i32) -> serde_json::Value {
    if !x.is_finite() {
        return serde_json::Value::Null;
    }
    let m = 10f64.powi(digits);
    serde_json::json!((x * m).round() / m)
}

/// A CSV table read back from a file the lab wrote ([`Csv`]): fields by
/// column name, so files written before a column was added still read.
#[derive(Clone, Debug)]
pub struct Table {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// Reads `path` (first line the header; quoted fields as [`Csv`] writes them).
    pub fn read(path: &Path) -> Result<Self, LabError> {
        let text = std::fs::read_to_string(path).map_err(LabError::io(path))?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header = lines.next().map(split_csv).unwrap_or_default();
        Ok(Self {
            path: path.to_path_buf(),
            header,
            rows: lines.map(split_csv).collect(),
        })
    }

    /// Row count.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    fn column(&self, name: &str) -> Result<usize, LabError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| LabError::Frame {
                path: self.path.clone(),
                reason: format!("no column {name}"),
            })
    }

    /// Field `name` of row `row` as text.
    pub fn text(&self, row: usize, name: &str) -> Result<&str, LabError> {
        let c = self.column(name)?;
        self.rows
            .get(row)
            .and_then(|r| r.get(c))
            .map(String::as_str)
            .ok_or_else(|| LabError::Frame {
                path: self.path.clone(),
                reason: format!("row {} has no {name}", row + 1),
            })
    }

    /// Field `name` of row `row` as a number (`inf`, `NaN` as Rust writes them).
    pub fn num(&self, row: usize, name: &str) -> Result<f64, LabError> {
        let t = self.text(row, name)?;
        t.parse().map_err(|_| LabError::Frame {
            path: self.path.clone(),
            reason: format!("row {}: {name} = {t:?} is not a number", row + 1),
        })
    }

    /// Field `name` of row `row` as a flag (`true`/`false`).
    pub fn flag(&self, row: usize, name: &str) -> Result<bool, LabError> {
        Ok(self.text(row, name)? == "true")
    }
}

fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut field)),
            (c, _) => field.push(c),
        }
    }
    out.push(field);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let mut c = Csv::new(&["car", "x"]);
        c.row(&["a, \"b\"".into(), f(1.5)]);
        c.row(&["plain".into(), "inf".into()]);
        let p = c
            .write(dir.path(), "t.csv")
            .unwrap_or_else(|e| panic!("{e}"));
        let t = Table::read(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(t.len(), 2);
        assert_eq!(t.text(0, "car").ok(), Some("a, \"b\""));
        assert_eq!(t.num(0, "x").ok(), Some(1.5));
        assert_eq!(t.num(1, "x").ok(), Some(f64::INFINITY));
        assert!(t.num(0, "y").is_err());
    }
}
