//! Timing of exactly the run that `crumple_shared::scenario::run_crash`
//! reports: the lab passes a stepping closure that times every
//! `World::step` with the wall clock (the core reads no clock).

use std::sync::Arc;
use std::time::Instant;

use crumple_shared::mesh::RenderMesh;
use crumple_shared::scenario::{
    crash_model, crash_world, run_crash_with, CrashConfig, CrashReport,
};
use crumple_shared::world::{CarId, CarModel, World};

use crate::LabError;

/// Timing of one scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneTiming {
    /// Ticks simulated.
    pub ticks: u64,
    /// Ticks in which some control point's quantised damage changed.
    pub changed_ticks: u64,
    /// Wall time of all `World::step` calls, s.
    pub step_s: f64,
    /// Substeps run, summed over the ticks that deformed the car.
    pub substeps: u64,
    /// Ticks that deformed the car (ran substeps).
    pub deforming_ticks: u64,
}

impl SceneTiming {
    /// Mean substeps of the ticks that deformed the car (what the world took:
    /// the requested count is a floor, raised by the stability and travel
    /// bounds).
    pub fn mean_substeps(&self) -> f64 {
        self.substeps as f64 / self.deforming_ticks.max(1) as f64
    }

    /// Mean µs per tick.
    pub fn us_per_tick(&self) -> f64 {
        self.step_s * 1e6 / self.ticks.max(1) as f64
    }
}

/// Builds the world of a crash scene: returns it with the car.
pub fn build(model: Arc<CarModel>, cfg: &CrashConfig) -> Result<(World, CarId), LabError> {
    Ok(crash_world(model, cfg)?)
}

/// The car model of a scene (control mesh and materials).
pub fn model(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<Arc<CarModel>, LabError> {
    Ok(crash_model(mesh, cfg)?)
}

/// Runs the scene (`run_crash`), timing every step; returns its report
/// and the timing of that very run.
pub fn run_timed(
    mesh: &RenderMesh,
    cfg: &CrashConfig,
) -> Result<(CrashReport, SceneTiming), LabError> {
    let mut timing = SceneTiming {
        ticks: 0,
        changed_ticks: 0,
        step_s: 0.0,
        substeps: 0,
        deforming_ticks: 0,
    };
    let report = run_crash_with(mesh, cfg, &mut |world, inputs| {
        let start = Instant::now();
        let stats = world.step(inputs);
        timing.step_s += start.elapsed().as_secs_f64();
        timing.ticks += 1;
        if stats.changed_points > 0 {
            timing.changed_ticks += 1;
        }
        if stats.substeps > 0 {
            timing.substeps += u64::from(stats.substeps);
            timing.deforming_ticks += 1;
        }
        stats
    })?;
    Ok((report, timing))
}
