//! Experiment `stability`: which time steps each method survives.
//!
//! Methods: explicit Euler and symplectic Euler mass-spring
//! ([`crate::mass_spring`], written here on the same control mesh), and the
//! crate's PBD and XPBD (`crumple_shared::world` with `SimParams { dt,
//! solver, .. }`, 4 substeps per tick plus the automatic extra substeps of
//! fast cars). Sweep: tick `dt` from 1/2000 s to 1/15 s x stiffness (every
//! material's modulus scaled) x impact speed (up to 300 km/h), a rigid wall
//! 0.5 m ahead, simulated until 0.4 s after the nose would reach the wall.
//!
//! A run fails on NaN/Inf, on energy growth above 10 %, or when a point
//! leaves its maximum-deviation bound (1.2 m from rest, in the car frame).
//! Energy: for the mass-spring methods, kinetic energy of points and core
//! plus the springs' and the wall's potential energy; for the world, the
//! kinetic energy of the control points' masses (which sum to the car's
//! mass) at their world velocities plus the body's height in gravity (the
//! world's elastic energy is implicit in its constraints and not counted).

use crumple_shared::scenario::{Barrier, CrashConfig};
use crumple_shared::solver::{MaterialTable, SimParams, SolverKind};
use crumple_shared::world::CarInput;
use serde_json::{json, Value};

use crate::chart;
use crate::mass_spring::{Integrator, MassSpring, Outcome};
use crate::output::{self, f, round, Csv, Table};
use crate::{car, progress, scene, LabError, RunOptions};

/// The methods compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Explicit Euler mass-spring.
    ExplicitEuler,
    /// Symplectic Euler mass-spring (Rigs of Rods style).
    SymplecticEuler,
    /// The crate's PBD.
    Pbd,
    /// The crate's XPBD.
    Xpbd,
}

impl Method {
    /// Key in the summary and file names.
    pub fn key(self) -> &'static str {
        match self {
            Self::ExplicitEuler => "explicit_euler",
            Self::SymplecticEuler => "symplectic_euler",
            Self::Pbd => "pbd",
            Self::Xpbd => "xpbd",
        }
    }
}

const METHODS: [Method; 4] = [
    Method::ExplicitEuler,
    Method::SymplecticEuler,
    Method::Pbd,
    Method::Xpbd,
];

const GAP_M: f32 = 0.5;
const MAX_DEV_M: f32 = 1.2;

fn table(scale: f32) -> MaterialTable {
    let mut t = MaterialTable::default();
    for m in &mut t.0 {
        m.specific_modulus *= scale;
    }
    t
}

/// Runs the car through the crate's world and classifies the outcome.
fn world_run(
    mesh: &crumple_shared::mesh::RenderMesh,
    solver: SolverKind,
    dt: f32,
    scale: f32,
    speed_kmh: f32,
    secs: f32,
) -> Result<Outcome, LabError> {
    let cfg = CrashConfig {
        speed_kmh,
        sim: SimParams {
            dt,
            solver,
            ..SimParams::default()
        },
        barrier: Barrier::Wall,
        gap_m: GAP_M,
        materials: table(scale),
        ..CrashConfig::default()
    };
    let model = scene::model(mesh, &cfg)?;
    let (mut world, car) = scene::build(model.clone(), &cfg)?;
    let g = world.params().gravity_m_s2;
    let y0 = world.snapshot(car)?.position.y;
    // Kinetic energy of the control points' masses (they sum to the car's
    // mass) at their world velocities (body velocity, rotation and their
    // own motion in the car frame), plus the body's height.
    let energy = |w: &crumple_shared::world::World| -> Result<f64, LabError> {
        let s = w.snapshot(car)?;
        let d = w.deformable(car)?;
        let ke: f64 = d
            .velocities()
            .iter()
            .zip(d.positions())
            .enumerate()
            .map(|(i, (v, p))| {
                let world_v = s.linvel + s.angvel.cross(s.rotation * *p) + s.rotation * *v;
                0.5 * f64::from(d.mass(i)) * f64::from(world_v.length_squared())
            })
            .sum();
        Ok(ke + f64::from(model.mass_kg) * f64::from(g) * f64::from(s.position.y - y0))
    };
    let e0 = energy(&world)?;
    let mut ratio = 1.0f64;
    let steps = (secs / dt).ceil() as u64;
    for _ in 0..steps {
        world.step(&[(car, CarInput::default())]);
        let d = world.deformable(car)?;
        let finite = d.positions().iter().all(|p| p.is_finite());
        let e = energy(&world)?;
        ratio = ratio.max(e / e0);
        let class = if !finite || !e.is_finite() {
            3
        } else if !d.within_deviation(1e-4) {
            2
        } else if ratio > 1.1 {
            1
        } else {
            continue;
        };
        return Ok(Outcome {
            class,
            max_energy_ratio: ratio,
        });
    }
    Ok(Outcome {
        class: 0,
        max_energy_ratio: ratio,
    })
}

fn dt_label(dt: f32) -> String {
    format!("1/{}", (1.0 / dt).round())
}

/// Runs the experiment and returns its summary.
pub fn run(opts: &RunOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let car = car::load_run(opts)?;
    let rates: Vec<f32> = if opts.quick {
        vec![2000.0, 240.0, 60.0, 15.0]
    } else {
        vec![2000.0, 1000.0, 500.0, 240.0, 120.0, 60.0, 30.0, 15.0]
    };
    let dts: Vec<f32> = rates.iter().map(|r| 1.0 / r).collect();
    let scales: Vec<f32> = if opts.quick {
        vec![1.0, 10.0]
    } else {
        vec![0.3, 1.0, 3.0, 10.0]
    };
    let speeds: Vec<f32> = if opts.quick {
        vec![50.0, 300.0]
    } else {
        vec![50.0, 150.0, 300.0]
    };
    let rows: Vec<(f32, f32)> = scales
        .iter()
        .flat_map(|&s| speeds.iter().map(move |&v| (s, v)))
        .collect();
    let total = (METHODS.len() * rows.len() * dts.len()) as u64;
    let pb = progress::bar(total, "stability");

    let mut csv = Csv::new(&[
        "method",
        "stiffness_scale",
        "speed_kmh",
        "dt_s",
        "omega_max_rad_s",
        "omega_dt",
        "outcome",
        "max_energy_ratio",
    ]);
    let mut summary = serde_json::Map::new();
    let mut failures_ours = Vec::new();
    let mut omega_dt_fail = serde_json::Map::new();
    let mut by_case: Vec<serde_json::Map<String, Value>> = rows
        .iter()
        .map(|&(scale, speed)| {
            let mut m = serde_json::Map::new();
            m.insert("stiffness_scale".into(), round(f64::from(scale), 3));
            m.insert("speed_kmh".into(), json!(speed));
            m
        })
        .collect();
    let mut chart_cells = Vec::new();
    for method in METHODS {
        let mut cells = vec![vec![0usize; dts.len()]; rows.len()];
        let mut first_fail_omega_dt = f64::INFINITY;
        for (r, &(scale, speed)) in rows.iter().enumerate() {
            let model = scene::model(
                &car.mesh,
                &CrashConfig {
                    materials: table(scale),
                    ..CrashConfig::default()
                },
            )?;
            let v = speed / 3.6;
            let secs = GAP_M / v + 0.4;
            let omega = MassSpring::new(&model, v, GAP_M, MAX_DEV_M)?.omega_max();
            for (c, &dt) in dts.iter().enumerate() {
                let outcome = match method {
                    Method::ExplicitEuler | Method::SymplecticEuler => {
                        let integ = if method == Method::ExplicitEuler {
                            Integrator::ExplicitEuler
                        } else {
                            Integrator::SymplecticEuler
                        };
                        let mut ms = MassSpring::new(&model, v, GAP_M, MAX_DEV_M)?;
                        ms.run(integ, dt, (secs / dt).ceil() as u64)
                    }
                    Method::Pbd => world_run(&car.mesh, SolverKind::Pbd, dt, scale, speed, secs)?,
                    Method::Xpbd => world_run(&car.mesh, SolverKind::Xpbd, dt, scale, speed, secs)?,
                };
                let wdt = omega * f64::from(dt);
                cells[r][c] = outcome.class;
                chart_cells.push(ChartCell {
                    method: method.key().into(),
                    stiffness_scale: f64::from(scale),
                    speed_kmh: f64::from(speed),
                    dt_s: f64::from(dt),
                    omega_dt: wdt,
                    class: outcome.class,
                });
                if outcome.class != 0 {
                    first_fail_omega_dt = first_fail_omega_dt.min(wdt);
                    if matches!(method, Method::Pbd | Method::Xpbd) {
                        failures_ours.push(json!({
                            "method": method.key(),
                            "stiffness_scale": round(f64::from(scale), 3),
                            "speed_kmh": speed,
                            "dt_s": round(f64::from(dt), 6),
                            "outcome": chart::CLASSES[outcome.class].0,
                            "max_energy_ratio": round(outcome.max_energy_ratio, 4),
                        }));
                    }
                }
                csv.row(&[
                    method.key().into(),
                    scale.to_string(),
                    speed.to_string(),
                    f(f64::from(dt)),
                    f(omega),
                    f(wdt),
                    chart::CLASSES[outcome.class].0.into(),
                    f(outcome.max_energy_ratio),
                ]);
                pb.inc(1);
            }
        }
        // Per case: the largest dt at which it and every smaller dt is stable.
        for (r, case) in by_case.iter_mut().enumerate() {
            let largest = dts
                .iter()
                .enumerate()
                .take_while(|(c, _)| cells[r][*c] == 0)
                .last()
                .map(|(_, &dt)| dt);
            case.insert(
                method.key().into(),
                largest.map_or(Value::Null, |d| round(f64::from(d), 6)),
            );
        }
        // Largest dt at which this and every smaller dt is stable in every row.
        let mut largest = None;
        for (c, &dt) in dts.iter().enumerate() {
            if rows.iter().enumerate().all(|(r, _)| cells[r][c] == 0) {
                largest = Some(dt);
            } else {
                break;
            }
        }
        summary.insert(
            method.key().into(),
            largest.map_or(Value::Null, |d| round(f64::from(d), 6)),
        );
        omega_dt_fail.insert(
            method.key().into(),
            if first_fail_omega_dt.is_finite() {
                round(first_fail_omega_dt, 3)
            } else {
                Value::Null
            },
        );
    }
    pb.finish_and_clear();
    csv.write(&opts.out, "stability.csv")?;
    draw_charts(&opts.out, &car.name, &chart_cells)?;
    Ok(json!({
        "experiment": "stability",
        "mesh": car.name,
        "quick": opts.quick,
        "dt_s": dts.iter().map(|&d| round(f64::from(d), 6)).collect::<Vec<_>>(),
        "stiffness_scales": scales.iter().map(|&x| round(f64::from(x), 3)).collect::<Vec<_>>(),
        "speeds_kmh": speeds,
        "largest_stable_dt_s": summary,
        "largest_stable_dt_s_by_case": by_case,
        "smallest_failing_omega_dt": omega_dt_fail,
        "failures_pbd_xpbd": failures_ours,
    }))
}

/// One run as the heat maps show it (a row of `stability.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct ChartCell {
    /// Method key (`explicit_euler`, `symplectic_euler`, `pbd`, `xpbd`).
    pub method: String,
    /// Stiffness scale.
    pub stiffness_scale: f64,
    /// Impact speed, km/h.
    pub speed_kmh: f64,
    /// Tick, s.
    pub dt_s: f64,
    /// Highest stiffness frequency times dt.
    pub omega_dt: f64,
    /// Outcome, an index into [`chart::CLASSES`].
    pub class: usize,
}

/// The rows of a `stability.csv` (an unknown outcome is "not run").
pub fn chart_cells(t: &Table) -> Result<Vec<ChartCell>, LabError> {
    (0..t.len())
        .map(|i| {
            let outcome = t.text(i, "outcome")?;
            Ok(ChartCell {
                method: t.text(i, "method")?.into(),
                stiffness_scale: t.num(i, "stiffness_scale")?,
                speed_kmh: t.num(i, "speed_kmh")?,
                dt_s: t.num(i, "dt_s")?,
                omega_dt: t.num(i, "omega_dt")?,
                class: chart::CLASSES
                    .iter()
                    .position(|(name, _)| *name == outcome)
                    .unwrap_or(chart::CLASSES.len() - 1),
            })
        })
        .collect()
}

/// A heat map row's label. The sweep's scales are f32 (a run's 0.3 is
/// 0.30000001192092896 as f64, the CSV's 0.3): both print as the f32 they
/// are, so a redrawn chart equals the run's.
fn case_label(stiffness_scale: f64, speed_kmh: f64) -> String {
    format!("stiffness x{}, {speed_kmh} km/h", stiffness_scale as f32)
}

/// Writes `dir/stability_<method>.svg` per method of `cells`: rows are
/// (stiffness, speed) cases, columns ticks, in the order first seen.
pub fn draw_charts(dir: &std::path::Path, car: &str, cells: &[ChartCell]) -> Result<(), LabError> {
    let mut methods: Vec<&str> = Vec::new();
    let mut cases: Vec<(f64, f64)> = Vec::new();
    let mut dts: Vec<f64> = Vec::new();
    for c in cells {
        if !methods.contains(&c.method.as_str()) {
            methods.push(&c.method);
        }
        if !cases.contains(&(c.stiffness_scale, c.speed_kmh)) {
            cases.push((c.stiffness_scale, c.speed_kmh));
        }
        if !dts.iter().any(|d| (d - c.dt_s).abs() <= 1e-9) {
            dts.push(c.dt_s);
        }
    }
    let row_labels: Vec<String> = cases.iter().map(|&(s, v)| case_label(s, v)).collect();
    let col_labels: Vec<String> = dts
        .iter()
        .map(|&d| format!("dt {}", dt_label(d as f32)))
        .collect();
    for method in methods {
        let mut grid = vec![vec![chart::CLASSES.len() - 1; dts.len()]; cases.len()];
        let mut notes = vec![vec![String::new(); dts.len()]; cases.len()];
        for c in cells.iter().filter(|c| c.method == method) {
            let r = cases
                .iter()
                .position(|k| *k == (c.stiffness_scale, c.speed_kmh));
            let col = dts.iter().position(|d| (d - c.dt_s).abs() <= 1e-9);
            if let (Some(r), Some(col)) = (r, col) {
                grid[r][col] = c.class;
                notes[r][col] = format!("ωdt {:.2}", c.omega_dt);
            }
        }
        chart::heat_map(
            &dir.join(format!("stability_{method}.svg")),
            &format!("Stability: {} ({car})", method.replace('_', " ")),
            "columns: tick dt, s; in each cell ωdt, the stiffest mode's frequency ω times dt",
            "rows: stiffness, speed",
            &col_labels,
            &row_labels,
            &grid,
            &notes,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_label_reads_the_same_from_the_run_and_from_the_csv() {
        let from_run = case_label(f64::from(0.3f32), 50.0);
        let from_csv = case_label(0.3, 50.0);
        assert_eq!(from_run, "stiffness x0.3, 50 km/h");
        assert_eq!(from_run, from_csv);
    }
}
