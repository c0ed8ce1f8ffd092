//! Experiment `crush`: residual crush against impact speed (full-width rigid
//! wall, 1270 kg car, N = 60, XPBD, 4 substeps), with Campbell's (1974)
//! linear fit `V = b0 + b1 C` over the speeds whose residual crush exceeds
//! 1 mm, for the default materials and the lab's recommended ones. The full
//! run also searches a grid of material constants and lists every candidate
//! with the targets (b0 5-10 km/h, crush at 56 km/h 0.4-0.7 m, R² >= 0.95) and
//! the core's crash tests (5 km/h leaves no permanent displacement > 1 mm;
//! crush strictly increasing over 10..100 km/h; front >= 10x rear at
//! 50 km/h).

use crumple_shared::mesh::RenderMesh;
use crumple_shared::scenario::{run_crash, CrashConfig, CrashReport};
use crumple_shared::solver::{Material, MaterialTable};
use serde_json::{json, Value};

use crate::chart::{self, Axes, Series};
use crate::fit::{self, LineFit};
use crate::output::{self, f, round, Csv};
use crate::{car, progress, LabError, RunOptions};

/// Crush below this (m) counts as none for the fit.
pub const CRUSH_EPS_M: f32 = 0.001;

/// The material constants the lab recommends: the core's defaults
/// (`MaterialTable::default()`), which were calibrated with this experiment
/// (strain hardening makes the crush force grow with crush, so the speed-crush
/// line is straight). The search below scans the neighbourhood of the
/// defaults to show how sensitive the targets are to each constant.
pub fn recommended() -> MaterialTable {
    MaterialTable::default()
}

/// Crush figures of one material table.
#[derive(Clone, Debug)]
pub struct Curve {
    /// `(speed km/h, report)`.
    pub runs: Vec<(f32, CrashReport)>,
    /// The fit `V = b0 + b1 C` (km/h, km/h per m).
    pub fit: Option<LineFit>,
}

impl Curve {
    /// Residual crush at a speed of the sweep.
    pub fn crush_at(&self, kmh: f32) -> Option<f32> {
        self.runs
            .iter()
            .find(|(v, _)| *v == kmh)
            .map(|(_, r)| r.residual_crush_m)
    }

    /// Largest permanent point displacement at a speed, m.
    pub fn max_disp_at(&self, kmh: f32) -> Option<f32> {
        self.runs.iter().find(|(v, _)| *v == kmh).map(|(_, r)| {
            r.damage
                .iter()
                .map(|q| q.to_metres().length())
                .fold(0.0, f32::max)
        })
    }

    /// Whether crush strictly increases over 10, 20, ..., 100 km/h (the
    /// speeds of the sweep that are multiples of 10).
    pub fn monotonic(&self) -> bool {
        let c: Vec<f32> = self
            .runs
            .iter()
            .filter(|(v, _)| *v >= 10.0 && (*v % 10.0) == 0.0)
            .map(|(_, r)| r.residual_crush_m)
            .collect();
        c.windows(2).all(|w| w[1] > w[0])
    }

    /// Front over rear displacement at 50 km/h.
    pub fn front_rear_50(&self) -> Option<f32> {
        self.runs
            .iter()
            .find(|(v, _)| *v == 50.0)
            .map(|(_, r)| r.front_displacement_m / r.rear_displacement_m.max(1e-6))
    }

    /// Whether every target and core test holds.
    pub fn meets_targets(&self) -> bool {
        let fit_ok = self
            .fit
            .is_some_and(|l| (5.0..=10.0).contains(&l.b0) && l.r2 >= 0.95);
        let c56 = self
            .crush_at(56.0)
            .is_some_and(|c| (0.4..=0.7).contains(&c));
        fit_ok && c56 && self.passes_core_tests()
    }

    /// Whether the core's crash tests (shared/tests/crash.rs) would pass.
    pub fn passes_core_tests(&self) -> bool {
        self.max_disp_at(5.0).is_some_and(|d| d <= 0.001)
            && self.monotonic()
            && self.front_rear_50().is_some_and(|r| r >= 10.0)
    }

    fn summary(&self) -> Value {
        json!({
            "b0_kmh": self.fit.map(|l| round(l.b0, 2)),
            "b1_kmh_per_m": self.fit.map(|l| round(l.b1, 2)),
            "r2": self.fit.map(|l| round(l.r2, 4)),
            "crush_at_56_kmh_m": self.crush_at(56.0).map(|c| round(f64::from(c), 4)),
            "max_disp_at_5_kmh_m": self.max_disp_at(5.0).map(|c| round(f64::from(c), 5)),
            "monotonic_10_to_100": self.monotonic(),
            "front_over_rear_50_kmh": self.front_rear_50().map(|c| round(f64::from(c), 1)),
            "meets_targets": self.meets_targets(),
            "passes_core_tests": self.passes_core_tests(),
        })
    }
}

/// Runs the wall crash at every speed with a material table.
pub fn curve(mesh: &RenderMesh, table: &MaterialTable, speeds: &[f32]) -> Result<Curve, LabError> {
    let mut runs = Vec::with_capacity(speeds.len());
    for &v in speeds {
        let cfg = CrashConfig {
            speed_kmh: v,
            materials: table.clone(),
            ..CrashConfig::default()
        };
        runs.push((v, run_crash(mesh, &cfg)?));
    }
    let pts: Vec<(f64, f64)> = runs
        .iter()
        .filter(|(_, r)| r.residual_crush_m > CRUSH_EPS_M)
        .map(|(v, r)| (f64::from(r.residual_crush_m), f64::from(*v)))
        .collect();
    Ok(Curve {
        fit: fit::line(&pts),
        runs,
    })
}

fn speeds() -> Vec<f32> {
    let mut s: Vec<f32> = (1..=20).map(|i| i as f32 * 5.0).collect();
    s.push(56.0);
    s.sort_by(f32::total_cmp);
    s
}

/// A candidate of the material search.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    modulus_scale: f32,
    hardening: f32,
    yield_strain: f32,
    bumper_yield_strain: f32,
}

impl Candidate {
    fn table(&self) -> MaterialTable {
        MaterialTable(vec![
            Material {
                specific_modulus: Material::STEEL.specific_modulus * self.modulus_scale,
                yield_strain: self.yield_strain,
                hardening: self.hardening,
                ..Material::STEEL
            },
            Material {
                specific_modulus: Material::PLASTIC_BUMPER.specific_modulus * self.modulus_scale,
                yield_strain: self.bumper_yield_strain,
                hardening: self.hardening,
                ..Material::PLASTIC_BUMPER
            },
        ])
    }
}

fn search_grid() -> Vec<Candidate> {
    let mut out = Vec::new();
    for &modulus_scale in &[0.7f32, 1.0, 1.4] {
        for &hardening in &[0.1f32, 0.2, 0.3] {
            for &yield_strain in &[0.08f32, 0.1, 0.12] {
                for &bumper_yield_strain in &[0.15f32, 0.25] {
                    out.push(Candidate {
                        modulus_scale,
                        hardening,
                        yield_strain,
                        bumper_yield_strain,
                    });
                }
            }
        }
    }
    out
}

fn table_json(t: &MaterialTable) -> Value {
    let m = |m: &Material| {
        json!({
            "specific_modulus_m2_s2": m.specific_modulus,
            "lame_ratio": m.lame_ratio,
            "yield_strain": m.yield_strain,
            "break_strain": if m.break_strain.is_finite() { json!(m.break_strain) } else { json!("inf") },
            "hardening": m.hardening,
        })
    };
    json!({
        "steel": m(t.get(MaterialTable::STEEL)),
        "bumper": m(t.get(MaterialTable::BUMPER)),
    })
}

/// Runs the experiment and returns its summary.
pub fn run(opts: &RunOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let car = car::load_run(opts)?;
    let speeds = speeds();
    let grid = if opts.quick {
        Vec::new()
    } else {
        search_grid()
    };
    let pb = progress::bar(2 + grid.len() as u64, "crush");
    let default = curve(&car.mesh, &MaterialTable::default(), &speeds)?;
    pb.inc(1);
    let rec_table = recommended();
    let rec = curve(&car.mesh, &rec_table, &speeds)?;
    pb.inc(1);

    let mut table = Csv::new(&[
        "materials",
        "speed_kmh",
        "residual_crush_m",
        "front_displacement_m",
        "rear_displacement_m",
        "peak_decel_g",
        "max_point_displacement_m",
    ]);
    for (name, c) in [("default", &default), ("recommended", &rec)] {
        for (v, r) in &c.runs {
            table.row(&[
                name.into(),
                v.to_string(),
                f(f64::from(r.residual_crush_m)),
                f(f64::from(r.front_displacement_m)),
                f(f64::from(r.rear_displacement_m)),
                f(f64::from(r.peak_decel_g)),
                f(f64::from(c.max_disp_at(*v).unwrap_or(f32::NAN))),
            ]);
        }
    }
    table.write(&opts.out, "crush.csv")?;

    let mut search = Csv::new(&[
        "steel_specific_modulus",
        "hardening",
        "steel_yield_strain",
        "bumper_specific_modulus",
        "bumper_yield_strain",
        "b0_kmh",
        "b1_kmh_per_m",
        "r2",
        "crush_56_m",
        "max_disp_5_kmh_m",
        "monotonic",
        "front_over_rear_50",
        "meets_targets",
    ]);
    let mut passing = 0usize;
    for cand in &grid {
        let t = cand.table();
        let c = curve(&car.mesh, &t, &speeds)?;
        passing += usize::from(c.meets_targets());
        let l = c.fit;
        search.row(&[
            f(f64::from(t.get(MaterialTable::STEEL).specific_modulus)),
            f(f64::from(cand.hardening)),
            f(f64::from(cand.yield_strain)),
            f(f64::from(t.get(MaterialTable::BUMPER).specific_modulus)),
            f(f64::from(cand.bumper_yield_strain)),
            f(l.map_or(f64::NAN, |l| l.b0)),
            f(l.map_or(f64::NAN, |l| l.b1)),
            f(l.map_or(f64::NAN, |l| l.r2)),
            f(f64::from(c.crush_at(56.0).unwrap_or(f32::NAN))),
            f(f64::from(c.max_disp_at(5.0).unwrap_or(f32::NAN))),
            c.monotonic().to_string(),
            f(f64::from(c.front_rear_50().unwrap_or(f32::NAN))),
            c.meets_targets().to_string(),
        ]);
        pb.inc(1);
    }
    pb.finish_and_clear();
    if !grid.is_empty() {
        search.write(&opts.out, "crush_search.csv")?;
    }

    // Chart: crush against speed with each fit (speed on y, as Campbell).
    let mut series = Vec::new();
    for (name, c) in [("default", &default), ("recommended", &rec)] {
        series.push(Series {
            label: format!("{name} materials"),
            points: c
                .runs
                .iter()
                .map(|(v, r)| (f64::from(r.residual_crush_m), f64::from(*v)))
                .collect(),
            line: false,
        });
        if let Some(l) = c.fit {
            let cmax = c
                .runs
                .iter()
                .map(|(_, r)| f64::from(r.residual_crush_m))
                .fold(0.0, f64::max);
            series.push(Series {
                label: format!("{name}: V = {:.1} + {:.1} C (R² {:.3})", l.b0, l.b1, l.r2),
                points: vec![(0.0, l.b0), (cmax, l.b0 + l.b1 * cmax)],
                line: true,
            });
        }
    }
    chart::xy(
        &opts.out.join("crush.svg"),
        &Axes {
            title: format!(
                "Residual crush vs impact speed, rigid wall ({}, 1270 kg)",
                car.name
            ),
            x_label: "residual crush C, m".into(),
            y_label: "impact speed V, km/h".into(),
            log_x: false,
            log_y: false,
        },
        &series,
    )?;

    let rec_summary = rec.summary();
    let mut out = json!({
        "experiment": "crush",
        "mesh": car.name,
        "quick": opts.quick,
        "speeds_kmh": speeds,
        "crush_m": rec.runs.iter().map(|(_, r)| round(f64::from(r.residual_crush_m), 4)).collect::<Vec<_>>(),
        "default_materials": default.summary(),
        "default_crush_m": default.runs.iter().map(|(_, r)| round(f64::from(r.residual_crush_m), 4)).collect::<Vec<_>>(),
        "recommended_materials": table_json(&rec_table),
        "search_candidates": grid.len(),
        "search_meeting_targets": passing,
    });
    // The headline keys are the recommended materials' figures.
    if let (Value::Object(o), Value::Object(r)) = (&mut out, rec_summary) {
        for (k, v) in r {
            o.insert(k, v);
        }
    }
    Ok(out)
}
