//! Experiment `crush-search`: a tuning aid for the one material table. Each
//! candidate of a grid around the core's defaults (steel and bumper
//! specific modulus scaled together, hardening, steel and bumper yield
//! strain) runs `crush`'s speed sweep (the quick speeds, N = 60) on every
//! car; the table lists, per candidate, how many cars meet each speed
//! target. The consistency targets (N, substeps) are `crush`'s, not run
//! here.

use crumple_shared::scenario::CrashConfig;
use crumple_shared::solver::{Material, MaterialTable};
use serde_json::{json, Value};

use crate::crush::{self, Curve};
use crate::fleet;
use crate::output::{self, Csv};
use crate::{progress, LabError, RunOptions};

/// A candidate of the search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Both materials' specific modulus, times the default.
    pub modulus_scale: f32,
    /// Hardening of both materials.
    pub hardening: f32,
    /// Steel yield strain.
    pub yield_strain: f32,
    /// Bumper yield strain.
    pub bumper_yield_strain: f32,
}

impl Candidate {
    /// The candidate's table.
    pub fn table(&self) -> MaterialTable {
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

/// The grid (the quick one: 8 candidates).
pub fn grid(quick: bool) -> Vec<Candidate> {
    let (scales, hards, yields, bumpers): (&[f32], &[f32], &[f32], &[f32]) = if quick {
        (&[0.7, 1.4], &[0.1, 0.3], &[0.1], &[0.15, 0.25])
    } else {
        (
            &[0.7, 1.0, 1.4],
            &[0.1, 0.2, 0.3],
            &[0.08, 0.1, 0.12],
            &[0.15, 0.25],
        )
    };
    let mut out = Vec::new();
    for &modulus_scale in scales {
        for &hardening in hards {
            for &yield_strain in yields {
                for &bumper_yield_strain in bumpers {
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

/// The speed targets of `crush` (everything but N and substeps).
const SPEED_TARGETS: [&str; 7] = [
    "monotonic_10_to_100",
    "max_disp_5_kmh_le_1mm",
    "campbell_r2_b0",
    "crush_56_in_band",
    "finite",
    "no_clamp_below_100",
    "roll_pitch_below_45",
];

fn passes(c: &Curve, target: &str) -> bool {
    c.checks().iter().any(|(k, ok)| *k == target && *ok)
}

/// Runs the experiment and returns its summary.
pub fn run(opts: &RunOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let cars = fleet::fleet(opts)?;
    let grid = grid(opts.quick);
    let speeds = crush::speeds(true);
    let pb = progress::bar((grid.len() * cars.len()) as u64, "crush-search");
    let mut header = vec![
        "modulus_scale",
        "hardening",
        "yield_strain",
        "bumper_yield_strain",
        "cars_meeting_speed_targets",
    ];
    header.extend(SPEED_TARGETS);
    let mut table = Csv::new(&header);
    let mut best: Option<(usize, Candidate)> = None;
    for cand in &grid {
        let base = CrashConfig {
            materials: cand.table(),
            ..CrashConfig::default()
        };
        let mut curves = Vec::new();
        for c in &cars {
            curves.push(crush::curve_with(
                &c.car.mesh,
                c.mass_kg,
                &base,
                &speeds,
                &[],
                &[],
                &mut || {},
            )?);
            pb.inc(1);
        }
        let all = curves
            .iter()
            .filter(|c| SPEED_TARGETS.iter().all(|k| passes(c, k)))
            .count();
        let mut row = vec![
            cand.modulus_scale.to_string(),
            cand.hardening.to_string(),
            cand.yield_strain.to_string(),
            cand.bumper_yield_strain.to_string(),
            all.to_string(),
        ];
        for k in SPEED_TARGETS {
            row.push(curves.iter().filter(|c| passes(c, k)).count().to_string());
        }
        table.row(&row);
        if best.is_none_or(|(n, _)| all > n) {
            best = Some((all, *cand));
        }
    }
    pb.finish_and_clear();
    table.write(&opts.out, "crush_search.csv")?;
    Ok(json!({
        "experiment": "crush-search",
        "mesh": cars.first().map(|c| c.car.name.clone()),
        "quick": opts.quick,
        "cars": cars.len(),
        "candidates": grid.len(),
        "best": best.map(|(n, c)| json!({
            "cars_meeting_speed_targets": n,
            "modulus_scale": c.modulus_scale,
            "hardening": c.hardening,
            "yield_strain": c.yield_strain,
            "bumper_yield_strain": c.bumper_yield_strain,
        })),
    }))
}
