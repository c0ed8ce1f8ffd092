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
