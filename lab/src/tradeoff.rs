//! Experiment `tradeoff`: accuracy against cost.
//!
//! Two scenes at 50 km/h, each run with `crumple_shared::scenario::run_crash`:
//! the head-on wall crash and an offset pole impact (post of radius 0.2 m,
//! 0.5 m off the centre line). The reference is the same scene at the
//! highest resolution (N = 1000 control points, 32 substeps, XPBD); it is
//! checked for convergence against the same N at 16 substeps (RMS difference
//! of the control-point displacement field, target <= 5 mm).
//!
//! Three errors, every one in mm, RMS over both scenes:
//! - **simulation error**: the run's control-point displacement field
//!   against the reference's, at the run's own control points: the
//!   reference field there is interpolated from the reference's points
//!   (inverse-distance weights, power 4, the 8 nearest). It does not involve
//!   skinning.
//! - **skinning floor**: the reference's own field, interpolated at the
//!   run's N control points and skinned at those N points with the run's
//!   skin settings, against the reference skinned with the same settings:
//!   the error that the level of detail costs even with a perfect
//!   simulation.
//! - **skinned error** (`rms_mm`): the run skinned from its own damage
//!   against the reference skinned with the *same* skin settings (alpha, k).
//!
//! Cost per car per tick, µs: the scene's wall time in `run_crash` divided
//! by its ticks (mean of the two scenes), plus one full positions-only skin
//! rebuild scaled by the fraction of ticks whose damage changed.
//! Configurations of one N and solver whose runs end in the same damage
//! (a substep floor below what the stability bound takes anyway) did the
//! same work and share the lowest simulation time measured among them
//! (`measured_sim_us` keeps each one's own), so timing noise cannot pick
//! between them on the Pareto front.

use std::collections::BTreeMap;

use crumple_shared::digest::Digester;
use crumple_shared::mesh::RenderMesh;
use crumple_shared::quant::QDisp;
use crumple_shared::scenario::{Barrier, CrashConfig, CrashReport};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use crumple_shared::solver::{SimParams, SolverKind};
use glam::Vec3;
use serde_json::{json, Value};

use crate::chart::{self, Axes, Mark, Plot, RefLine, Series, Style};
use crate::output::{self, f, round, Csv, Table};
use crate::timing::best_of;
use crate::{fleet, progress, scene, LabError, RunOptions};

/// Impact speed of both scenes, km/h.
pub const SPEED_KMH: f32 = 50.0;
/// The error budget drawn on the chart, mm.
pub const ERROR_BUDGET_MM: f64 = 10.0;
/// Largest RMS difference between the reference and the same N at half
/// its substeps for the reference to count as converged, mm.
pub const CONVERGED_MM: f64 = 5.0;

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

/// The default configuration (what the server runs).
pub const DEFAULT_SIM: SimCfg = SimCfg {
    n: 60,
    solver: SolverKind::Xpbd,
    substeps: 4,
};
/// The default skin settings.
pub const DEFAULT_SKIN: SkinCfg = SkinCfg { alpha: 4.0, k: 8 };

/// One evaluated configuration (both scenes).
#[derive(Clone, Debug)]
pub struct Point {
    /// Simulation setting.
    pub sim: SimCfg,
    /// Skinning setting.
    pub skin: SkinCfg,
    /// Simulation µs per car per tick (mean of the scenes): the lowest
    /// measured among the configurations of this N and solver whose runs
    /// ended in the same damage ([`share_lowest`]), which did the same work.
    pub sim_us: f64,
    /// This configuration's own measurement, µs.
    pub measured_sim_us: f64,
    /// Digest of the scenes' damage digests.
    pub digest: u64,
    /// Skin rebuild µs per tick (full rebuild × changed fraction).
    pub skin_us: f64,
    /// Skinned RMS vertex error over both scenes, mm.
    pub rms_mm: f64,
    /// Largest skinned vertex error over both scenes, mm.
    pub max_mm: f64,
    /// Skinned RMS error per scene, mm.
    pub scene_rms_mm: Vec<f64>,
    /// Simulation error (control field), mm.
    pub sim_err_mm: f64,
    /// Skinning floor at this N and skin setting, mm.
    pub floor_mm: f64,
}

impl Point {
    /// Total cost per car per tick, µs.
    pub fn cost_us(&self) -> f64 {
        self.sim_us + self.skin_us
    }

    /// Whether this is the default configuration.
    pub fn is_default(&self) -> bool {
        self.sim == DEFAULT_SIM && self.skin == DEFAULT_SKIN
    }

    /// Summary of the point.
    pub fn describe(&self) -> Value {
        json!({
            "control_points": self.sim.n,
            "solver": solver_name(self.sim.solver),
            "substeps": self.sim.substeps,
            "alpha": self.skin.alpha,
            "k": self.skin.k,
            "cost_us": round(self.cost_us(), 2),
            "sim_us": round(self.sim_us, 2),
            "measured_sim_us": round(self.measured_sim_us, 2),
            "skin_us": round(self.skin_us, 2),
            "rms_mm": round(self.rms_mm, 3),
            "max_mm": round(self.max_mm, 3),
            "sim_error_mm": round(self.sim_err_mm, 3),
            "skin_floor_mm": round(self.floor_mm, 3),
        })
    }
}

/// One digest of the runs' damage digests: runs with the same one ended in
/// the same damage (and, run on the same N, did the same work).
pub fn damage_digest(reports: &[CrashReport]) -> u64 {
    let mut d = Digester::new();
    for r in reports {
        d.u64(r.state_digest.0);
    }
    d.finish().0
}

/// Gives every item the lowest `measured` figure among the items with its
/// `key`: runs that ended in the same state did the same work, and only the
/// machine's noise tells their timings apart (on this host the same run
/// measured 442-2339 µs).
pub fn share_lowest<T, K: PartialEq>(
    items: &mut [T],
    key: impl Fn(&T) -> K,
    measured: impl Fn(&T) -> f64,
    mut set: impl FnMut(&mut T, f64),
) {
    let lowest: Vec<f64> = items
        .iter()
        .map(|a| {
            let k = key(a);
            items
                .iter()
                .filter(|b| key(b) == k)
                .map(&measured)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    for (item, us) in items.iter_mut().zip(lowest) {
        set(item, us);
    }
}

/// Name of a solver.
pub fn solver_name(s: SolverKind) -> &'static str {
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
            alphas: vec![4.0],
            ks: vec![8, 0],
            reference: SimCfg {
                n: 250,
                solver: SolverKind::Xpbd,
                substeps: 32,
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

/// The solver parameters of a setting (`substeps` is the floor; the world
/// takes more where the stability or travel bound asks).
pub fn params(sim: SimCfg) -> SimParams {
    SimParams {
        solver: sim.solver,
        substeps: sim.substeps,
        max_substeps: SimParams::default().max_substeps.max(sim.substeps),
        ..SimParams::default()
    }
}

/// `p` at twice the time resolution: every substep bound halved (floor and
/// cap doubled, stability and travel bounds halved).
pub fn refined(p: SimParams) -> SimParams {
    SimParams {
        substeps: p.substeps * 2,
        max_substeps: p.max_substeps * 2,
        stability_beta: p.stability_beta * 0.5,
        max_substep_travel_m: p.max_substep_travel_m * 0.5,
        ..p
    }
}

/// Runs one scene and its timing; returns the report with the simulation
/// µs per tick and the fraction of ticks whose damage changed.
pub fn crash(
    mesh: &RenderMesh,
    mass_kg: f32,
    sim: SimCfg,
    barrier: Barrier,
) -> Result<(CrashReport, f64, f64), LabError> {
    let (r, t) = crash_with(mesh, mass_kg, sim.n, params(sim), barrier)?;
    let changed = t.changed_ticks as f64 / t.ticks.max(1) as f64;
    Ok((r, t.us_per_tick(), changed))
}

/// One scene with explicit solver parameters; the report and its timing.
pub fn crash_with(
    mesh: &RenderMesh,
    mass_kg: f32,
    n: u32,
    sim: SimParams,
    barrier: Barrier,
) -> Result<(CrashReport, scene::SceneTiming), LabError> {
    let cfg = CrashConfig {
        speed_kmh: SPEED_KMH,
        mass_kg,
        control_points: n,
        sim,
        barrier,
        ..CrashConfig::default()
    };
    scene::run_timed(mesh, &cfg)
}

fn disp(r: &CrashReport) -> Vec<Vec3> {
    r.damage.iter().map(|q| q.to_metres()).collect()
}

/// A displacement field sampled at `from` points, interpolated at `at`
/// points: inverse-distance weights of power 4 over the 8 nearest samples
/// (a sample within 0.1 mm is taken as it is).
pub fn interpolate(from: &[Vec3], values: &[Vec3], at: &[Vec3]) -> Vec<Vec3> {
    const NEAREST: usize = 8;
    at.iter()
        .map(|q| {
            let mut near: Vec<(f32, usize)> = from
                .iter()
                .enumerate()
                .map(|(i, p)| (p.distance_squared(*q), i))
                .collect();
            let k = NEAREST.min(near.len());
            if k == 0 {
                return Vec3::ZERO;
            }
            near.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            near.truncate(k);
            if let Some(&(d2, i)) = near.iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
                if d2 < 1e-8 {
                    return values[i];
                }
            }
            let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f32);
            for (d2, i) in near {
                let w = 1.0 / (d2 * d2);
                sum += values[i] * w;
                wsum += w;
            }
            sum / wsum
        })
        .collect()
}

/// Sum of squared errors (mm²) and the largest error (mm).
pub fn errors(a: &[Vec3], b: &[Vec3]) -> (f64, f64) {
    a.iter().zip(b).fold((0.0, 0.0f64), |(sum, max), (p, q)| {
        let d = f64::from(p.distance(*q)) * 1000.0;
        (sum + d * d, max.max(d))
    })
}

/// Skinned positions of `mesh` from displacements.
pub fn skin(mesh: &RenderMesh, weights: &SkinWeights, d: &[QDisp]) -> Result<Vec<Vec3>, LabError> {
    let mut s = Skinner::positions_only(mesh, weights.clone())?;
    s.rebuild_full(d)?;
    Ok(s.positions().to_vec())
}

fn quantised(v: &[Vec3]) -> Vec<QDisp> {
    v.iter().map(|d| QDisp::from_metres(*d)).collect()
}

/// The converged reference of one car: a report per scene and the
/// convergence check.
#[derive(Clone, Debug)]
pub struct Reference {
    /// Its setting.
    pub cfg: SimCfg,
    /// One report per scene of [`scenes`].
    pub reports: Vec<CrashReport>,
    /// RMS difference of the control field against the same N at twice the
    /// time resolution ([`refined`]), mm.
    pub convergence_rms_mm: f64,
    /// Residual crush per scene `(reference, refined)`.
    pub crush_m: Vec<(f32, f32)>,
    /// Mean substeps per deforming tick per scene `(reference, refined)`.
    pub substeps: Vec<(f64, f64)>,
}

impl Reference {
    /// Runs the reference of `mesh` and its convergence check (the same N at
    /// twice the time resolution: with substeps chosen by the stability
    /// bound, halving the requested count alone may change nothing).
    pub fn run(mesh: &RenderMesh, mass_kg: f32, cfg: SimCfg) -> Result<Self, LabError> {
        let mut reports = Vec::new();
        let (mut sum, mut count) = (0.0, 0usize);
        let mut crush_m = Vec::new();
        let mut substeps = Vec::new();
        for (_, barrier) in scenes() {
            let (r, tr) = crash_with(mesh, mass_kg, cfg.n, params(cfg), barrier)?;
            let (h, th) = crash_with(mesh, mass_kg, cfg.n, refined(params(cfg)), barrier)?;
            let (s, _) = errors(&disp(&r), &disp(&h));
            sum += s;
            count += r.damage.len();
            crush_m.push((r.residual_crush_m, h.residual_crush_m));
            substeps.push((tr.mean_substeps(), th.mean_substeps()));
            reports.push(r);
        }
        Ok(Self {
            cfg,
            reports,
            convergence_rms_mm: (sum / count.max(1) as f64).sqrt(),
            crush_m,
            substeps,
        })
    }

    /// Whether the convergence check passes.
    pub fn converged(&self) -> bool {
        self.convergence_rms_mm <= CONVERGED_MM
    }
}

/// Skin-dependent pieces, computed once per setting: the reference skinned
/// per scene, and per N the floor.
pub struct Evaluator<'a> {
    mesh: &'a RenderMesh,
    reference: &'a Reference,
    /// Reference skinned per (alpha bits, k), per scene.
    ref_skinned: BTreeMap<(u32, u16), Vec<Vec<Vec3>>>,
    /// Weights and full-rebuild µs per (N, alpha bits, k).
    weights: BTreeMap<(u32, u32, u16), (SkinWeights, f64)>,
    /// Floor (sum of squares mm², per scene) per (N, alpha bits, k).
    floors: BTreeMap<(u32, u32, u16), f64>,
}

impl std::fmt::Debug for Evaluator<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Evaluator").finish_non_exhaustive()
    }
}

impl<'a> Evaluator<'a> {
    /// An evaluator against `reference`.
    pub fn new(mesh: &'a RenderMesh, reference: &'a Reference) -> Self {
        Self {
            mesh,
            reference,
            ref_skinned: BTreeMap::new(),
            weights: BTreeMap::new(),
            floors: BTreeMap::new(),
        }
    }

    fn ref_skinned(&mut self, skin_cfg: SkinCfg) -> Result<&Vec<Vec<Vec3>>, LabError> {
        let key = (skin_cfg.alpha.to_bits(), skin_cfg.k);
        if !self.ref_skinned.contains_key(&key) {
            let rest = &self.reference.reports[0].rest_points;
            let w = SkinWeights::compute(
                rest,
                &self.mesh.positions,
                &SkinParams {
                    alpha: skin_cfg.alpha,
                    k: skin_cfg.k,
                },
            )?;
            let mut per_scene = Vec::new();
            for r in &self.reference.reports {
                per_scene.push(skin(self.mesh, &w, &r.damage)?);
            }
            self.ref_skinned.insert(key, per_scene);
        }
        self.ref_skinned
            .get(&key)
            .ok_or_else(|| LabError::Empty("reference skin".into()))
    }

    fn weights(
        &mut self,
        rest: &[Vec3],
        skin_cfg: SkinCfg,
    ) -> Result<(SkinWeights, f64), LabError> {
        let key = (rest.len() as u32, skin_cfg.alpha.to_bits(), skin_cfg.k);
        if let Some(w) = self.weights.get(&key) {
            return Ok(w.clone());
        }
        let w = SkinWeights::compute(
            rest,
            &self.mesh.positions,
            &SkinParams {
                alpha: skin_cfg.alpha,
                k: skin_cfg.k,
            },
        )?;
        let mut s = Skinner::positions_only(self.mesh, w.clone())?;
        let dmg = vec![QDisp::from_metres(Vec3::splat(0.01)); rest.len()];
        let secs = best_of(3, || {
            let _ = s.rebuild_full(&dmg);
        });
        self.weights.insert(key, (w.clone(), secs * 1e6));
        Ok((w, secs * 1e6))
    }

    /// The skinning floor at the N points `rest` with `skin_cfg`: RMS mm
    /// over both scenes.
    pub fn floor_mm(&mut self, rest: &[Vec3], skin_cfg: SkinCfg) -> Result<f64, LabError> {
        let key = (rest.len() as u32, skin_cfg.alpha.to_bits(), skin_cfg.k);
        if let Some(s) = self.floors.get(&key) {
            return Ok(*s);
        }
        let (w, _) = self.weights(rest, skin_cfg)?;
        let refs = self.ref_skinned(skin_cfg)?.clone();
        let (mut sum, mut count) = (0.0, 0usize);
        for (r, refp) in self.reference.reports.iter().zip(&refs) {
            let field = interpolate(&r.rest_points, &disp(r), rest);
            let p = skin(self.mesh, &w, &quantised(&field))?;
            sum += errors(&p, refp).0;
            count += p.len();
        }
        let rms = (sum / count.max(1) as f64).sqrt();
        self.floors.insert(key, rms);
        Ok(rms)
    }

    /// Simulation error of runs (one per scene), RMS mm over both scenes.
    pub fn sim_error_mm(&self, runs: &[CrashReport]) -> f64 {
        let (mut sum, mut count) = (0.0, 0usize);
        for (run, r) in runs.iter().zip(&self.reference.reports) {
            let field = interpolate(&r.rest_points, &disp(r), &run.rest_points);
            sum += errors(&disp(run), &field).0;
            count += run.damage.len();
        }
        (sum / count.max(1) as f64).sqrt()
    }

    /// Skinned error of runs (one per scene) with `skin_cfg`: `(RMS mm over
    /// both scenes, largest mm, RMS per scene, full rebuild µs)`.
    pub fn skinned_error(
        &mut self,
        runs: &[CrashReport],
        skin_cfg: SkinCfg,
    ) -> Result<(f64, f64, Vec<f64>, f64), LabError> {
        let rest = &runs[0].rest_points;
        let (w, us) = self.weights(rest, skin_cfg)?;
        let refs = self.ref_skinned(skin_cfg)?.clone();
        let (mut sum, mut max, mut count) = (0.0, 0.0f64, 0usize);
        let mut per_scene = Vec::new();
        for (run, refp) in runs.iter().zip(&refs) {
            let p = skin(self.mesh, &w, &run.damage)?;
            let (s, m) = errors(&p, refp);
            sum += s;
            max = max.max(m);
            count += p.len();
            per_scene.push((s / p.len().max(1) as f64).sqrt());
        }
        Ok(((sum / count.max(1) as f64).sqrt(), max, per_scene, us))
    }
}

/// Runs the experiment and returns its summary.
pub fn run(opts: &RunOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let fc = fleet::load_run(opts)?;
    let mesh = &fc.car.mesh;
    let mass = fc.mass_kg;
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
    let pb = progress::bar(sims.len() as u64 + 1, "tradeoff");
    let reference = Reference::run(mesh, mass, sw.reference)?;
    pb.inc(1);
    let mut eval = Evaluator::new(mesh, &reference);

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
        "clamped_points",
        "max_point_displacement_m",
        "mean_substeps_taken",
    ]);
    for sim in &sims {
        let mut reports = Vec::new();
        let mut sim_us = 0.0;
        let mut changed = 0.0;
        for (name, barrier) in &scenes {
            let (report, t) = crash_with(mesh, mass, sim.n, params(*sim), *barrier)?;
            let (us, ch) = (
                t.us_per_tick(),
                t.changed_ticks as f64 / t.ticks.max(1) as f64,
            );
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
                report.clamped_points.to_string(),
                f(max_disp(&report)),
                f(t.mean_substeps()),
            ]);
            sim_us += us / scenes.len() as f64;
            changed += ch / scenes.len() as f64;
            reports.push(report);
        }
        let sim_err_mm = eval.sim_error_mm(&reports);
        let digest = damage_digest(&reports);
        for &alpha in &sw.alphas {
            for &k in &sw.ks {
                let skin_cfg = SkinCfg { alpha, k };
                let (rms_mm, max_mm, scene_rms_mm, full_us) =
                    eval.skinned_error(&reports, skin_cfg)?;
                let floor_mm = eval.floor_mm(&reports[0].rest_points, skin_cfg)?;
                points.push(Point {
                    sim: *sim,
                    skin: skin_cfg,
                    sim_us,
                    measured_sim_us: sim_us,
                    digest,
                    skin_us: full_us * changed,
                    rms_mm,
                    max_mm,
                    scene_rms_mm,
                    sim_err_mm,
                    floor_mm,
                });
            }
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    runs.write(&opts.out, "tradeoff_runs.csv")?;
    share_lowest(
        &mut points,
        |p| (p.sim.n, solver_name(p.sim.solver), p.digest),
        |p| p.measured_sim_us,
        |p, us| p.sim_us = us,
    );

    let front = pareto(&points);
    let mut table = Csv::new(&[
        "control_points",
        "solver",
        "substeps",
        "alpha",
        "k",
        "sim_us",
        "measured_sim_us",
        "skin_us",
        "cost_us",
        "rms_mm",
        "max_mm",
        "rms_wall_mm",
        "rms_pole_mm",
        "sim_error_mm",
        "skin_floor_mm",
        "pareto",
        "default",
    ]);
    for (i, p) in points.iter().enumerate() {
        table.row(&[
            p.sim.n.to_string(),
            solver_name(p.sim.solver).into(),
            p.sim.substeps.to_string(),
            p.skin.alpha.to_string(),
            p.skin.k.to_string(),
            f(p.sim_us),
            f(p.measured_sim_us),
            f(p.skin_us),
            f(p.cost_us()),
            f(p.rms_mm),
            f(p.max_mm),
            f(p.scene_rms_mm.first().copied().unwrap_or(f64::NAN)),
            f(p.scene_rms_mm.get(1).copied().unwrap_or(f64::NAN)),
            f(p.sim_err_mm),
            f(p.floor_mm),
            front.contains(&i).to_string(),
            p.is_default().to_string(),
        ]);
    }
    table.write(&opts.out, "tradeoff.csv")?;

    let default = points
        .iter()
        .find(|p| p.is_default())
        .ok_or_else(|| LabError::Empty("no default configuration in the sweep".into()))?;

    let rows: Vec<ChartRow> = points
        .iter()
        .enumerate()
        .map(|(i, p)| ChartRow {
            n: p.sim.n,
            solver: solver_name(p.sim.solver).into(),
            substeps: p.sim.substeps,
            alpha: f64::from(p.skin.alpha),
            k: p.skin.k,
            cost_us: p.cost_us(),
            rms_mm: p.rms_mm,
            pareto: front.contains(&i),
            default: p.is_default(),
        })
        .collect();
    draw_chart(
        &opts.out,
        &ChartInfo {
            car: fc.car.name.clone(),
            reference_n: sw.reference.n,
            reference_substeps: sw.reference.substeps,
        },
        &rows,
    )?;

    let within = |budget: f64| {
        points
            .iter()
            .filter(|p| p.rms_mm <= budget)
            .min_by(|a, b| a.cost_us().total_cmp(&b.cost_us()))
    };
    // Errors against N at the default solver and skin settings.
    let by_n: Vec<&Point> = sw
        .ns
        .iter()
        .filter_map(|&n| {
            points.iter().find(|p| {
                p.sim.n == n
                    && p.sim.solver == DEFAULT_SIM.solver
                    && p.sim.substeps == DEFAULT_SIM.substeps
                    && p.skin == DEFAULT_SKIN
            })
        })
        .collect();
    let falls = by_n.windows(2).all(|w| w[1].rms_mm < w[0].rms_mm);
    let within_floor = by_n.iter().all(|p| p.rms_mm <= 1.5 * p.floor_mm);
    let pole = &reference.reports[1];
    let substeps_taken = &reference.substeps;
    Ok(json!({
        "experiment": "tradeoff",
        "mesh": fc.car.name,
        "mass_kg": mass,
        "vertices": nv,
        "quick": opts.quick,
        "reference": {
            "control_points": sw.reference.n,
            "substeps": sw.reference.substeps,
            "solver": "xpbd",
            "skin": "the run's own (alpha, k)",
            "convergence_check": "same N at twice the time resolution (substep floor and cap x2, stability and travel bounds x1/2)",
            "convergence_rms_mm": round(reference.convergence_rms_mm, 3),
            "converged": reference.converged(),
            "scenes": scenes.iter().zip(&reference.reports).zip(&reference.crush_m).zip(substeps_taken).map(|((((name, _), r), c), st)| json!({
                "scene": name,
                "residual_crush_m": round(f64::from(r.residual_crush_m), 4),
                "residual_crush_refined_m": round(f64::from(c.1), 4),
                "mean_substeps_per_tick": round(st.0, 1),
                "mean_substeps_per_tick_refined": round(st.1, 1),
                "largest_point_displacement_m": round(max_disp(r), 4),
                "clamped_points": r.clamped_points,
                "finite": r.finite,
            })).collect::<Vec<_>>(),
        },
        "pole_sane": pole.finite && pole.clamped_points == 0 && pole.residual_crush_m >= -0.005,
        "pole_reference_crush_m": round(f64::from(pole.residual_crush_m), 4),
        "pole_reference_clamped_points": pole.clamped_points,
        "best_rms_mm": round(points.iter().map(|p| p.rms_mm).fold(f64::INFINITY, f64::min), 3),
        "configurations": points.len(),
        "error_budget_mm": ERROR_BUDGET_MM,
        "cheapest_within_budget": within(ERROR_BUDGET_MM).map(Point::describe),
        "cheapest_within_5mm": within(5.0).map(Point::describe),
        "default": default.describe(),
        "default_rms_mm": round(default.rms_mm, 3),
        "default_max_mm": round(default.max_mm, 3),
        "default_cost_us": round(default.cost_us(), 2),
        "default_sim_error_mm": round(default.sim_err_mm, 3),
        "default_skin_floor_mm": round(default.floor_mm, 3),
        "rms_by_control_points": by_n.iter().map(|p| json!({
            "control_points": p.sim.n,
            "rms_mm": round(p.rms_mm, 3),
            "sim_error_mm": round(p.sim_err_mm, 3),
            "skin_floor_mm": round(p.floor_mm, 3),
            "over_floor": round(p.rms_mm / p.floor_mm.max(1e-9), 3),
            "cost_us": round(p.cost_us(), 2),
        })).collect::<Vec<_>>(),
        "skinned_error_falls_with_n": falls,
        "within_1_5x_floor_at_every_n": within_floor,
        "pareto_front": front.iter().map(|&i| points[i].describe()).collect::<Vec<_>>(),
    }))
}

/// One configuration as the chart shows it (a row of `tradeoff.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct ChartRow {
    /// Control points.
    pub n: u32,
    /// Solver name.
    pub solver: String,
    /// Substeps per tick (the floor).
    pub substeps: u32,
    /// Skin falloff power.
    pub alpha: f64,
    /// Skin influences per vertex (0: dense).
    pub k: u16,
    /// Cost per car per tick, µs.
    pub cost_us: f64,
    /// Skinned RMS error, mm.
    pub rms_mm: f64,
    /// On the Pareto front.
    pub pareto: bool,
    /// The default configuration.
    pub default: bool,
}

/// What the chart's title says about the run.
#[derive(Clone, Debug)]
pub struct ChartInfo {
    /// The car's name.
    pub car: String,
    /// The reference's control points.
    pub reference_n: u32,
    /// The reference's substeps.
    pub reference_substeps: u32,
}

impl ChartInfo {
    /// From the experiment's `summary.json`.
    pub fn from_summary(s: &Value) -> Self {
        Self {
            car: s["mesh"].as_str().unwrap_or("?").into(),
            reference_n: s["reference"]["control_points"].as_u64().unwrap_or(0) as u32,
            reference_substeps: s["reference"]["substeps"].as_u64().unwrap_or(0) as u32,
        }
    }
}

/// The rows of a `tradeoff.csv`.
pub fn chart_rows(t: &Table) -> Result<Vec<ChartRow>, LabError> {
    (0..t.len())
        .map(|i| {
            Ok(ChartRow {
                n: t.num(i, "control_points")? as u32,
                solver: t.text(i, "solver")?.into(),
                substeps: t.num(i, "substeps")? as u32,
                alpha: t.num(i, "alpha")?,
                k: t.num(i, "k")? as u16,
                cost_us: t.num(i, "cost_us")?,
                rms_mm: t.num(i, "rms_mm")?,
                pareto: t.flag(i, "pareto")?,
                default: t.flag(i, "default")?,
            })
        })
        .collect()
}

/// The chart of `rows` (what `dir/tradeoff.svg` holds): one colour per N,
/// the Pareto front as a line, the default configuration as a diamond,
/// the error budget ([`ERROR_BUDGET_MM`]) as a dashed line.
pub fn plot(info: &ChartInfo, rows: &[ChartRow]) -> Plot {
    let mut ns: Vec<u32> = rows.iter().map(|r| r.n).collect();
    ns.sort_unstable();
    ns.dedup();
    let at = |r: &ChartRow| (r.cost_us, r.rms_mm.max(1e-3));
    let mut series: Vec<Series> = ns
        .iter()
        .map(|&n| Series {
            label: format!("N = {n}"),
            points: rows.iter().filter(|r| r.n == n).map(at).collect(),
            style: Style::Markers,
        })
        .collect();
    let mut front: Vec<&ChartRow> = rows.iter().filter(|r| r.pareto).collect();
    front.sort_by(|a, b| a.cost_us.total_cmp(&b.cost_us));
    series.push(Series {
        label: "Pareto front (nothing both cheaper and more accurate)".into(),
        points: front.into_iter().map(at).collect(),
        style: Style::Line,
    });
    let mut plot = Plot::new(
        Axes {
            title: format!(
                "Skinned error vs cost ({}, wall + pole at 50 km/h; reference N = {}, {} substeps)",
                info.car, info.reference_n, info.reference_substeps
            ),
            x_label: "cost per car per tick, µs (simulation + skin rebuilds, log)".into(),
            y_label: "RMS vertex error vs reference, mm (log)".into(),
            log_x: true,
            log_y: true,
        },
        series,
    );
    plot.ref_lines.push(RefLine {
        label: format!("error budget {ERROR_BUDGET_MM} mm"),
        y: ERROR_BUDGET_MM,
    });
    if let Some(d) = rows.iter().find(|r| r.default) {
        plot.marks.push(Mark {
            tag: format!("default ({:.0} mm)", d.rms_mm),
            label: format!(
                "default: N = {}, {}, {} substeps, alpha {}, k {}: {:.1} mm at {} µs",
                d.n,
                d.solver.to_uppercase(),
                d.substeps,
                d.alpha,
                d.k,
                d.rms_mm,
                chart::format_tick(d.cost_us)
            ),
            point: at(d),
        });
    }
    plot
}

/// Writes `dir/tradeoff.svg` ([`plot`]).
pub fn draw_chart(
    dir: &std::path::Path,
    info: &ChartInfo,
    rows: &[ChartRow],
) -> Result<(), LabError> {
    chart::xy(&dir.join("tradeoff.svg"), &plot(info, rows))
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
pub fn max_disp(r: &CrashReport) -> f64 {
    r.damage
        .iter()
        .map(|q| f64::from(q.to_metres().length()))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(n: u32, cost_us: f64, rms_mm: f64, pareto: bool, default: bool) -> ChartRow {
        ChartRow {
            n,
            solver: "xpbd".into(),
            substeps: 4,
            alpha: 4.0,
            k: 8,
            cost_us,
            rms_mm,
            pareto,
            default,
        }
    }

    #[test]
    fn only_runs_with_the_same_key_share_their_lowest_time() {
        // (N, solver, digest, measured, shared)
        let mut runs = vec![
            (60, "xpbd", 7, 440.0, 0.0),
            (60, "xpbd", 7, 2339.0, 0.0),
            (60, "pbd", 7, 300.0, 0.0),
            (60, "xpbd", 8, 900.0, 0.0),
        ];
        share_lowest(&mut runs, |r| (r.0, r.1, r.2), |r| r.3, |r, us| r.4 = us);
        let shared: Vec<f64> = runs.iter().map(|r| r.4).collect();
        assert_eq!(shared, [440.0, 440.0, 300.0, 900.0]);
    }

    #[test]
    fn chart_marks_the_default_and_the_budget() {
        let info = ChartInfo {
            car: "c".into(),
            reference_n: 250,
            reference_substeps: 32,
        };
        let rows = [
            row(120, 5000.0, 60.0, true, false),
            row(12, 100.0, 70.0, true, false),
            row(60, 1000.0, 63.3, false, true),
        ];
        let p = plot(&info, &rows);
        assert_eq!(p.ref_lines.len(), 1);
        assert_eq!(p.ref_lines[0].y, ERROR_BUDGET_MM);
        assert_eq!(p.marks.len(), 1);
        assert_eq!(p.marks[0].point, (1000.0, 63.3));
        assert!(p.marks[0]
            .label
            .starts_with("default: N = 60, XPBD, 4 substeps"));
        let front = p
            .series
            .iter()
            .find(|s| s.label.starts_with("Pareto"))
            .map(|s| s.points.clone());
        assert_eq!(
            front,
            Some(vec![(100.0, 70.0), (5000.0, 60.0)]),
            "front by cost"
        );
        let labels: Vec<&str> = p.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels[..3], ["N = 12", "N = 60", "N = 120"]);
    }
}
