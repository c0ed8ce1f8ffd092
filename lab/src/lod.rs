//! Experiment `lod`: model no more than the scene needs. For each car and
//! error budget (`--budget-mm`, e.g. 10, 25, 50), the cheapest level of
//! detail N and substep count whose skinned error stays within the budget.
//!
//! The error is `tradeoff`'s skinned error (the wall and pole scenes at
//! 50 km/h, RMS over the render mesh against the car's converged reference
//! skinned with the same settings; XPBD, the default skin alpha 4, k 8);
//! the cost is the measured simulation µs per car per tick plus the skin
//! rebuilds. Substep counts below what the stability bound takes anyway give
//! the same run (the same damage digest in both scenes; a different substep
//! count moves the damage): such options of one N did the same work, so they
//! share the lowest cost measured among them (timing noise, up to 5× on a
//! loaded host, would otherwise choose between them), and the fewest
//! substeps stand for them. A budget below a car's skinning floor at every
//! N of the sweep has no answer (`null`).

use crumple_shared::solver::SolverKind;
use serde_json::{json, Value};

use crate::fleet;
use crate::output::{self, f, round, Csv};
use crate::tradeoff::{self, Evaluator, Reference, SimCfg, DEFAULT_SKIN};
use crate::{progress, LabError, RunOptions};

/// Default budgets, mm.
pub const DEFAULT_BUDGETS_MM: [f64; 3] = [10.0, 25.0, 50.0];

/// One evaluated level of detail of one car.
#[derive(Clone, Copy, Debug)]
pub struct LodOption {
    /// Control points.
    pub n: u32,
    /// Substeps.
    pub substeps: u32,
    /// Skinned RMS error, mm.
    pub rms_mm: f64,
    /// Simulation error, mm.
    pub sim_err_mm: f64,
    /// Skinning floor, mm.
    pub floor_mm: f64,
    /// Cost per car per tick, µs: the lowest measured among the options of
    /// this N with the same results ([`share_costs`]).
    pub cost_us: f64,
    /// This option's own measurement, µs.
    pub measured_us: f64,
    /// Digest of the two scenes' damage digests (the same damage, the same
    /// run and the same work).
    pub digest: u64,
}

impl LodOption {
    fn describe(&self) -> Value {
        json!({
            "control_points": self.n,
            "substeps": self.substeps,
            "rms_mm": round(self.rms_mm, 3),
            "sim_error_mm": round(self.sim_err_mm, 3),
            "skin_floor_mm": round(self.floor_mm, 3),
            "cost_us": round(self.cost_us, 2),
            "measured_us": round(self.measured_us, 2),
        })
    }
}

/// Gives every option the lowest cost measured among the options of its N
/// whose runs ended in the same state (they took the same substeps, so
/// they did the same work).
pub fn share_costs(options: &mut [LodOption]) {
    tradeoff::share_lowest(
        options,
        |o| (o.n, o.digest),
        |o| o.measured_us,
        |o, us| o.cost_us = us,
    );
}

/// The cheapest option within `budget_mm` (ties: fewer points, then fewer
/// substeps).
pub fn cheapest(options: &[LodOption], budget_mm: f64) -> Option<LodOption> {
    options
        .iter()
        .filter(|o| o.rms_mm <= budget_mm)
        .min_by(|a, b| {
            (a.cost_us.total_cmp(&b.cost_us))
                .then(a.n.cmp(&b.n))
                .then(a.substeps.cmp(&b.substeps))
        })
        .copied()
}

/// Runs the experiment for the given budgets and returns its summary.
pub fn run(opts: &RunOptions, budgets_mm: &[f64]) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let cars = fleet::fleet(opts)?;
    let (ns, subs, reference): (&[u32], &[u32], SimCfg) = if opts.quick {
        (
            &[12, 24, 60, 120],
            &[4],
            SimCfg {
                n: 250,
                solver: SolverKind::Xpbd,
                substeps: 32,
            },
        )
    } else {
        (
            &[12, 24, 60, 120, 250, 500],
            &[2, 4, 8, 16],
            SimCfg {
                n: 1000,
                solver: SolverKind::Xpbd,
                substeps: 32,
            },
        )
    };
    let pb = progress::bar((cars.len() * (1 + ns.len() * subs.len())) as u64, "lod");
    let mut table = Csv::new(&[
        "car",
        "control_points",
        "substeps",
        "rms_mm",
        "sim_error_mm",
        "skin_floor_mm",
        "cost_us",
        "measured_us",
    ]);
    let mut choices = Csv::new(&[
        "car",
        "budget_mm",
        "control_points",
        "substeps",
        "rms_mm",
        "cost_us",
    ]);
    let mut per_car = Vec::new();
    for c in &cars {
        let mesh = &c.car.mesh;
        let r = Reference::run(mesh, c.mass_kg, reference)?;
        pb.inc(1);
        let mut eval = Evaluator::new(mesh, &r);
        let mut options = Vec::new();
        for &n in ns {
            for &substeps in subs {
                let sim = SimCfg {
                    n,
                    solver: SolverKind::Xpbd,
                    substeps,
                };
                let mut reports = Vec::new();
                let (mut us, mut changed) = (0.0, 0.0);
                for (_, barrier) in tradeoff::scenes() {
                    let (rep, u, ch) = tradeoff::crash(mesh, c.mass_kg, sim, barrier)?;
                    us += u / 2.0;
                    changed += ch / 2.0;
                    reports.push(rep);
                }
                let (rms_mm, _, _, skin_us) = eval.skinned_error(&reports, DEFAULT_SKIN)?;
                let measured_us = us + skin_us * changed;
                options.push(LodOption {
                    n,
                    substeps,
                    rms_mm,
                    sim_err_mm: eval.sim_error_mm(&reports),
                    floor_mm: eval.floor_mm(&reports[0].rest_points, DEFAULT_SKIN)?,
                    cost_us: measured_us,
                    measured_us,
                    digest: tradeoff::damage_digest(&reports),
                });
                pb.inc(1);
            }
        }
        share_costs(&mut options);
        for o in &options {
            table.row(&[
                c.car.name.clone(),
                o.n.to_string(),
                o.substeps.to_string(),
                f(o.rms_mm),
                f(o.sim_err_mm),
                f(o.floor_mm),
                f(o.cost_us),
                f(o.measured_us),
            ]);
        }
        let mut picks = Vec::new();
        for &b in budgets_mm {
            let pick = cheapest(&options, b);
            if let Some(p) = pick {
                choices.row(&[
                    c.car.name.clone(),
                    b.to_string(),
                    p.n.to_string(),
                    p.substeps.to_string(),
                    f(p.rms_mm),
                    f(p.cost_us),
                ]);
            }
            picks.push(json!({"budget_mm": b, "cheapest": pick.map(|p| p.describe())}));
        }
        per_car.push(json!({
            "car": c.car.name,
            "mass_kg": c.mass_kg,
            "reference_convergence_rms_mm": round(r.convergence_rms_mm, 3),
            "reference_converged": r.converged(),
            "budgets": picks,
            "options": options.iter().map(LodOption::describe).collect::<Vec<_>>(),
        }));
    }
    pb.finish_and_clear();
    table.write(&opts.out, "lod.csv")?;
    choices.write(&opts.out, "lod_choice.csv")?;
    Ok(json!({
        "experiment": "lod",
        "mesh": cars.first().map(|c| c.car.name.clone()),
        "quick": opts.quick,
        "budgets_mm": budgets_mm,
        "reference": {"control_points": reference.n, "substeps": reference.substeps},
        "control_points": ns,
        "substeps": subs,
        "per_car": per_car,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn option(n: u32, substeps: u32, measured_us: f64, digest: u64) -> LodOption {
        LodOption {
            n,
            substeps,
            rms_mm: 20.0,
            sim_err_mm: 20.0,
            floor_mm: 10.0,
            cost_us: measured_us,
            measured_us,
            digest,
        }
    }

    /// Options of one N with the same runs share their lowest measurement
    /// and the fewest substeps stand for them; a different run, or another
    /// N with the same digest, keeps its own.
    #[test]
    fn the_same_run_costs_the_same_whatever_the_timer_said() {
        let mut o = vec![
            option(60, 2, 2339.0, 7),
            option(60, 4, 442.0, 7),
            option(60, 8, 1390.0, 7),
            option(60, 16, 1509.0, 9),
            option(120, 2, 4103.0, 7),
        ];
        share_costs(&mut o);
        let costs: Vec<f64> = o.iter().map(|p| p.cost_us).collect();
        assert_eq!(costs, [442.0, 442.0, 442.0, 1509.0, 4103.0]);
        let pick = cheapest(&o, 25.0).unwrap();
        assert_eq!((pick.n, pick.substeps, pick.measured_us), (60, 2, 2339.0));
        assert!(cheapest(&o, 10.0).is_none());
    }
}
