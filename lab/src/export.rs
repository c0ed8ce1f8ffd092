//! Experiment `export`: every car as glTF binary, before and after a
//! head-on wall crash, with the displacement heat map of
//! `crumple_shared::export` (blue at rest through green and yellow to red
//! at the top of the range).
//!
//! Per car (the embedded default car and every cached Trigger Rally car, or
//! the one `--car`/`--mesh` names; `--quick`: the default car and the Cordo
//! WRC), at its own mass and default level of detail, the default solver:
//! `OUT/<car>-rest.glb` (all blue) and `OUT/<car>-crashed.glb` (the mesh
//! skinned from the quantised damage, alpha 4, k = 8, with the control
//! points as a second node), and one row of `export.csv` and the summary:
//! vertices, residual crush, largest vertex displacement, the scale's top,
//! bytes written. The top of the scale is each car's own largest
//! displacement, or `--heat-max-m` for all of them (to compare cars).

use crumple_shared::asset::Overrides;
use crumple_shared::export::{
    file_stem, write_glb, ControlPoints, DeformedMesh, GlbOptions, HeatRange,
};
use crumple_shared::scenario::{run_crash, CrashConfig};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use serde_json::{json, Value};

use crate::fleet::{self, FleetCar};
use crate::output::{self, f, round, Csv};
use crate::{car, progress, LabError, RunOptions};

/// What the export runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExportOptions {
    /// Impact speed, km/h.
    pub speed_kmh: f32,
    /// The scale's top for every car, m (`None`: each car's largest).
    pub heat_max_m: Option<f32>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            speed_kmh: 50.0,
            heat_max_m: None,
        }
    }
}

/// Runs the export; returns the summary.
pub fn run(opts: &RunOptions, export: &ExportOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let cars = if opts.quick && opts.mesh.is_none() {
        vec![
            fleet::load(None, &Overrides::default())?,
            fleet::load(Some(&car::reference_car_path()?), &Overrides::default())?,
        ]
    } else {
        fleet::fleet(opts)?
    };
    let heat = export
        .heat_max_m
        .map_or(HeatRange::Largest, HeatRange::Fixed);
    let mut csv = Csv::new(&[
        "car",
        "vertices",
        "control_points",
        "speed_kmh",
        "residual_crush_m",
        "largest_displacement_m",
        "heat_top_m",
        "crashed_bytes",
    ]);
    let mut rows = Vec::new();
    let bar = progress::bar(cars.len() as u64, "export");
    for c in &cars {
        let row = export_car(c, opts, export, heat)?;
        csv.row(&[
            row["car"].as_str().unwrap_or_default().to_owned(),
            row["vertices"].to_string(),
            row["control_points"].to_string(),
            f(f64::from(export.speed_kmh)),
            row["residual_crush_m"].to_string(),
            row["largest_displacement_m"].to_string(),
            row["heat_top_m"].to_string(),
            row["crashed_bytes"].to_string(),
        ]);
        rows.push(row);
        bar.inc(1);
    }
    bar.finish_and_clear();
    csv.write(&opts.out, "export.csv")?;
    Ok(json!({
        "experiment": "export",
        "mesh": cars.first().map(|c| c.car.name.clone()),
        "speed_kmh": export.speed_kmh,
        "heat_scale": "blue (0) - green (1/3) - yellow (2/3) - red (1): crumple_shared::export::heat_color",
        "heat_max_m": export.heat_max_m,
        "cars": rows,
    }))
}

fn export_car(
    c: &FleetCar,
    opts: &RunOptions,
    export: &ExportOptions,
    heat: HeatRange,
) -> Result<Value, LabError> {
    let asset = &c.car.asset;
    let mesh = &asset.mesh;
    let cfg = CrashConfig {
        speed_kmh: export.speed_kmh,
        control_points: asset.control_points,
        mass_kg: c.mass_kg,
        ..CrashConfig::default()
    };
    let report = run_crash(mesh, &cfg)?;
    let weights =
        SkinWeights::compute(&report.rest_points, &mesh.positions, &SkinParams::default())?;
    let mut skinner = Skinner::new(mesh, weights)?;
    skinner.rebuild_full(&report.damage)?;
    let glb_opts = GlbOptions {
        name: asset.name.clone(),
        heat,
    };
    let points = ControlPoints::from_damage(&report.rest_points, &report.damage)?;
    let crashed = write_glb(
        &DeformedMesh::skinned(mesh, &skinner)?,
        Some(&points),
        &glb_opts,
    )?;
    let rest = write_glb(&DeformedMesh::at_rest(mesh), None, &glb_opts)?;
    let stem = file_stem(&asset.name);
    for (suffix, glb) in [("crashed", &crashed), ("rest", &rest)] {
        let path = opts.out.join(format!("{stem}-{suffix}.glb"));
        std::fs::write(&path, &glb.bytes).map_err(LabError::io(&path))?;
    }
    Ok(json!({
        "car": asset.name,
        "files": [format!("{stem}-rest.glb"), format!("{stem}-crashed.glb")],
        "vertices": crashed.vertices,
        "triangles": crashed.triangles,
        "control_points": crashed.control_points,
        "residual_crush_m": round(f64::from(report.residual_crush_m), 4),
        "largest_displacement_m": round(f64::from(crashed.largest_displacement_m), 4),
        "heat_top_m": round(f64::from(crashed.heat_top_m), 4),
        "crashed_bytes": crashed.bytes.len(),
        "rest_bytes": rest.bytes.len(),
    }))
}
