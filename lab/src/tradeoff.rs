//! Experiment `tradeoff`: accuracy against cost.
//!
//! Two scenes, the 50 km/h head-on wall crash and a 50 km/h offset pole
//! impact (post of radius 0.2 m, 0.5 m off the centre line), each run with
//! `crumple_shared::scenario::run_crash`. The reference is the same scene at
//! the highest resolution (1000 control points, 32 substeps, XPBD, dense skin
//! weights k = 0, alpha = 4). Every configuration of the sweep (control
//! points N, solver, substeps, skin alpha and k) skins the render mesh from
//! its run's `rest_points` and `damage`; its error is the distance of every
//! skinned vertex from the reference's (RMS and max over both scenes, mm).
//!
//! Cost per car per tick, µs: the scene's wall time in `run_crash` (less the
//! car-model build, timed separately) divided by its ticks (mean of the two
//! scenes), plus one full positions-only skin rebuild per tick (best of
//! three): the client's worst case, rebuilding on every tick.

use std::collections::BTreeMap;

use crumple_shared::mesh::RenderMesh;
use crumple_shared::scenario::{Barrier, CrashConfig, CrashReport};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use crumple_shared::solver::{SimParams, SolverKind};
use glam::Vec3;
use serde_json::{json, Value};

use crate::chart::{self, Axes, Series};
use crate::output::{self, f, round, Csv};
use crate::timing::best_of;
use crate::{car, progress, scene, LabError, RunOptions};

/// A simulation setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimCfg {
    /// Control points.
    pub n: u32,
    /// Solver.
    pub solver: SolverKind,
    /// Substeps per tick.
    pub substeps: u32,
}

/// A skinning setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkinCfg {
    /// Falloff power.
    pub alpha: f32,
    /// Influences per vertex (0: dense).
    pub k: u16,
}

/// One evaluated configuration (both scenes).
#[derive(Clone, Debug)]
pub struct Point {
    /// Simulation setting.
    pub sim: SimCfg,
    /// Skinning setting.
    pub skin: SkinCfg,
    /// Simulation µs per car per tick (mean of the scenes).
    pub sim_us: f64,
    /// Full skin rebuild µs.
    pub skin_us: f64,
    /// RMS vertex error over both scenes, mm.
    pub rms_mm: f64,
    /// Largest vertex error over both scenes, mm.
    pub max_mm: f64,
    /// RMS vertex error per scene, mm.
    pub scene_rms_mm: Vec<f64>,
}

impl Point {
    /// Total cost per car per tick, µs.
    pub fn cost_us(&self) -> f64 {
        self.sim_us + self.skin_us
    }

    fn describe(&self) -> Value {
        json!({
            "control_points": self.sim.n,
            "solver": solver_name(self.sim.solver),
            "substeps": self.sim.substeps,
            "alpha": self.skin.alpha,
            "k": self.skin.k,
            "cost_us": round(self.cost_us(), 2),
            "sim_us": round(self.sim_us, 2),
            "skin_us": round(self.skin_us, 2),
            "rms_mm": round(self.rms_mm, 3),
            "max_mm": round(self.max_mm, 3),
        })
    }
}

fn solver_name(s: SolverKind) -> &'static str {
    match s {
        SolverKind::Xpbd => "xpbd",
        SolverKind::Pbd => "pbd",
    }
}

struct Sweep {
    ns: Vec<u32>,
    solvers: Vec<SolverKind>,
    substeps: Vec<u32>,
    alphas: Vec<f32>,
    ks: Vec<u16>,
    reference: SimCfg,
}

fn sweep(quick: bool) -> Sweep {
    let solvers = vec![SolverKind::Xpbd, SolverKind::Pbd];
    if quick {
        Sweep {
            ns: vec![12, 24, 60, 120],
            solvers,
            substeps: vec![2, 4],
            alphas: vec![3.0, 4.0],
            ks: vec![8, 0],
            reference: SimCfg {
                n: 250,
                solver: SolverKind::Xpbd,
                substeps: 16,
            },
        }
    } else {
        Sweep {
            ns: vec![12, 24, 60, 120, 250, 500],
            solvers,
            substeps: vec![1, 2, 4, 8, 16],
            alphas: vec![2.0, 3.0, 4.0, 6.0],
            ks: vec![4, 8, 16, 0],
            reference: SimCfg {
                n: 1000,
                solver: SolverKind::Xpbd,
                substeps: 32,
            },
        }
    }
}

/// The two scenes.
pub fn scenes() -> [(&'static str, Barrier); 2] {
    [
        ("wall", Barrier::Wall),
        (
            "pole",
            Barrier::Pole {
                radius_m: 0.2,
                offset_m: 0.5,
            },
        ),
    ]
}

/// Runs one scene with `run_crash` and its timed replica; returns the report
/// with the simulation µs per tick and the fraction of ticks whose damage
/// changed.
fn crash(
    mesh: &RenderMesh,
    sim: SimCfg,
    barrier: Barrier,
) -> Result<(CrashReport, f64, f64), LabError> {
    let cfg = CrashConfig {
        speed_kmh: 50.0,
        control_points: sim.n,
        sim: SimParams {
            solver: sim.solver,
            substeps: sim.substeps,
            ..SimParams::default()
        },
        barrier,
        ..CrashConfig::default()
    };
    let (report, t) = scene::run_timed(mesh, &cfg)?;
    let changed = t.changed_ticks as f64 / t.ticks.max(1) as f64;
    Ok((report, t.us_per_tick(), changed))
}

/// Skinned positions of `mesh` for a run.
fn skinned(
    mesh: &RenderMesh,
    weights: &SkinWeights,
    report: &CrashReport,
) -> Result<Vec<Vec3>, LabError> {
    let mut s = Skinner::positions_only(mesh, weights.clone())?;
    s.rebuild_full(&report.damage)?;
    Ok(s.positions().to_vec())
}

/// Sum of squared errors (mm²) and the largest error (mm).
fn errors(a: &[Vec3], b: &[Vec3]) -> (f64, f64) {
    a.iter().zip(b).fold((0.0, 0.0f64), |(sum, max), (p, q)| {
        let d = f64::from(p.distance(*q)) * 1000.0;
        (sum + d * d, max.max(d))
    })
}

/// Runs the experiment and returns its summary.
pub fn run(opts: &RunOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let car = car::load(opts.mesh.as_deref())?;
    let mesh = &car.mesh;
    let sw = sweep(opts.quick);
    let scenes = scenes();
    let nv = mesh.positions.len();

    let mut sims = Vec::new();
    for &n in &sw.ns {
        for &solver in &sw.solvers {
            for &substeps in &sw.substeps {
                sims.push(SimCfg {
                    n,
                    solver,
                    substeps,
                });
            }
        }
    }
    let pb = progress::bar((sims.len() + 1) as u64 * scenes.len() as u64, "tradeoff");

    // Reference.
    let ref_skin = SkinParams { alpha: 4.0, k: 0 };
    let mut reference = Vec::new();
    let mut ref_figures = Vec::new();
    for (_, barrier) in &scenes {
        let (report, _, _) = crash(mesh, sw.reference, *barrier)?;
        ref_figures.push(json!({
            "residual_crush_m": round(f64::from(report.residual_crush_m), 4),
            "largest_point_displacement_m": round(max_disp(&report), 4),
        }));
        let w = SkinWeights::compute(&report.rest_points, &mesh.positions, &ref_skin)?;
        reference.push(skinned(mesh, &w, &report)?);
        pb.inc(1);
    }

    // Weights and skin cost per (N, alpha, k), built on first use.
    let mut weights: BTreeMap<(u32, u32, u16), (SkinWeights, f64)> = BTreeMap::new();
    let mut points = Vec::new();
    let mut runs = Csv::new(&[
        "scene",
        "control_points",
        "solver",
        "substeps",
        "ticks",
        "sim_us_per_tick",
        "damage_changed_fraction",
        "residual_crush_m",
        "peak_decel_g",
        "finite",
        "max_deviation_ok",
        "max_point_displacement_m",
    ]);
    for sim in &sims {
        let mut reports = Vec::new();
        let mut sim_us = 0.0;
        let mut changed = 0.0;
        for (name, barrier) in &scenes {
            let (report, us, ch) = crash(mesh, *sim, *barrier)?;
            runs.row(&[
                (*name).into(),
                sim.n.to_string(),
                solver_name(sim.solver).into(),
                sim.substeps.to_string(),
                report.ticks.to_string(),
                f(us),
                f(ch),
                f(f64::from(report.residual_crush_m)),
                f(f64::from(report.peak_decel_g)),
                report.finite.to_string(),
                report.max_deviation_ok.to_string(),
                f(max_disp(&report)),
            ]);
            sim_us += us / scenes.len() as f64;
            changed += ch / scenes.len() as f64;
            reports.push(report);
            pb.inc(1);
        }
        for &alpha in &sw.alphas {
            for &k in &sw.ks {
                let key = (sim.n, alpha.to_bits(), k);
                if let std::collections::btree_map::Entry::Vacant(slot) = weights.entry(key) {
                    let w = SkinWeights::compute(
                        &reports[0].rest_points,
                        &mesh.positions,
                        &SkinParams { alpha, k },
                    )?;
                    let mut s = Skinner::positions_only(mesh, w.clone())?;
                    let dmg = reports[0].damage.clone();
                    let secs = best_of(3, || {
                        let _ = s.rebuild_full(&dmg);
                    });
                    slot.insert((w, secs * 1e6));
                }
                let Some((w, skin_us)) = weights.get(&key) else {
                    continue;
                };
                let (mut sum, mut max) = (0.0, 0.0f64);
                let mut scene_rms_mm = Vec::new();
                for (report, refp) in reports.iter().zip(&reference) {
                    let p = skinned(mesh, w, report)?;
                    let (s, m) = errors(&p, refp);
                    sum += s;
                    max = max.max(m);
                    scene_rms_mm.push((s / nv as f64).sqrt());
                }
                points.push(Point {
                    sim: *sim,
                    skin: SkinCfg { alpha, k },
                    sim_us,
                    skin_us: *skin_us * changed,
                    rms_mm: (sum / (nv * scenes.len()) as f64).sqrt(),
                    max_mm: max,
                    scene_rms_mm,
                });
            }
        }
    }
    pb.finish_and_clear();
    runs.write(&opts.out, "tradeoff_runs.csv")?;

    let front = pareto(&points);
    let mut table = Csv::new(&[
        "control_points",
        "solver",
        "substeps",
        "alpha",
        "k",
        "sim_us",
        "skin_us",
        "cost_us",
        "rms_mm",
        "max_mm",
        "rms_wall_mm",
        "rms_pole_mm",
        "pareto",
    ]);
    for (i, p) in points.iter().enumerate() {
        table.row(&[
            p.sim.n.to_string(),
            solver_name(p.sim.solver).into(),
            p.sim.substeps.to_string(),
            p.skin.alpha.to_string(),
            p.skin.k.to_string(),
            f(p.sim_us),
            f(p.skin_us),
            f(p.cost_us()),
            f(p.rms_mm),
            f(p.max_mm),
            f(p.scene_rms_mm.first().copied().unwrap_or(f64::NAN)),
            f(p.scene_rms_mm.get(1).copied().unwrap_or(f64::NAN)),
            front.contains(&i).to_string(),
        ]);
    }
    table.write(&opts.out, "tradeoff.csv")?;

    // Chart: one colour per N, the front as a line.
    let mut series: Vec<Series> = sw
        .ns
        .iter()
        .map(|&n| Series {
            label: format!("N = {n}"),
            points: points
                .iter()
                .filter(|p| p.sim.n == n)
                .map(|p| (p.cost_us(), p.rms_mm.max(1e-3)))
                .collect(),
            line: false,
        })
        .collect();
    series.push(Series {
        label: "Pareto front".into(),
        points: front
            .iter()
            .map(|&i| (points[i].cost_us(), points[i].rms_mm.max(1e-3)))
            .collect(),
        line: true,
    });
    chart::xy(
        &opts.out.join("tradeoff.svg"),
        &Axes {
            title: format!(
                "Vertex error vs cost ({}, wall + pole at 50 km/h; reference N = {}, {} substeps, dense)",
                car.name, sw.reference.n, sw.reference.substeps
            ),
            x_label: "cost per car per tick, µs (simulation + one full skin rebuild)".into(),
            y_label: "RMS vertex error, mm".into(),
            log_x: true,
            log_y: true,
        },
        &series,
    )?;

    let cheapest = points
        .iter()
        .filter(|p| p.rms_mm <= 5.0)
        .min_by(|a, b| a.cost_us().total_cmp(&b.cost_us()));
    let default = points.iter().find(|p| {
        p.sim.n == 60
            && p.sim.solver == SolverKind::Xpbd
            && p.sim.substeps == 4
            && p.skin.alpha == 4.0
            && p.skin.k == 8
    });
    let default = default
        .or_else(|| {
            points
                .iter()
                .find(|p| p.sim.n == 60 && p.sim.solver == SolverKind::Xpbd && p.sim.substeps == 4)
        })
        .ok_or_else(|| LabError::Empty("no default configuration in the sweep".into()))?;
    // RMS error against N for the default solver setting (XPBD, 4 substeps,
    // alpha 4, k 8): the falling curve the tests check.
    let by_n: Vec<Value> = sw
        .ns
        .iter()
        .filter_map(|&n| {
            points
                .iter()
                .find(|p| {
                    p.sim.n == n
                        && p.sim.solver == SolverKind::Xpbd
                        && p.sim.substeps == 4
                        && p.skin.alpha == 4.0
                        && p.skin.k == 8
                })
                .map(|p| json!({"control_points": n, "rms_mm": round(p.rms_mm, 3), "cost_us": round(p.cost_us(), 2)}))
        })
        .collect();
    Ok(json!({
        "experiment": "tradeoff",
        "mesh": car.name,
        "vertices": nv,
        "quick": opts.quick,
        "reference": {
            "control_points": sw.reference.n,
            "substeps": sw.reference.substeps,
            "solver": "xpbd",
            "alpha": 4.0,
            "k": 0,
            "scenes": ref_figures,
        },
        "best_rms_mm": round(points.iter().map(|p| p.rms_mm).fold(f64::INFINITY, f64::min), 3),
        "configurations": points.len(),
        "cheapest_within_5mm": cheapest.map(Point::describe),
        "default_rms_mm": round(default.rms_mm, 3),
        "default_max_mm": round(default.max_mm, 3),
        "default_cost_us": round(default.cost_us(), 2),
        "rms_by_control_points": by_n,
        "pareto_front": front.iter().map(|&i| points[i].describe()).collect::<Vec<_>>(),
    }))
}

/// Indices of the Pareto-optimal points (no other point is both cheaper and
/// more accurate), by ascending cost.
pub fn pareto(points: &[Point]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        points[a]
            .cost_us()
            .total_cmp(&points[b].cost_us())
            .then(points[a].rms_mm.total_cmp(&points[b].rms_mm))
    });
    let mut best = f64::INFINITY;
    let mut out = Vec::new();
    for i in order {
        if points[i].rms_mm < best {
            best = points[i].rms_mm;
            out.push(i);
        }
    }
    out
}

/// Largest permanent displacement of a control point, m.
fn max_disp(r: &CrashReport) -> f64 {
    r.damage
        .iter()
        .map(|q| f64::from(q.to_metres().length()))
        .fold(0.0, f64::max)
}
