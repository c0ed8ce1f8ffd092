//! Experiment `crush`: the crash targets of issue 7 on every car, with one
//! material table (the core's `MaterialTable::default()`; nothing is tuned
//! per car).
//!
//! Per car (the embedded default car and every cached Trigger Rally car, or
//! `--mesh` alone), head-on into the rigid full-width wall, at the car's own
//! mass (its `.vehicle` file's), N = 60, the default solver:
//! - residual crush against impact speed and Campbell's (1974) line
//!   `V = b0 + b1 C` over 10..100 km/h (b0, b1, R²);
//! - crush at 5, 56 and 100 km/h; monotonic over 10..100 km/h;
//! - NaN, points at the deviation clamp, largest roll/pitch (also at 150,
//!   200 and 300 km/h in the full run);
//! - crush and peak deceleration at 56 km/h across N = 24, 60, 250, 1000
//!   (4 substeps) and across substeps 4, 8, 16, 32 (N = 60);
//! - the same N = 60 crash with the same control points numbered in
//!   [`RELABEL_SEEDS`]'s orders (`CarModel::relabeled`): how much of the
//!   spread comes from the numbering, which decides how each prism of the
//!   shell is split into tetrahedra (reported, not a target of issue 7);
//! - in the full run, crush and peak deceleration at 56 km/h over
//!   [`SWEEP_NS`] (4 substeps), charted against N with the renumbered runs
//!   (`crush_lod.svg`): how the crush moves between the target's four N
//!   (reported, not a target);
//! - `meets_targets`: every target below holds.
//!
//! Targets: crush strictly rising over 10..100 km/h; largest permanent
//! displacement at 5 km/h <= 1 mm; R² >= 0.95 and b0 in 5..12 km/h;
//! 0.35..0.75 m at 56 km/h; no NaN; no point at the clamp below 100 km/h;
//! roll/pitch < 45°; crush at 56 km/h within ±5 % of the N = 60, 4-substep
//! run across N and substeps, peak deceleration within ±10 %.

use crumple_shared::mesh::RenderMesh;
use std::sync::Arc;

use crumple_shared::control::ShellSplit;
use crumple_shared::rng::SplitMix64;
use crumple_shared::scenario::{
    crash_model, run_crash, run_crash_of, run_rebound, CrashConfig, CrashReport, Rebound,
};
use crumple_shared::solver::{MaterialTable, SimParams};
use crumple_shared::world::WorldError;
use serde_json::{json, Value};

use crate::chart::{self, Axes, Plot, Series, Style};
use crate::fit::{self, LineFit};
use crate::fleet::{self, FleetCar};
use crate::output::{self, f, round, Csv};
use crate::{progress, scene, LabError, RunOptions};

/// Crush below this (m) counts as none for the fit.
pub const CRUSH_EPS_M: f32 = 0.001;
/// Campbell's b0 band, km/h.
pub const B0_KMH: (f64, f64) = (5.0, 12.0);
/// Least R² of the fit.
pub const MIN_R2: f64 = 0.95;
/// Residual crush band at 56 km/h, m.
pub const CRUSH_56_M: (f32, f32) = (0.35, 0.75);
/// Largest permanent displacement at 5 km/h, m.
pub const MAX_DISP_5_M: f32 = 0.001;
/// Largest roll or pitch, degrees.
pub const MAX_TILT_DEG: f32 = 45.0;
/// Spread of crush at 56 km/h across N and substeps (fraction).
pub const CRUSH_SPREAD: f64 = 0.05;
/// Spread of peak deceleration across N and substeps (fraction).
pub const DECEL_SPREAD: f64 = 0.10;

/// Levels of detail of the consistency check.
pub const LOD_NS: [u32; 4] = [24, 60, 250, 1000];
/// Substeps of the consistency check (at N = 60).
pub const SUBSTEPS: [u32; 4] = [4, 8, 16, 32];
/// Levels of detail of the full run's sweep of the crush at 56 km/h.
pub const SWEEP_NS: [u32; 17] = [
    20, 24, 30, 36, 40, 48, 54, 60, 66, 72, 80, 90, 100, 120, 150, 200, 250,
];
/// Seeds of the renumberings of the N = 60 control points.
pub const RELABEL_SEEDS: [u64; 4] = [1, 2, 3, 4];

/// One crash of the sweep.
#[derive(Clone, Debug)]
pub struct Run {
    /// Impact speed, km/h.
    pub speed_kmh: f32,
    /// Control points.
    pub n: u32,
    /// Substeps per tick requested (a floor: the world takes more where its
    /// stability or travel bound asks).
    pub substeps: u32,
    /// Mean substeps per deforming tick actually taken.
    pub substeps_taken: f64,
    /// The report.
    pub report: CrashReport,
}

/// Crush figures of one car.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Runs at N = 60, 4 substeps, by speed.
    pub runs: Vec<(f32, CrashReport)>,
    /// Runs at 56 km/h over N and substeps (including N = 60, 4 substeps).
    pub consistency: Vec<Run>,
    /// Runs at 56 km/h, N = 60, 4 substeps, the points renumbered by each
    /// of [`RELABEL_SEEDS`] ([`relabeled_runs`]; left empty by
    /// [`curve_with`], which `crush-search` calls per candidate table).
    pub relabeled: Vec<CrashReport>,
    /// How the car leaves the wall at each speed of the sweep, N = 60
    /// ([`rebounds`]; left empty by [`curve_with`]).
    pub rebounds: Vec<(f32, Rebound)>,
    /// The fit `V = b0 + b1 C` over 10..100 km/h (km/h, km/h per m).
    pub fit: Option<LineFit>,
}

impl Curve {
    fn at(&self, kmh: f32) -> Option<&CrashReport> {
        self.runs.iter().find(|(v, _)| *v == kmh).map(|(_, r)| r)
    }

    /// Residual crush at a speed of the sweep.
    pub fn crush_at(&self, kmh: f32) -> Option<f32> {
        self.at(kmh).map(|r| r.residual_crush_m)
    }

    /// The share of the dynamic (peak) crush at a speed of the sweep that
    /// springs back: `(peak - residual) / peak`.
    pub fn spring_back_share_at(&self, kmh: f32) -> Option<f64> {
        let r = self.at(kmh)?;
        let peak = f64::from(r.peak_crush_m);
        (peak > 1e-6).then(|| (peak - f64::from(r.residual_crush_m)) / peak)
    }

    /// The coefficient of restitution at a speed of the sweep (`None` where
    /// the car was still touching the wall after the impact phase).
    pub fn restitution_at(&self, kmh: f32) -> Option<f32> {
        self.rebounds
            .iter()
            .find(|(v, _)| *v == kmh)
            .and_then(|(_, r)| r.restitution())
    }

    /// Largest permanent point displacement at a speed, m.
    pub fn max_disp_at(&self, kmh: f32) -> Option<f32> {
        self.at(kmh).map(|r| r.max_displacement_m)
    }

    /// Whether crush strictly increases over the sweep's speeds in 10..=100.
    pub fn monotonic(&self) -> bool {
        let c: Vec<f32> = self
            .runs
            .iter()
            .filter(|(v, _)| (10.0..=100.0).contains(v))
            .map(|(_, r)| r.residual_crush_m)
            .collect();
        c.len() >= 2 && c.windows(2).all(|w| w[1] > w[0])
    }

    /// Whether every run stayed finite.
    pub fn finite(&self) -> bool {
        self.runs.iter().all(|(_, r)| r.finite) && self.consistency.iter().all(|r| r.report.finite)
    }

    /// Largest number of clamped points at a speed below 100 km/h.
    pub fn clamped_below_100(&self) -> u32 {
        self.runs
            .iter()
            .filter(|(v, _)| *v < 100.0)
            .map(|(_, r)| r.clamped_points)
            .max()
            .unwrap_or(0)
    }

    /// Largest roll/pitch over every speed, degrees.
    pub fn max_tilt_deg(&self) -> f32 {
        self.runs
            .iter()
            .map(|(_, r)| r.max_roll_pitch_deg)
            .fold(0.0, f32::max)
    }

    /// Largest relative deviation of a figure from the N = 60, 4-substep
    /// run, over the runs that `pick` selects.
    fn spread(&self, pick: impl Fn(&Run) -> bool, fig: impl Fn(&CrashReport) -> f32) -> f64 {
        let runs = self.consistency.iter().filter(|r| pick(r));
        self.deviation_from_base(runs.map(|r| &r.report), fig)
    }

    /// The 56 km/h consistency run at `n` control points and `substeps`.
    fn run_at(&self, n: u32, substeps: u32) -> Option<&Run> {
        self.consistency
            .iter()
            .find(|r| r.n == n && r.substeps == substeps)
    }

    /// Largest relative deviation of `fig` over `reports` from the N = 60,
    /// 4-substep run's.
    fn deviation_from_base<'a>(
        &self,
        reports: impl Iterator<Item = &'a CrashReport>,
        fig: impl Fn(&CrashReport) -> f32,
    ) -> f64 {
        let Some(base) = self.run_at(60, 4) else {
            return f64::NAN;
        };
        let b = f64::from(fig(&base.report));
        if b.abs() < 1e-9 {
            return f64::INFINITY;
        }
        reports
            .map(|r| ((f64::from(fig(r)) - b) / b).abs())
            .fold(0.0, f64::max)
    }

    /// Crush spread over the renumberings (N = 60).
    pub fn label_crush_spread(&self) -> f64 {
        self.deviation_from_base(self.relabeled.iter(), |r| r.residual_crush_m)
    }

    /// `fig` at 56 km/h at every N of [`LOD_NS`] (4 substeps), rounded to
    /// `digits` (`None` where a run is missing).
    fn by_n(&self, fig: impl Fn(&CrashReport) -> f32, digits: i32) -> Vec<Option<Value>> {
        LOD_NS
            .iter()
            .map(|&n| {
                self.run_at(n, 4)
                    .map(|r| round(f64::from(fig(&r.report)), digits))
            })
            .collect()
    }

    /// Peak-deceleration spread over the renumberings (N = 60).
    pub fn label_decel_spread(&self) -> f64 {
        self.deviation_from_base(self.relabeled.iter(), |r| r.peak_decel_g)
    }

    /// Crush spread across N (4 substeps).
    pub fn lod_crush_spread(&self) -> f64 {
        self.spread(|r| r.substeps == 4, |r| r.residual_crush_m)
    }

    /// Dynamic (peak) crush spread across N (4 substeps); reported, not a
    /// target.
    pub fn lod_peak_crush_spread(&self) -> f64 {
        self.spread(|r| r.substeps == 4, |r| r.peak_crush_m)
    }

    /// Crush spread across substeps (N = 60).
    pub fn substep_crush_spread(&self) -> f64 {
        self.spread(|r| r.n == 60, |r| r.residual_crush_m)
    }

    /// Peak-deceleration spread across N and substeps.
    pub fn decel_spread(&self) -> f64 {
        self.spread(|_| true, |r| r.peak_decel_g)
    }

    fn fit_ok(&self) -> bool {
        self.fit
            .is_some_and(|l| (B0_KMH.0..=B0_KMH.1).contains(&l.b0) && l.r2 >= MIN_R2)
    }

    /// The targets with whether each holds, in a fixed order.
    pub fn checks(&self) -> Vec<(&'static str, bool)> {
        vec![
            ("monotonic_10_to_100", self.monotonic()),
            (
                "max_disp_5_kmh_le_1mm",
                self.max_disp_at(5.0).is_some_and(|d| d <= MAX_DISP_5_M),
            ),
            ("campbell_r2_b0", self.fit_ok()),
            (
                "crush_56_in_band",
                self.crush_at(56.0)
                    .is_some_and(|c| (CRUSH_56_M.0..=CRUSH_56_M.1).contains(&c)),
            ),
            ("finite", self.finite()),
            ("no_clamp_below_100", self.clamped_below_100() == 0),
            ("roll_pitch_below_45", self.max_tilt_deg() < MAX_TILT_DEG),
            ("lod_crush_5pct", self.lod_crush_spread() <= CRUSH_SPREAD),
            (
                "substep_crush_5pct",
                self.substep_crush_spread() <= CRUSH_SPREAD,
            ),
            ("decel_10pct", self.decel_spread() <= DECEL_SPREAD),
        ]
    }

    /// Whether every target holds.
    pub fn meets_targets(&self) -> bool {
        self.checks().iter().all(|(_, ok)| *ok)
    }

    fn summary(&self, name: &str, mass_kg: f32) -> Value {
        let failing: Vec<&str> = self
            .checks()
            .iter()
            .filter(|(_, ok)| !ok)
            .map(|(k, _)| *k)
            .collect();
        let c = |v: f32| self.crush_at(v).map(|c| round(f64::from(c), 4));
        json!({
            "car": name,
            "mass_kg": mass_kg,
            "b0_kmh": self.fit.map(|l| round(l.b0, 2)),
            "b1_kmh_per_m": self.fit.map(|l| round(l.b1, 2)),
            "r2": self.fit.map(|l| round(l.r2, 4)),
            "crush_at_5_kmh_m": c(5.0),
            "crush_at_56_kmh_m": c(56.0),
            "crush_at_100_kmh_m": c(100.0),
            "peak_crush_at_56_kmh_m": self.at(56.0).map(|r| round(f64::from(r.peak_crush_m), 4)),
            "spring_back_share_at_56": self.spring_back_share_at(56.0).map(|x| round(x, 3)),
            "restitution_at_5_kmh": self.restitution_at(5.0).map(|e| round(f64::from(e), 3)),
            "restitution_at_56_kmh": self.restitution_at(56.0).map(|e| round(f64::from(e), 3)),
            "max_disp_at_5_kmh_m": self.max_disp_at(5.0).map(|c| round(f64::from(c), 5)),
            "monotonic_10_to_100": self.monotonic(),
            "finite": self.finite(),
            "clamped_points_below_100_kmh": self.clamped_below_100(),
            "max_roll_pitch_deg": round(f64::from(self.max_tilt_deg()), 1),
            "lod_crush_spread": round(self.lod_crush_spread(), 4),
            "substep_crush_spread": round(self.substep_crush_spread(), 4),
            "decel_spread": round(self.decel_spread(), 4),
            "label_crush_spread": round(self.label_crush_spread(), 4),
            "label_decel_spread": round(self.label_decel_spread(), 4),
            "crush_56_relabeled": self.relabeled.iter()
                .map(|r| round(f64::from(r.residual_crush_m), 4)).collect::<Vec<_>>(),
            "crush_56_by_n": self.by_n(|r| r.residual_crush_m, 4),
            "peak_crush_56_by_n": self.by_n(|r| r.peak_crush_m, 4),
            "lod_peak_crush_spread": round(self.lod_peak_crush_spread(), 4),
            "peak_decel_56_by_n": self.by_n(|r| r.peak_decel_g, 2),
            "contact_points_56_by_n": self.by_n(|r| r.peak_contact_points, 1),
            "crush_56_by_substeps": SUBSTEPS.iter().map(|&s| {
                self.run_at(60, s).map(|r| round(f64::from(r.report.residual_crush_m), 4))
            }).collect::<Vec<_>>(),
            "substeps_taken_at_56": SUBSTEPS.iter().map(|&s| {
                self.run_at(60, s).map(|r| round(r.substeps_taken, 1))
            }).collect::<Vec<_>>(),
            "failing": failing,
            "meets_targets": self.meets_targets(),
        })
    }
}

/// The crash scene at `speed_kmh` of a car of `mass_kg` at `n` control
/// points and `substeps`, with `base`'s materials and shell split.
fn config(speed_kmh: f32, mass_kg: f32, n: u32, substeps: u32, base: &CrashConfig) -> CrashConfig {
    CrashConfig {
        speed_kmh,
        mass_kg,
        control_points: n,
        sim: SimParams {
            substeps,
            ..base.sim
        },
        ..base.clone()
    }
}

/// Runs one car: the speed sweep at N = 60 and the consistency runs at
/// 56 km/h over `ns` and `substeps`.
pub fn curve(
    mesh: &RenderMesh,
    mass_kg: f32,
    speeds: &[f32],
    ns: &[u32],
    substeps: &[u32],
    tick: &mut dyn FnMut(),
) -> Result<Curve, LabError> {
    curve_with(
        mesh,
        mass_kg,
        &CrashConfig::default(),
        speeds,
        ns,
        substeps,
        tick,
    )
}

/// [`curve`] with `base`'s materials and shell split.
pub fn curve_with(
    mesh: &RenderMesh,
    mass_kg: f32,
    base: &CrashConfig,
    speeds: &[f32],
    ns: &[u32],
    substeps: &[u32],
    tick: &mut dyn FnMut(),
) -> Result<Curve, LabError> {
    let runs = per_speed(mesh, mass_kg, base, speeds, tick, run_crash)?;
    let mut consistency = Vec::new();
    let mut add = |n: u32, s: u32, consistency: &mut Vec<Run>| -> Result<(), LabError> {
        if consistency
            .iter()
            .any(|r: &Run| r.n == n && r.substeps == s)
        {
            return Ok(());
        }
        let (report, t) = scene::run_timed(mesh, &config(56.0, mass_kg, n, s, base))?;
        consistency.push(Run {
            speed_kmh: 56.0,
            n,
            substeps: s,
            substeps_taken: t.mean_substeps(),
            report,
        });
        tick();
        Ok(())
    };
    for &n in ns {
        add(n, 4, &mut consistency)?;
    }
    for &s in substeps {
        add(60, s, &mut consistency)?;
    }
    let pts: Vec<(f64, f64)> = runs
        .iter()
        .filter(|(v, r)| (10.0..=100.0).contains(v) && r.residual_crush_m > CRUSH_EPS_M)
        .map(|(v, r)| (f64::from(r.residual_crush_m), f64::from(*v)))
        .collect();
    Ok(Curve {
        fit: fit::line(&pts),
        runs,
        consistency,
        relabeled: Vec::new(),
        rebounds: Vec::new(),
    })
}

/// The rebound at every speed of `speeds` (N = 60, 4 substeps;
/// `scenario::run_rebound`), for [`Curve::rebounds`].
pub fn rebounds(
    mesh: &RenderMesh,
    mass_kg: f32,
    base: &CrashConfig,
    speeds: &[f32],
    tick: &mut dyn FnMut(),
) -> Result<Vec<(f32, Rebound)>, LabError> {
    per_speed(mesh, mass_kg, base, speeds, tick, run_rebound)
}

/// `scene` at every speed of `speeds` (N = 60, 4 substeps), `tick` after
/// each.
fn per_speed<T>(
    mesh: &RenderMesh,
    mass_kg: f32,
    base: &CrashConfig,
    speeds: &[f32],
    tick: &mut dyn FnMut(),
    scene: fn(&RenderMesh, &CrashConfig) -> Result<T, WorldError>,
) -> Result<Vec<(f32, T)>, LabError> {
    let mut out = Vec::with_capacity(speeds.len());
    for &v in speeds {
        out.push((v, scene(mesh, &config(v, mass_kg, 60, 4, base))?));
        tick();
    }
    Ok(out)
}

/// The crash at 56 km/h, N = 60, 4 substeps, with the points renumbered by
/// each of [`RELABEL_SEEDS`] (for [`Curve::relabeled`]).
pub fn relabeled_runs(
    mesh: &RenderMesh,
    mass_kg: f32,
    base: &CrashConfig,
    tick: &mut dyn FnMut(),
) -> Result<Vec<CrashReport>, LabError> {
    let cfg = config(56.0, mass_kg, 60, 4, base);
    let model = crash_model(mesh, &cfg)?;
    let mut out = Vec::with_capacity(RELABEL_SEEDS.len());
    for seed in RELABEL_SEEDS {
        let order = SplitMix64::new(seed).permutation(model.control.len() as u32);
        out.push(run_crash_of(Arc::new(model.relabeled(&order)?), &cfg)?);
        tick();
    }
    Ok(out)
}

/// Crush and peak deceleration at 56 km/h (4 substeps) at every N of `ns`,
/// reusing the curve's runs at those N.
pub fn lod_sweep(
    mesh: &RenderMesh,
    mass_kg: f32,
    base: &CrashConfig,
    curve: &Curve,
    ns: &[u32],
    tick: &mut dyn FnMut(),
) -> Result<Vec<(u32, CrashReport)>, LabError> {
    let mut out = Vec::with_capacity(ns.len());
    for &n in ns {
        let report = match curve.run_at(n, 4) {
            Some(r) => r.report.clone(),
            None => run_crash(mesh, &config(56.0, mass_kg, n, 4, base))?,
        };
        out.push((n, report));
        tick();
    }
    Ok(out)
}

/// Largest minus smallest of the crushes `c`, over their mean.
pub fn sweep_range(c: &[f64]) -> f64 {
    let (lo, hi) = c
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    let mean = c.iter().sum::<f64>() / c.len().max(1) as f64;
    if c.is_empty() || mean.abs() < 1e-9 {
        f64::NAN
    } else {
        (hi - lo) / mean
    }
}

/// Speeds of the sweep.
pub fn speeds(quick: bool) -> Vec<f32> {
    if quick {
        vec![5.0, 10.0, 30.0, 56.0, 80.0, 100.0]
    } else {
        let mut s: Vec<f32> = (1..=10).map(|i| i as f32 * 10.0).collect();
        s.extend([5.0, 56.0, 150.0, 200.0, 300.0]);
        s.sort_by(f32::total_cmp);
        s
    }
}

/// Runs the experiment, the cars' shells split as `split` says, and
/// returns its summary.
pub fn run(opts: &RunOptions, split: ShellSplit) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let cars = fleet::fleet(opts)?;
    let speeds = speeds(opts.quick);
    let (ns, subs): (&[u32], &[u32]) = if opts.quick {
        (&[24, 60, 250], &[4, 16])
    } else {
        (&LOD_NS, &SUBSTEPS)
    };
    let sweep_ns: &[u32] = if opts.quick { &[] } else { &SWEEP_NS };
    let per_car =
        2 * speeds.len() + ns.len() + subs.len() - 1 + RELABEL_SEEDS.len() + sweep_ns.len();
    let pb = progress::bar((cars.len() * per_car) as u64, "crush");
    let mut curves: Vec<(&FleetCar, Curve)> = Vec::new();
    let mut sweeps = Vec::new();
    let base = CrashConfig {
        split,
        ..CrashConfig::default()
    };
    for c in &cars {
        let (mesh, mass) = (&c.car.mesh, c.mass_kg);
        let mut curve = curve_with(mesh, mass, &base, &speeds, ns, subs, &mut || pb.inc(1))?;
        curve.relabeled = relabeled_runs(mesh, mass, &base, &mut || pb.inc(1))?;
        curve.rebounds = rebounds(mesh, mass, &base, &speeds, &mut || pb.inc(1))?;
        sweeps.push(lod_sweep(mesh, mass, &base, &curve, sweep_ns, &mut || {
            pb.inc(1)
        })?);
        curves.push((c, curve));
    }
    pb.finish_and_clear();

    let mut table = Csv::new(&[
        "car",
        "mass_kg",
        "speed_kmh",
        "residual_crush_m",
        "peak_crush_m",
        "front_displacement_m",
        "rear_displacement_m",
        "peak_decel_g",
        "max_point_displacement_m",
        "clamped_points",
        "max_roll_pitch_deg",
        "max_energy_ratio",
        "rebound_speed_ratio",
        "restitution",
        "finite",
    ]);
    let mut consistency = Csv::new(&[
        "car",
        "speed_kmh",
        "control_points",
        "substeps",
        "mean_substeps_taken",
        "residual_crush_m",
        "peak_crush_m",
        "peak_decel_g",
        "peak_contact_points",
        "clamped_points",
        "finite",
    ]);
    for (c, curve) in &curves {
        for (v, r) in &curve.runs {
            table.row(&[
                c.car.name.clone(),
                c.mass_kg.to_string(),
                v.to_string(),
                f(f64::from(r.residual_crush_m)),
                f(f64::from(r.peak_crush_m)),
                f(f64::from(r.front_displacement_m)),
                f(f64::from(r.rear_displacement_m)),
                f(f64::from(r.peak_decel_g)),
                f(f64::from(r.max_displacement_m)),
                r.clamped_points.to_string(),
                f(f64::from(r.max_roll_pitch_deg)),
                f(f64::from(r.max_energy_ratio)),
                f(f64::from(r.rebound_speed_ratio)),
                curve
                    .restitution_at(*v)
                    .map_or(String::new(), |e| f(f64::from(e))),
                r.finite.to_string(),
            ]);
        }
        for r in &curve.consistency {
            consistency.row(&[
                c.car.name.clone(),
                r.speed_kmh.to_string(),
                r.n.to_string(),
                r.substeps.to_string(),
                f(r.substeps_taken),
                f(f64::from(r.report.residual_crush_m)),
                f(f64::from(r.report.peak_crush_m)),
                f(f64::from(r.report.peak_decel_g)),
                f(f64::from(r.report.peak_contact_points)),
                r.report.clamped_points.to_string(),
                r.report.finite.to_string(),
            ]);
        }
    }
    table.write(&opts.out, "crush.csv")?;
    consistency.write(&opts.out, "crush_consistency.csv")?;
    let mut lod = Csv::new(&[
        "car",
        "control_points",
        "residual_crush_m",
        "peak_crush_m",
        "peak_decel_g",
    ]);
    for ((c, _), sweep) in curves.iter().zip(&sweeps) {
        for (n, r) in sweep {
            lod.row(&[
                c.car.name.clone(),
                n.to_string(),
                f(f64::from(r.residual_crush_m)),
                f(f64::from(r.peak_crush_m)),
                f(f64::from(r.peak_decel_g)),
            ]);
        }
    }
    let lod_csv = if sweep_ns.is_empty() {
        None
    } else {
        Some(lod.write(&opts.out, "crush_lod.csv")?)
    };

    let chart_curves: Vec<ChartCurve> = curves
        .iter()
        .map(|(c, curve)| ChartCurve {
            car: c.car.name.clone(),
            fit: curve.fit.map(|l| (l.b0, l.b1, l.r2)),
            points: curve
                .runs
                .iter()
                .map(|(v, r)| (f64::from(*v), f64::from(r.residual_crush_m)))
                .collect(),
        })
        .collect();
    draw_chart(&opts.out, &chart_curves)?;

    let summaries: Vec<Value> = curves
        .iter()
        .zip(&sweeps)
        .map(|((c, curve), sweep)| {
            let mut v = curve.summary(&c.car.name, c.mass_kg);
            if let (Value::Object(o), false) = (&mut v, sweep.is_empty()) {
                let range = |fig: fn(&CrashReport) -> f32| {
                    let c: Vec<f64> = sweep.iter().map(|(_, r)| f64::from(fig(r))).collect();
                    json!(round(sweep_range(&c), 4))
                };
                o.insert("sweep_crush_range".into(), range(|r| r.residual_crush_m));
                o.insert("sweep_peak_crush_range".into(), range(|r| r.peak_crush_m));
                o.insert(
                    "crush_56_sweep".into(),
                    json!(sweep
                        .iter()
                        .map(|(n, r)| (n, round(f64::from(r.residual_crush_m), 4)))
                        .collect::<Vec<_>>()),
                );
            }
            v
        })
        .collect();
    let all_meet = curves.iter().all(|(_, c)| c.meets_targets());
    let first = summaries.first().cloned().unwrap_or(Value::Null);
    let mut out = json!({
        "experiment": "crush",
        "mesh": cars.first().map(|c| c.car.name.clone()),
        "quick": opts.quick,
        "cars": cars.len(),
        "speeds_kmh": speeds,
        "materials": serde_json::to_value(MaterialTable::default()).unwrap_or(Value::Null),
        "split": serde_json::to_value(split).unwrap_or(Value::Null),
        "per_car": summaries,
        "cars_meeting_targets": curves.iter().filter(|(_, c)| c.meets_targets()).count(),
        "all_meet_targets": all_meet,
        "crush_m": curves.first().map(|(_, c)| c.runs.iter().map(|(_, r)| round(f64::from(r.residual_crush_m), 4)).collect::<Vec<_>>()),
    });
    // The headline keys are the first car's figures.
    if let (Value::Object(o), Value::Object(r)) = (&mut out, first) {
        for (k, v) in r {
            o.entry(k).or_insert(v);
        }
    }
    // Drawn from what was saved, as `crumple-lab charts` redraws it.
    if let Some(csv) = lod_csv {
        draw_lod_chart(
            &opts.out,
            &lod_rows(&output::Table::read(&csv)?)?,
            &relabeled_of(&out),
        )?;
    }
    Ok(out)
}

/// One car's crush curve as the chart shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct ChartCurve {
    /// The car.
    pub car: String,
    /// Its Campbell fit `(b0 km/h, b1 km/h per m, R²)`.
    pub fit: Option<(f64, f64, f64)>,
    /// `(speed km/h, residual crush m)` per run.
    pub points: Vec<(f64, f64)>,
}

/// The curves of a `crush.csv` (columns `car`, `speed_kmh`,
/// `residual_crush_m`), with the fits of its `summary.json` (`per_car`).
pub fn chart_curves(t: &output::Table, summary: &Value) -> Result<Vec<ChartCurve>, LabError> {
    let mut out: Vec<ChartCurve> = Vec::new();
    for i in 0..t.len() {
        let car = t.text(i, "car")?;
        let p = (t.num(i, "speed_kmh")?, t.num(i, "residual_crush_m")?);
        match out.iter_mut().find(|c| c.car == car) {
            Some(c) => c.points.push(p),
            None => {
                let fit = summary["per_car"]
                    .as_array()
                    .and_then(|a| a.iter().find(|c| c["car"] == car))
                    .and_then(|c| {
                        Some((
                            c["b0_kmh"].as_f64()?,
                            c["b1_kmh_per_m"].as_f64()?,
                            c["r2"].as_f64()?,
                        ))
                    });
                out.push(ChartCurve {
                    car: car.into(),
                    fit,
                    points: vec![p],
                });
            }
        }
    }
    Ok(out)
}

/// Curves whose crush differs by at most this at every speed are drawn as
/// one, m (two damage quanta of 2^-10 m: less than a pixel on the chart).
pub const ALIKE_M: f64 = 0.002;

/// The crush chart: speed against residual crush per car up to 100 km/h
/// (as Campbell plots it), cars whose curves are alike ([`ALIKE_M`]; the
/// same body in several Trigger Rally variants) drawn once with their names
/// joined and the first one's fit, and the target band at 56 km/h.
pub fn plot(curves: &[ChartCurve]) -> Plot {
    let series: Vec<Series> = curves
        .iter()
        .map(|c| Series {
            label: match c.fit {
                Some((b0, b1, r2)) => format!("{}: b0 {b0:.1}, b1 {b1:.0}, R² {r2:.2}", c.car),
                None => c.car.clone(),
            },
            points: c
                .points
                .iter()
                .filter(|(v, _)| *v <= 100.0)
                .map(|&(v, crush)| (crush, v))
                .collect(),
            style: Style::Line,
        })
        .collect();
    let mut series = chart::merge_alike(series, (ALIKE_M, 0.0), |labels| {
        let names: Vec<&str> = labels
            .iter()
            .map(|l| l.split_once(": ").map_or(l.as_str(), |(n, _)| n))
            .collect();
        let fit = labels
            .first()
            .and_then(|l| l.split_once(": "))
            .map_or(String::new(), |(_, f)| format!(": {f}"));
        format!(
            "{} (within {} mm){fit}",
            names.join(" ≈ "),
            ALIKE_M * 1000.0
        )
    });
    series.push(Series {
        label: format!("target at 56 km/h: {}-{} m", CRUSH_56_M.0, CRUSH_56_M.1),
        points: vec![
            (f64::from(CRUSH_56_M.0), 56.0),
            (f64::from(CRUSH_56_M.1), 56.0),
        ],
        style: Style::Dashed,
    });
    Plot::new(
        Axes {
            title: "Impact speed vs residual crush, rigid wall, one material table".into(),
            x_label: "residual crush C, m".into(),
            y_label: "impact speed V, km/h".into(),
            log_x: false,
            log_y: false,
        },
        series,
    )
}

/// Writes `dir/crush.svg` ([`plot`]).
pub fn draw_chart(dir: &std::path::Path, curves: &[ChartCurve]) -> Result<(), LabError> {
    chart::xy(&dir.join("crush.svg"), &plot(curves))
}

/// One row of `crush_lod.csv`: a car's crush at 56 km/h at one N.
#[derive(Clone, Debug, PartialEq)]
pub struct LodRow {
    /// The car.
    pub car: String,
    /// Control points.
    pub n: u32,
    /// Residual crush, m.
    pub crush_m: f64,
}

/// The rows of a `crush_lod.csv`.
pub fn lod_rows(t: &output::Table) -> Result<Vec<LodRow>, LabError> {
    (0..t.len())
        .map(|i| {
            Ok(LodRow {
                car: t.text(i, "car")?.into(),
                n: t.num(i, "control_points")? as u32,
                crush_m: t.num(i, "residual_crush_m")?,
            })
        })
        .collect()
}

/// The renumbered N = 60 crushes of a crush summary, per car.
pub fn relabeled_of(summary: &Value) -> Vec<(String, Vec<f64>)> {
    summary["per_car"]
        .as_array()
        .map(|cars| {
            cars.iter()
                .map(|c| {
                    let crush = c["crush_56_relabeled"]
                        .as_array()
                        .cloned()
                        .unwrap_or_default();
                    (
                        c["car"].as_str().unwrap_or_default().to_owned(),
                        crush.iter().filter_map(Value::as_f64).collect(),
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Crush at 56 km/h against N per car (cars alike within [`ALIKE_M`] drawn
/// once), the N = 60 runs of every car with its points renumbered as
/// markers, and the target's ±5 % band around the default car's N = 60
/// crush.
pub fn lod_plot(rows: &[LodRow], relabeled: &[(String, Vec<f64>)]) -> Plot {
    let mut series: Vec<Series> = Vec::new();
    for r in rows {
        match series.iter_mut().find(|s| s.label == r.car) {
            Some(s) => s.points.push((f64::from(r.n), r.crush_m)),
            None => series.push(Series {
                label: r.car.clone(),
                points: vec![(f64::from(r.n), r.crush_m)],
                style: Style::Line,
            }),
        }
    }
    let mut series = chart::merge_alike(series, (0.0, ALIKE_M), |labels| {
        format!("{} (within {} mm)", labels.join(" ≈ "), ALIKE_M * 1000.0)
    });
    let renumbered: Vec<(f64, f64)> = relabeled
        .iter()
        .flat_map(|(_, c)| c.iter().map(|&x| (60.0, x)))
        .collect();
    if !renumbered.is_empty() {
        series.push(Series {
            label: "N = 60, the same points renumbered (every car)".into(),
            points: renumbered,
            style: Style::Markers,
        });
    }
    Plot::new(
        Axes {
            title: "Residual crush at 56 km/h against the level of detail, rigid wall".into(),
            x_label: "control points N".into(),
            y_label: "residual crush C, m".into(),
            log_x: true,
            log_y: false,
        },
        series,
    )
}

/// Writes `dir/crush_lod.svg` ([`lod_plot`]).
pub fn draw_lod_chart(
    dir: &std::path::Path,
    rows: &[LodRow],
    relabeled: &[(String, Vec<f64>)],
) -> Result<(), LabError> {
    chart::xy(&dir.join("crush_lod.svg"), &lod_plot(rows, relabeled))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(car: &str, n: u32, crush_m: f64) -> LodRow {
        LodRow {
            car: car.into(),
            n,
            crush_m,
        }
    }

    #[test]
    fn the_lod_chart_joins_alike_cars_and_marks_the_renumbered_runs_at_60() {
        let rows = [
            row("a", 24, 0.40),
            row("a", 60, 0.42),
            row("b", 24, 0.401),
            row("b", 60, 0.421),
            row("c", 24, 0.50),
            row("c", 60, 0.43),
        ];
        let relabeled = vec![
            ("a".to_string(), vec![0.45, 0.47]),
            ("c".into(), vec![0.41]),
        ];
        let plot = lod_plot(&rows, &relabeled);
        let labels: Vec<&str> = plot.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels[0], "a ≈ b (within 2 mm)");
        assert_eq!(labels[1], "c");
        let marks = &plot.series[2];
        assert_eq!(marks.style, Style::Markers);
        assert_eq!(marks.points, [(60.0, 0.45), (60.0, 0.47), (60.0, 0.41)]);
        assert!(plot.axes.log_x);
    }

    #[test]
    fn the_sweep_range_is_max_minus_min_over_the_mean() {
        assert!((sweep_range(&[0.4, 0.5, 0.45]) - 0.1 / 0.45).abs() < 1e-9);
        assert!(sweep_range(&[]).is_nan());
    }
}
