//! Experiment `scenes`: the paper's other scenes ("cars bumping into
//! objects, sliding along walls, and rolling") on every car, with one
//! material table, against issue 7's targets:
//! - two identical cars head-on at 50 + 50 km/h each crush within ±20 % of
//!   one car into the rigid wall at 50 km/h (`car_car_to_wall_crush_ratio`
//!   in 0.8..1.2: the plane of symmetry is a rigid wall);
//! - a car sliding along a wall at 60 km/h and 10° dents its side
//!   (`slide_side_dent_m` > 0) and leaves its front within 2 cm
//!   (`slide_front_crush_m`);
//! - a car tripped off the FMVSS 208 / SAE J2114 dolly (rolled 23°, its low
//!   side's tyres stopped by the flange as the dolly stops from 48 km/h)
//!   rolls (`rollover_rolled`), dents its roof (`rollover_roof_crush_m` > 0)
//!   and stays finite (`rollover_finite`); its static stability factor
//!   (`static_stability_factor`) is reported per car.
//!
//! The scenes are `crumple_shared::scenario::{run_car_car, run_wall_slide,
//! run_rollover}`, at each car's own mass, N = 60, the default solver.

use crumple_shared::control::ShellSplit;
use crumple_shared::scenario::{
    run_car_car, run_rollover, run_wall_slide, CarCarReport, CrashConfig, Dolly, RolloverReport,
    SlideReport,
};
use serde_json::{json, Value};

use crate::fleet;
use crate::output::{self, f, round, Csv};
use crate::{progress, LabError, RunOptions};

/// Head-on speed of each car, km/h.
pub const CAR_CAR_KMH: f32 = 50.0;
/// Accepted band of the car-car to wall crush ratio.
pub const CAR_CAR_RATIO: (f32, f32) = (0.8, 1.2);
/// Slide speed, km/h, and angle to the wall, degrees.
pub const SLIDE_KMH: f32 = 60.0;
/// Slide angle, degrees.
pub const SLIDE_DEG: f32 = 10.0;
/// Largest front crush in the slide, m.
pub const SLIDE_FRONT_MAX_M: f32 = 0.02;

/// The three scenes of one car.
#[derive(Clone, Debug)]
pub struct CarScenes {
    /// Car name.
    pub car: String,
    /// Mass, kg.
    pub mass_kg: f32,
    /// Head-on pair and the wall crash.
    pub car_car: CarCarReport,
    /// Slide along the wall.
    pub slide: SlideReport,
    /// Rollover off the dolly.
    pub rollover: RolloverReport,
}

impl CarScenes {
    /// Each target with whether it holds.
    pub fn checks(&self) -> Vec<(&'static str, bool)> {
        let r = self.car_car.car_car_to_wall_crush_ratio;
        vec![
            (
                "car_car_to_wall_crush_ratio",
                (CAR_CAR_RATIO.0..=CAR_CAR_RATIO.1).contains(&r),
            ),
            (
                "slide_front_crush_m",
                self.slide.slide_front_crush_m.abs() <= SLIDE_FRONT_MAX_M,
            ),
            ("slide_side_dent_m", self.slide.slide_side_dent_m > 0.0),
            (
                "rollover_roof_crush_m",
                self.rollover.rollover_roof_crush_m > 0.0,
            ),
            ("rollover_finite", self.rollover.rollover_finite),
            // The scene tests a rollover only if the car rolled.
            ("rollover_rolled", self.rollover.rolled),
            (
                "finite",
                self.car_car.cars.iter().all(|r| r.finite)
                    && self.car_car.wall.finite
                    && self.slide.run.finite,
            ),
        ]
    }

    /// Whether every target holds.
    pub fn meets_targets(&self) -> bool {
        self.checks().iter().all(|(_, ok)| *ok)
    }

    fn summary(&self) -> Value {
        let checks: serde_json::Map<String, Value> = self
            .checks()
            .into_iter()
            .map(|(k, ok)| (k.to_string(), Value::Bool(ok)))
            .collect();
        let r3 = |x: f32| round(f64::from(x), 4);
        json!({
            "car": self.car,
            "mass_kg": self.mass_kg,
            "car_car_to_wall_crush_ratio": r3(self.car_car.car_car_to_wall_crush_ratio),
            "car_car_crush_m": [r3(self.car_car.cars[0].residual_crush_m), r3(self.car_car.cars[1].residual_crush_m)],
            "wall_crush_m": r3(self.car_car.wall.residual_crush_m),
            "car_car_peak_decel_g": r3(self.car_car.cars[0].peak_decel_g),
            "wall_peak_decel_g": r3(self.car_car.wall.peak_decel_g),
            "car_car_max_energy_ratio": r3(self.car_car.cars.iter().map(|r| r.max_energy_ratio).fold(0.0, f32::max)),
            "slide_front_crush_m": r3(self.slide.slide_front_crush_m),
            "slide_side_dent_m": r3(self.slide.slide_side_dent_m),
            "slide_max_roll_pitch_deg": r3(self.slide.run.max_roll_pitch_deg),
            "slide_max_energy_ratio": r3(self.slide.run.max_energy_ratio),
            "rollover_roof_crush_m": r3(self.rollover.rollover_roof_crush_m),
            "rollover_finite": self.rollover.rollover_finite,
            "rollover_rolled": self.rollover.rolled,
            "rollover_max_tilt_deg": r3(self.rollover.run.max_roll_pitch_deg),
            "rollover_clamped_points": self.rollover.run.clamped_points,
            "rollover_turns": r3(self.rollover.turns),
            "rollover_travel_m": r3(self.rollover.travel_m),
            "rollover_launch_roll_rate_rad_s": r3(self.rollover.launch_roll_rate_rad_s),
            "rollover_launch_speed_m_s": r3(self.rollover.launch_speed_m_s),
            "rollover_max_displacement_m": r3(self.rollover.run.max_displacement_m),
            "static_stability_factor": r3(self.rollover.static_stability_factor),
            "checks": checks,
            "meets_targets": self.meets_targets(),
        })
    }
}

/// Runs the three scenes on one car, its shell split as `split` says.
pub fn car_scenes(
    name: &str,
    mesh: &crumple_shared::mesh::RenderMesh,
    mass_kg: f32,
    split: ShellSplit,
) -> Result<CarScenes, LabError> {
    let cfg = |v: f32| CrashConfig {
        speed_kmh: v,
        mass_kg,
        split,
        ..CrashConfig::default()
    };
    Ok(CarScenes {
        car: name.into(),
        mass_kg,
        car_car: run_car_car(mesh, &cfg(CAR_CAR_KMH))?,
        slide: run_wall_slide(mesh, &cfg(SLIDE_KMH), SLIDE_DEG)?,
        rollover: run_rollover(mesh, &cfg(Dolly::default().speed_kmh))?,
    })
}

/// Runs the experiment, the cars' shells split as `split` says, and
/// returns its summary.
pub fn run(opts: &RunOptions, split: ShellSplit) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let cars = fleet::fleet(opts)?;
    let pb = progress::bar(cars.len() as u64, "scenes");
    let mut results = Vec::new();
    for c in &cars {
        results.push(car_scenes(&c.car.name, &c.car.mesh, c.mass_kg, split)?);
        pb.inc(1);
    }
    pb.finish_and_clear();
    let mut table = Csv::new(&[
        "car",
        "mass_kg",
        "car_car_to_wall_crush_ratio",
        "car_car_crush_a_m",
        "car_car_crush_b_m",
        "wall_crush_m",
        "slide_front_crush_m",
        "slide_side_dent_m",
        "rollover_roof_crush_m",
        "rollover_max_tilt_deg",
        "rollover_turns",
        "rollover_travel_m",
        "rollover_finite",
        "static_stability_factor",
        "meets_targets",
    ]);
    for r in &results {
        table.row(&[
            r.car.clone(),
            r.mass_kg.to_string(),
            f(f64::from(r.car_car.car_car_to_wall_crush_ratio)),
            f(f64::from(r.car_car.cars[0].residual_crush_m)),
            f(f64::from(r.car_car.cars[1].residual_crush_m)),
            f(f64::from(r.car_car.wall.residual_crush_m)),
            f(f64::from(r.slide.slide_front_crush_m)),
            f(f64::from(r.slide.slide_side_dent_m)),
            f(f64::from(r.rollover.rollover_roof_crush_m)),
            f(f64::from(r.rollover.run.max_roll_pitch_deg)),
            f(f64::from(r.rollover.turns)),
            f(f64::from(r.rollover.travel_m)),
            r.rollover.rollover_finite.to_string(),
            f(f64::from(r.rollover.static_stability_factor)),
            r.meets_targets().to_string(),
        ]);
    }
    table.write(&opts.out, "scenes.csv")?;
    let per_target: serde_json::Map<String, Value> = results
        .first()
        .map(|r| r.checks())
        .unwrap_or_default()
        .iter()
        .map(|(k, _)| {
            let passing = results
                .iter()
                .filter(|r| r.checks().iter().any(|(k2, ok)| k2 == k && *ok))
                .count();
            (k.to_string(), json!(passing))
        })
        .collect();
    Ok(json!({
        "experiment": "scenes",
        "mesh": cars.first().map(|c| c.car.name.clone()),
        "quick": opts.quick,
        "split": serde_json::to_value(split).unwrap_or(Value::Null),
        "cars": results.len(),
        "targets": {
            "car_car_to_wall_crush_ratio": CAR_CAR_RATIO,
            "slide_front_crush_max_m": SLIDE_FRONT_MAX_M,
            "slide_side_dent_min_m": 0.0,
            "rollover_roof_crush_min_m": 0.0,
        },
        "cars_passing_per_target": per_target,
        "cars_meeting_targets": results.iter().filter(|r| r.meets_targets()).count(),
        "all_meet_targets": results.iter().all(CarScenes::meets_targets),
        "per_car": results.iter().map(CarScenes::summary).collect::<Vec<_>>(),
    }))
}
