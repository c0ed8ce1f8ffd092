//! `charts`: redraws every chart from the data the experiments saved (their
//! CSV tables and `summary.json`), without running anything. Each
//! experiment draws through the same function (`tradeoff::draw_chart`,
//! `crush::draw_chart`, ...), so a redrawn chart equals the one its run
//! wrote.
//!
//! Layout read (any part missing is skipped): `tradeoff/`,
//! `real-car/tradeoff/`, `crush/`, `scaling/`, `bandwidth/`, `stability/`,
//! `real-car/stability/`.

use std::path::Path;

use serde_json::{json, Value};

use crate::output::{self, Table};
use crate::{bandwidth, crush, scaling, stability, tradeoff, LabError};

/// The chart folders, each with the experiment that wrote it.
pub const DIRS: [(&str, &str); 7] = [
    ("tradeoff", "tradeoff"),
    ("real-car/tradeoff", "tradeoff"),
    ("crush", "crush"),
    ("scaling", "scaling"),
    ("bandwidth", "bandwidth"),
    ("stability", "stability"),
    ("real-car/stability", "stability"),
];

fn summary(dir: &Path) -> Value {
    std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

fn car(s: &Value) -> String {
    s["mesh"].as_str().unwrap_or("?").into()
}

/// Redraws the charts of `from/<dir>/` into `out/<dir>/` (`out` may be
/// `from`); returns the SVG files written.
pub fn redraw(from: &Path, out: &Path) -> Result<Value, LabError> {
    let mut written = Vec::new();
    for (dir, experiment) in DIRS {
        let src = from.join(dir);
        let csv = |name: &str| -> Option<std::path::PathBuf> {
            let p = src.join(name);
            p.is_file().then_some(p)
        };
        let dst = out.join(dir);
        let s = summary(&src);
        let files: Vec<String> = match experiment {
            "tradeoff" => {
                let Some(p) = csv("tradeoff.csv") else {
                    continue;
                };
                output::ensure_dir(&dst)?;
                let rows = tradeoff::chart_rows(&Table::read(&p)?)?;
                tradeoff::draw_chart(&dst, &tradeoff::ChartInfo::from_summary(&s), &rows)?;
                vec!["tradeoff.svg".into()]
            }
            "crush" => {
                let Some(p) = csv("crush.csv") else { continue };
                output::ensure_dir(&dst)?;
                crush::draw_chart(&dst, &crush::chart_curves(&Table::read(&p)?, &s)?)?;
                let mut files = vec!["crush.svg".into()];
                if let Some(lod) = csv("crush_lod.csv") {
                    let rows = crush::lod_rows(&Table::read(&lod)?)?;
                    crush::draw_lod_chart(&dst, &rows, &crush::relabeled_of(&s))?;
                    files.push("crush_lod.svg".into());
                }
                files
            }
            "scaling" => {
                let (Some(w), Some(k)) = (csv("scaling_world.csv"), csv("scaling_skin.csv")) else {
                    continue;
                };
                output::ensure_dir(&dst)?;
                scaling::draw_charts(
                    &dst,
                    &car(&s),
                    &scaling::world_rows(&Table::read(&w)?)?,
                    &scaling::skin_points(&Table::read(&k)?)?,
                )?;
                vec!["scaling_world.svg".into(), "scaling_skin.svg".into()]
            }
            "bandwidth" => {
                let Some(p) = csv("bandwidth.csv") else {
                    continue;
                };
                output::ensure_dir(&dst)?;
                let rows = bandwidth::chart_rows(&Table::read(&p)?)?;
                bandwidth::draw_chart(&dst, &car(&s), &rows)?;
                vec!["bandwidth.svg".into()]
            }
            _ => {
                let Some(p) = csv("stability.csv") else {
                    continue;
                };
                output::ensure_dir(&dst)?;
                let cells = stability::chart_cells(&Table::read(&p)?)?;
                stability::draw_charts(&dst, &car(&s), &cells)?;
                let mut methods: Vec<String> = Vec::new();
                for c in &cells {
                    if !methods.contains(&c.method) {
                        methods.push(c.method.clone());
                    }
                }
                methods
                    .iter()
                    .map(|m| format!("stability_{m}.svg"))
                    .collect()
            }
        };
        written.extend(files.iter().map(|f| dst.join(f).display().to_string()));
    }
    if written.is_empty() {
        return Err(LabError::Empty(format!(
            "{}: no experiment data to chart",
            from.display()
        )));
    }
    Ok(json!({ "charts": written }))
}
