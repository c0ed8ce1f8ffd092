//! A timed replica of `crumple_shared::scenario::run_crash`: the same world,
//! barrier, spawn and phases (coast into the barrier, back off, brake until
//! asleep), with every `World::step` timed by the wall clock and a callback
//! after each tick. Its final damage digest equals the report's (checked by
//! the callers), so the timing belongs to exactly the run that was measured.

use std::sync::Arc;
use std::time::Instant;

use crumple_shared::digest::Digest;
use crumple_shared::mesh::RenderMesh;
use crumple_shared::scenario::{Barrier, CrashConfig};
use crumple_shared::world::{CarId, CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

use crate::LabError;

/// Phase lengths of `run_crash`, s.
const IMPACT_S: f32 = 3.0;
const BACK_OFF_S: f32 = 1.0;
const SETTLE_S: f32 = 6.0;

/// Timing of one scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneTiming {
    /// Ticks simulated.
    pub ticks: u64,
    /// Ticks in which some control point's quantised damage changed.
    pub changed_ticks: u64,
    /// Wall time of all `World::step` calls, s.
    pub step_s: f64,
    /// Digest of the final damage state.
    pub digest: Digest,
}

impl SceneTiming {
    /// Mean µs per tick.
    pub fn us_per_tick(&self) -> f64 {
        self.step_s * 1e6 / self.ticks.max(1) as f64
    }
}

/// Builds the world of a crash scene: returns it with the car.
pub fn build(model: Arc<CarModel>, cfg: &CrashConfig) -> Result<(World, CarId), LabError> {
    let mut world = World::new(WorldParams {
        sim: cfg.sim,
        ..WorldParams::default()
    })?;
    world.add_obstacle(barrier(&model, cfg.barrier, cfg.gap_m))?;
    let car = world.spawn_car(
        model,
        Spawn {
            position: Vec3::ZERO,
            yaw: 0.0,
            speed_m_s: cfg.speed_kmh / 3.6,
        },
    )?;
    Ok((world, car))
}

/// The obstacle `run_crash` places for a barrier, `gap_m` ahead of the nose.
pub fn barrier(model: &CarModel, b: Barrier, gap_m: f32) -> Obstacle {
    let x = model.bounds.1.x + gap_m;
    match b {
        Barrier::Wall => Obstacle::Wall {
            centre: Vec3::new(x + 0.5, 0.0, 0.0),
            half_extents: Vec3::new(0.5, 1.5, 6.0),
            yaw: 0.0,
        },
        Barrier::Pole { radius_m, offset_m } => Obstacle::Post {
            centre: Vec3::new(x + radius_m, 0.0, offset_m),
            radius: radius_m,
            height: 3.0,
        },
    }
}

/// The car model of a scene (control mesh and materials).
pub fn model(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<Arc<CarModel>, LabError> {
    let mut m = CarModel::new(mesh, cfg.control_points, cfg.mass_kg)?;
    m.table = cfg.materials.clone();
    Ok(Arc::new(m))
}

/// Runs the scene like `run_crash`, timing every step.
pub fn run_timed(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<SceneTiming, LabError> {
    let model = model(mesh, cfg)?;
    let (mut world, car) = build(model, cfg)?;
    let dt = cfg.sim.dt;
    let ticks = |s: f32| (s / dt).ceil() as u64;
    let mut timing = SceneTiming {
        ticks: 0,
        changed_ticks: 0,
        step_s: 0.0,
        digest: world.damage(car)?.digest(),
    };
    let step = |world: &mut World, input: CarInput, t: &mut SceneTiming| {
        let start = Instant::now();
        let stats = world.step(&[(car, input)]);
        t.step_s += start.elapsed().as_secs_f64();
        t.ticks += 1;
        if stats.changed_points > 0 {
            t.changed_ticks += 1;
        }
        stats
    };
    let mut touched = false;
    for _ in 0..ticks(IMPACT_S) {
        let stats = step(&mut world, CarInput::default(), &mut timing);
        let v = world.snapshot(car)?.linvel.x;
        touched |= stats.contacts > 0;
        if touched && v <= 0.0 {
            break;
        }
    }
    let reverse = CarInput {
        throttle: -0.6,
        ..CarInput::default()
    };
    for _ in 0..ticks(BACK_OFF_S) {
        step(&mut world, reverse, &mut timing);
    }
    let hold = CarInput {
        brake: 1.0,
        ..CarInput::default()
    };
    for _ in 0..ticks(SETTLE_S) {
        step(&mut world, hold, &mut timing);
        if world.is_asleep(car)? {
            break;
        }
    }
    timing.digest = world.damage(car)?.digest();
    Ok(timing)
}
