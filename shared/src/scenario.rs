//! Reproducible test scenes: a car driven head-on (or offset) into a rigid
//! wall or post, backed off and left to settle, with the figures that the
//! demo, the tests and the lab report.

use std::sync::Arc;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::digest::Digest;
use crate::mesh::RenderMesh;
use crate::quant::QDisp;
use crate::solver::{MaterialTable, SimParams};
use crate::world::{
    CarId, CarInput, CarModel, Obstacle, Spawn, TickStats, World, WorldError, WorldParams,
};

/// What the car hits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Barrier {
    /// A full-width rigid wall, perpendicular to the car's path.
    Wall,
    /// A rigid round post of this radius, offset sideways from the car's
    /// centre line by `offset_m` (positive: to the car's left).
    Pole {
        /// Post radius, m.
        radius_m: f32,
        /// Lateral offset, m.
        offset_m: f32,
    },
}

/// A crash scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrashConfig {
    /// Impact speed, km/h.
    pub speed_kmh: f32,
    /// Control points (level of detail).
    pub control_points: u32,
    /// Car mass, kg.
    pub mass_kg: f32,
    /// Solver parameters.
    pub sim: SimParams,
    /// What the car hits.
    pub barrier: Barrier,
    /// Gap between the car's nose and the barrier at the start, m.
    pub gap_m: f32,
    /// The car's materials (steel body, plastic bumper by default).
    pub materials: MaterialTable,
}

impl Default for CrashConfig {
    fn default() -> Self {
        Self {
            speed_kmh: 50.0,
            control_points: crate::control::DEFAULT_CONTROL_POINTS,
            mass_kg: 1270.0,
            sim: SimParams::default(),
            barrier: Barrier::Wall,
            gap_m: 0.5,
            materials: MaterialTable::default(),
        }
    }
}

/// The outcome of a crash scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrashReport {
    /// Impact speed, km/h.
    pub speed_kmh: f32,
    /// Control points.
    pub control_points: u32,
    /// Ticks simulated.
    pub ticks: u64,
    /// Permanent shortening of the car along its length, m.
    pub residual_crush_m: f32,
    /// Mean permanent displacement of the front-most quarter of points, m.
    pub front_displacement_m: f32,
    /// Mean permanent displacement of the rear-most quarter of points, m.
    pub rear_displacement_m: f32,
    /// Whether no point ever exceeded its deviation bound (checked each tick).
    pub max_deviation_ok: bool,
    /// Whether every position stayed finite.
    pub finite: bool,
    /// Largest deceleration of the car body during the impact, in g.
    pub peak_decel_g: f32,
    /// Digest of the final quantised damage state.
    pub state_digest: Digest,
    /// The final quantised damage of the car.
    #[serde(skip)]
    pub damage: Vec<QDisp>,
    /// The car's rest control points (for skinning the result).
    #[serde(skip)]
    pub rest_points: Vec<Vec3>,
}

/// Longest impact phase, s.
const IMPACT_S: f32 = 3.0;
/// Reverse for this long after the impact, s.
const BACK_OFF_S: f32 = 1.0;
/// Longest settling phase, s.
const SETTLE_S: f32 = 6.0;

/// The car model of a crash scene (control mesh and the scene's materials).
pub fn crash_model(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<Arc<CarModel>, WorldError> {
    let mut model = CarModel::new(mesh, cfg.control_points, cfg.mass_kg)?;
    model.table = cfg.materials.clone();
    Ok(Arc::new(model))
}

/// The world of a crash scene: the barrier `gap_m` ahead of the nose and the
/// car at the origin, facing it at the impact speed.
pub fn crash_world(model: Arc<CarModel>, cfg: &CrashConfig) -> Result<(World, CarId), WorldError> {
    let mut world = World::new(WorldParams {
        sim: cfg.sim,
        ..WorldParams::default()
    })?;
    let barrier_x = model.bounds.1.x + cfg.gap_m;
    world.add_obstacle(match cfg.barrier {
        Barrier::Wall => Obstacle::Wall {
            centre: Vec3::new(barrier_x + 0.5, 0.0, 0.0),
            half_extents: Vec3::new(0.5, 1.5, 6.0),
            yaw: 0.0,
        },
        Barrier::Pole { radius_m, offset_m } => Obstacle::Post {
            centre: Vec3::new(barrier_x + radius_m, 0.0, offset_m),
            radius: radius_m,
            height: 3.0,
        },
    })?;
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

/// Takes one tick of a world with the given inputs (normally `World::step`).
pub type Stepper<'a> = dyn FnMut(&mut World, &[(CarId, CarInput)]) -> TickStats + 'a;

/// Runs a crash scene on a render mesh.
pub fn run_crash(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<CrashReport, WorldError> {
    run_crash_with(mesh, cfg, &mut |world, inputs| world.step(inputs))
}

/// [`run_crash`] with every tick taken by `step` (which must call
/// [`World::step`] with the inputs it is given): lets a caller time or watch
/// the ticks of exactly the run that is reported.
pub fn run_crash_with(
    mesh: &RenderMesh,
    cfg: &CrashConfig,
    step: &mut Stepper<'_>,
) -> Result<CrashReport, WorldError> {
    let (mut world, car) = crash_world(crash_model(mesh, cfg)?, cfg)?;
    let speed = cfg.speed_kmh / 3.6;
    let dt = cfg.sim.dt;
    let mut deviation_ok = true;
    let mut finite = true;
    let mut peak_decel = 0.0f32;
    let mut check = |world: &World| -> Result<(), WorldError> {
        let d = world.deformable(car)?;
        deviation_ok &= d.within_deviation(1e-4);
        finite &= d.positions().iter().all(|p| p.is_finite());
        Ok(())
    };
    let ticks = |s: f32| (s / dt).ceil() as u64;
    // Impact: coast until the car has touched and stopped or bounced back.
    let mut touched = false;
    let mut last_v = speed;
    for _ in 0..ticks(IMPACT_S) {
        let stats = step(&mut world, &[(car, CarInput::default())]);
        check(&world)?;
        let v = world.snapshot(car)?.linvel.x;
        peak_decel = peak_decel.max((last_v - v) / dt / 9.81);
        last_v = v;
        touched |= stats.contacts > 0;
        if touched && v <= 0.0 {
            break;
        }
    }
    // Back off, then brake and let the structure settle.
    let reverse = CarInput {
        throttle: -0.6,
        ..CarInput::default()
    };
    for _ in 0..ticks(BACK_OFF_S) {
        step(&mut world, &[(car, reverse)]);
        check(&world)?;
    }
    let hold = CarInput {
        brake: 1.0,
        ..CarInput::default()
    };
    for _ in 0..ticks(SETTLE_S) {
        step(&mut world, &[(car, hold)]);
        check(&world)?;
        if world.is_asleep(car)? {
            break;
        }
    }
    report(&world, car, cfg, deviation_ok, finite, peak_decel)
}

fn report(
    world: &World,
    car: CarId,
    cfg: &CrashConfig,
    max_deviation_ok: bool,
    finite: bool,
    peak_decel_g: f32,
) -> Result<CrashReport, WorldError> {
    let model = world.model(car)?;
    let damage = world.damage(car)?;
    let rest = &model.control.rest;
    let disp: Vec<Vec3> = damage.points().iter().map(|q| q.to_metres()).collect();
    let extent = |pts: &mut dyn Iterator<Item = f32>| {
        let (lo, hi) = pts.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
        hi - lo
    };
    let rest_len = extent(&mut rest.iter().map(|p| p.x));
    let now_len = extent(&mut rest.iter().zip(&disp).map(|(p, d)| p.x + d.x));
    let mut order: Vec<usize> = (0..rest.len()).collect();
    order.sort_by(|&a, &b| rest[a].x.total_cmp(&rest[b].x).then(a.cmp(&b)));
    let quarter = (rest.len() / 4).max(1);
    let mean =
        |idx: &[usize]| idx.iter().map(|&i| disp[i].length()).sum::<f32>() / idx.len() as f32;
    Ok(CrashReport {
        speed_kmh: cfg.speed_kmh,
        control_points: cfg.control_points,
        ticks: world.tick(),
        residual_crush_m: rest_len - now_len,
        front_displacement_m: mean(&order[order.len() - quarter..]),
        rear_displacement_m: mean(&order[..quarter]),
        max_deviation_ok,
        finite,
        peak_decel_g,
        state_digest: damage.digest(),
        damage: damage.points().to_vec(),
        rest_points: rest.clone(),
    })
}
