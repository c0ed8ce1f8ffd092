//! Reproducible test scenes, with the figures that the demo, the tests and
//! the lab report:
//! - [`run_crash`]: a car driven head-on (or offset) into a rigid wall or
//!   post, backed off and left to settle;
//! - [`run_car_car`]: two identical cars head-on, each at the impact speed,
//!   against one car into the wall at that speed (the textbook equivalence);
//! - [`run_wall_slide`]: a car sliding along a wall at a shallow angle;
//! - [`run_rollover`]: a car thrown sideways off a tilted dolly (the dolly
//!   rollover of FMVSS 208), rolling over onto a (thin, rigid) apron.
//!
//! Every scene records, per car and tick: finiteness, the deviation bound,
//! the body's tilt, its mechanical energy (kinetic plus gravitational) while
//! no engine drives it, and its speed after the first contact.

use std::sync::Arc;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::control::ShellSplit;
use crate::digest::Digest;
use crate::mesh::RenderMesh;
use crate::quant::QDisp;
use crate::solver::{MaterialTable, SimParams};
use crate::world::{
    CarId, CarInput, CarModel, CarSnapshot, Obstacle, Spawn, TickStats, World, WorldError,
    WorldParams,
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
    /// How the car's shell is split into tetrahedra.
    #[serde(default)]
    pub split: ShellSplit,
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
            split: ShellSplit::default(),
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
    /// Largest shortening of the car along its length during the run, m:
    /// the dynamic crush, of which `residual_crush_m` is what stays once
    /// the structure has sprung back.
    pub peak_crush_m: f32,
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
    /// Most control points the contacts held in one tick of the impact (the
    /// mean over its substeps): how many points carried the push at its
    /// height. A coarse level of detail meets a wall with few.
    pub peak_contact_points: f32,
    /// Digest of the final quantised damage state.
    pub state_digest: Digest,
    /// Largest tilt of the body during the run, degrees: the angle between
    /// the car's up axis and the vertical, which bounds both roll and pitch
    /// (and reads 180 for a car on its roof).
    pub max_roll_pitch_deg: f32,
    /// Largest permanent displacement of any control point at the end, m,
    /// from the simulated positions (the damage stream rounds to a quantum
    /// of about 1 mm per axis, so `damage` cannot resolve a millimetre).
    pub max_displacement_m: f32,
    /// Control points at the deviation clamp at the end (within 1 mm of
    /// their bound).
    pub clamped_points: u32,
    /// Largest mechanical energy of the car (rigid kinetic energy, linear
    /// and rotational, plus gravitational energy from the start height)
    /// during the impact phase, over the kinetic energy at the start. The
    /// engine is off then, so above 1 energy was created.
    pub max_energy_ratio: f32,
    /// Largest speed of the car after its first contact during the impact
    /// phase, over its speed at that contact (above 1: the impact sped the
    /// car up). A check, not the rebound: the car is still moving forward
    /// after its first contact, and the impact phase ends once it stops
    /// (the rebound is [`run_rebound`]'s).
    pub rebound_speed_ratio: f32,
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
/// A point this close to its deviation bound counts as clamped, m.
const CLAMP_TOL_M: f32 = 0.001;

/// The car model of a crash scene (control mesh and the scene's materials).
pub fn crash_model(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<Arc<CarModel>, WorldError> {
    let mut model = CarModel::new(mesh, cfg.control_points, cfg.mass_kg)?;
    if cfg.split != model.control.split {
        model = model.resplit(cfg.split)?;
    }
    model.table = cfg.materials.clone();
    Ok(Arc::new(model))
}

fn empty_world(cfg: &CrashConfig) -> Result<World, WorldError> {
    World::new(WorldParams {
        sim: cfg.sim,
        ..WorldParams::default()
    })
}

/// The world of a crash scene: the barrier `gap_m` ahead of the nose and the
/// car at the origin, facing it at the impact speed.
pub fn crash_world(model: Arc<CarModel>, cfg: &CrashConfig) -> Result<(World, CarId), WorldError> {
    let mut world = empty_world(cfg)?;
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
    let car = spawn_at_origin(&mut world, model, 0.0, cfg)?;
    Ok((world, car))
}

/// Spawns the scene's car at the origin with heading `yaw`, at the impact
/// speed.
fn spawn_at_origin(
    world: &mut World,
    model: Arc<CarModel>,
    yaw: f32,
    cfg: &CrashConfig,
) -> Result<CarId, WorldError> {
    world.spawn_car(
        model,
        Spawn {
            position: Vec3::ZERO,
            yaw,
            speed_m_s: cfg.speed_kmh / 3.6,
        },
    )
}

/// A one-car scene: the impact phase, then settling; the car's report.
fn impact_and_settle(
    world: World,
    car: CarId,
    step: &mut Stepper<'_>,
    how: Impact,
    cfg: &CrashConfig,
) -> Result<CrashReport, WorldError> {
    let mut scene = Scene::new(world, &[car])?;
    scene.impact(step, how)?;
    scene.settle(step)?;
    scene.report(0, cfg)
}

/// Takes one tick of a world with the given inputs (normally `World::step`).
pub type Stepper<'a> = dyn FnMut(&mut World, &[(CarId, CarInput)]) -> TickStats + 'a;

/// Runs a crash scene on a render mesh.
pub fn run_crash(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<CrashReport, WorldError> {
    run_crash_of(crash_model(mesh, cfg)?, cfg)
}

/// [`run_crash`] on a model already built (`cfg.control_points` and
/// `cfg.materials` are then the model's business).
pub fn run_crash_of(model: Arc<CarModel>, cfg: &CrashConfig) -> Result<CrashReport, WorldError> {
    crash_scene(model, cfg, &mut |world, inputs| world.step(inputs))
}

/// [`run_crash`] with every tick taken by `step` (which must call
/// [`World::step`] with the inputs it is given): lets a caller time or watch
/// the ticks of exactly the run that is reported.
pub fn run_crash_with(
    mesh: &RenderMesh,
    cfg: &CrashConfig,
    step: &mut Stepper<'_>,
) -> Result<CrashReport, WorldError> {
    crash_scene(crash_model(mesh, cfg)?, cfg, step)
}

/// How a car leaves the barrier of the crash scene ([`run_rebound`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rebound {
    /// Speed at the first contact, m/s.
    pub impact_m_s: f32,
    /// Speed away from the barrier along the car's heading on the first
    /// tick after the contact ended (a contact lapsing while the car still
    /// moves towards the barrier does not count), m/s; `None` if the car
    /// was still touching it after the impact phase's 3 s (crushed solid
    /// against it, or pressed on by its own weight).
    pub leave_m_s: Option<f32>,
}

impl Rebound {
    /// The coefficient of restitution: the speed leaving the barrier over
    /// the speed hitting it (0: the car stays at the wall, 1: it bounces
    /// back as fast as it came).
    pub fn restitution(&self) -> Option<f32> {
        self.leave_m_s
            .filter(|_| self.impact_m_s > 0.0)
            .map(|v| v / self.impact_m_s)
    }
}

/// The crash scene's impact coasting on until the car has left the barrier
/// again: the rebound, which the crash scene itself (that backs off under
/// throttle once the car stops moving forward) does not show. The same run
/// as [`run_crash`] up to the tick the car stops.
pub fn run_rebound(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<Rebound, WorldError> {
    let (world, car) = crash_world(crash_model(mesh, cfg)?, cfg)?;
    let mut scene = Scene::new(world, &[car])?;
    scene.impact(&mut |world, inputs| world.step(inputs), Impact::UntilApart)?;
    let t = &scene.tracks[0];
    Ok(Rebound {
        impact_m_s: t.impact_speed.unwrap_or(0.0),
        leave_m_s: t.leave_m_s,
    })
}

/// The crash scene of a model, every tick taken by `step`.
fn crash_scene(
    model: Arc<CarModel>,
    cfg: &CrashConfig,
    step: &mut Stepper<'_>,
) -> Result<CrashReport, WorldError> {
    let (world, car) = crash_world(model, cfg)?;
    let mut scene = Scene::new(world, &[car])?;
    scene.impact(step, Impact::UntilStopped)?;
    scene.back_off(step)?;
    scene.settle(step)?;
    scene.report(0, cfg)
}

/// What one car's run looked like, tick by tick.
#[derive(Clone, Debug)]
struct Track {
    car: CarId,
    /// Heading at the start (unit, horizontal).
    heading: Vec3,
    mass_kg: f32,
    inertia: Vec3,
    start_y: f32,
    start_kinetic_j: f32,
    deviation_ok: bool,
    finite: bool,
    peak_decel_g: f32,
    /// Most control points in contact in one tick (mean per substep).
    peak_contact_points: f32,
    /// Length of the rest control points along the car's x axis, m.
    rest_length_m: f32,
    /// Largest shortening of the control points along the car's length, m.
    peak_crush_m: f32,
    max_tilt_deg: f32,
    max_energy_j: f32,
    /// Speed at the first contact, m/s (`None` before it).
    impact_speed: Option<f32>,
    max_speed_after: f32,
    /// Speed away from what it hit, along the heading, on the first
    /// coasting tick without contact after the impact that does not move
    /// on towards it, m/s.
    leave_m_s: Option<f32>,
    last_v: Vec3,
}

impl Track {
    fn energy(&self, s: &CarSnapshot, gravity: f32) -> f32 {
        let w = s.rotation.inverse() * s.angvel;
        0.5 * self.mass_kg * s.linvel.length_squared()
            + 0.5 * (self.inertia * w * w).element_sum()
            + self.mass_kg * gravity * (s.position.y - self.start_y)
    }
}

/// How the impact phase ends.
#[derive(Clone, Copy, Debug)]
enum Impact {
    /// Once something touched and every car has stopped moving forward (or
    /// [`IMPACT_S`] passed).
    UntilStopped,
    /// Once something touched and every car has left it again (or
    /// [`IMPACT_S`] passed).
    UntilApart,
    /// After this many seconds.
    For(f32),
}

/// A scene being run: the world and a track per watched car.
struct Scene {
    world: World,
    tracks: Vec<Track>,
}

impl Scene {
    fn new(world: World, cars: &[CarId]) -> Result<Self, WorldError> {
        let mut tracks = Vec::with_capacity(cars.len());
        for &car in cars {
            let s = world.snapshot(car)?;
            let model = world.model(car)?;
            let mut heading = s.rotation * Vec3::X;
            heading.y = 0.0;
            let heading = heading.normalize_or_zero();
            let mut t = Track {
                car,
                heading,
                mass_kg: model.mass_kg,
                inertia: model.principal_inertia(),
                start_y: s.position.y,
                start_kinetic_j: 0.0,
                deviation_ok: true,
                finite: true,
                peak_decel_g: 0.0,
                peak_contact_points: 0.0,
                rest_length_m: length_m(&model.control.rest),
                peak_crush_m: 0.0,
                max_tilt_deg: 0.0,
                max_energy_j: 0.0,
                impact_speed: None,
                max_speed_after: 0.0,
                leave_m_s: None,
                last_v: s.linvel,
            };
            t.start_kinetic_j = t.energy(&s, world.params().gravity_m_s2);
            t.max_energy_j = t.start_kinetic_j;
            tracks.push(t);
        }
        Ok(Self { world, tracks })
    }

    /// Records one tick; `coasting`: no engine drives the cars (energy and
    /// speed are checked), `contact`: the tick had contacts.
    fn watch(&mut self, coasting: bool, contact: bool) -> Result<(), WorldError> {
        let dt = self.world.params().sim.dt;
        let g = self.world.params().gravity_m_s2;
        for t in &mut self.tracks {
            let d = self.world.deformable(t.car)?;
            t.deviation_ok &= d.within_deviation(1e-4);
            t.finite &= d.positions().iter().all(|p| p.is_finite());
            let crush = t.rest_length_m - length_m(&d.positions()[..d.len()]);
            t.peak_crush_m = t.peak_crush_m.max(crush);
            let s = self.world.snapshot(t.car)?;
            t.finite &= s.position.is_finite() && s.linvel.is_finite() && s.angvel.is_finite();
            t.max_tilt_deg = t.max_tilt_deg.max(tilt_deg(s.rotation));
            if coasting {
                let decel = (t.last_v - s.linvel).dot(t.heading) / dt / g;
                t.peak_decel_g = t.peak_decel_g.max(decel);
                let points = self.world.contact_impulse(t.car)?.points;
                t.peak_contact_points = t.peak_contact_points.max(points);
                t.max_energy_j = t.max_energy_j.max(t.energy(&s, g));
                let speed = s.linvel.length();
                match t.impact_speed {
                    None if contact => t.impact_speed = Some(t.last_v.length()),
                    Some(_) => {
                        t.max_speed_after = t.max_speed_after.max(speed);
                        if t.leave_m_s.is_none() {
                            t.leave_m_s = leaving_m_s(s.linvel, t.heading, contact);
                        }
                    }
                    None => {}
                }
            }
            t.last_v = s.linvel;
        }
        Ok(())
    }

    fn tick(
        &mut self,
        step: &mut Stepper<'_>,
        input: CarInput,
        coasting: bool,
    ) -> Result<TickStats, WorldError> {
        let inputs: Vec<(CarId, CarInput)> = self.tracks.iter().map(|t| (t.car, input)).collect();
        let stats = step(&mut self.world, &inputs);
        self.watch(coasting, stats.contacts > 0)?;
        Ok(stats)
    }

    fn ticks(&self, seconds: f32) -> u64 {
        (seconds / self.world.params().sim.dt).ceil() as u64
    }

    /// The impact phase: no input, the cars coast into what they hit.
    fn impact(&mut self, step: &mut Stepper<'_>, how: Impact) -> Result<(), WorldError> {
        let limit = match how {
            Impact::For(s) => s,
            Impact::UntilStopped | Impact::UntilApart => IMPACT_S,
        };
        let mut touched = false;
        for _ in 0..self.ticks(limit) {
            let stats = self.tick(step, CarInput::default(), true)?;
            touched |= stats.contacts > 0;
            if matches!(how, Impact::UntilApart)
                && self.tracks.iter().all(|t| t.leave_m_s.is_some())
            {
                break;
            }
            if matches!(how, Impact::UntilStopped) && touched {
                let mut stopped = true;
                for t in &self.tracks {
                    stopped &= self.world.snapshot(t.car)?.linvel.dot(t.heading) <= 0.0;
                }
                if stopped {
                    break;
                }
            }
        }
        Ok(())
    }

    /// Reverse away from what was hit.
    fn back_off(&mut self, step: &mut Stepper<'_>) -> Result<(), WorldError> {
        let reverse = CarInput {
            throttle: -0.6,
            ..CarInput::default()
        };
        for _ in 0..self.ticks(BACK_OFF_S) {
            self.tick(step, reverse, false)?;
        }
        Ok(())
    }

    /// Brake and let the structure settle (until every car sleeps).
    fn settle(&mut self, step: &mut Stepper<'_>) -> Result<(), WorldError> {
        let hold = CarInput::BRAKE;
        for _ in 0..self.ticks(SETTLE_S) {
            self.tick(step, hold, false)?;
            let mut asleep = true;
            for t in &self.tracks {
                asleep &= self.world.is_asleep(t.car)?;
            }
            if asleep {
                break;
            }
        }
        Ok(())
    }

    /// The report of watched car `k`.
    fn report(&self, k: usize, cfg: &CrashConfig) -> Result<CrashReport, WorldError> {
        let t = &self.tracks[k];
        let world = &self.world;
        let car = t.car;
        let model = world.model(car)?;
        let damage = world.damage(car)?;
        let rest = &model.control.rest;
        let disp: Vec<Vec3> = damage.points().iter().map(|q| q.to_metres()).collect();
        let now: Vec<Vec3> = rest.iter().zip(&disp).map(|(p, d)| *p + *d).collect();
        let residual_crush_m = t.rest_length_m - length_m(&now);
        let order = sorted_by(rest, |p| p.x);
        let quarter = (rest.len() / 4).max(1);
        let mean =
            |idx: &[usize]| idx.iter().map(|&i| disp[i].length()).sum::<f32>() / idx.len() as f32;
        let d = world.deformable(car)?;
        let clamped_points = (0..d.len())
            .filter(|&i| d.positions()[i].distance(d.rest()[i]) >= d.max_deviation(i) - CLAMP_TOL_M)
            .count() as u32;
        let max_displacement_m = (0..d.len())
            .map(|i| d.positions()[i].distance(d.rest()[i]))
            .fold(0.0, f32::max);
        let ratio = |a: f32, b: f32| if b > 0.0 { a / b } else { 0.0 };
        Ok(CrashReport {
            speed_kmh: cfg.speed_kmh,
            control_points: cfg.control_points,
            ticks: world.tick(),
            residual_crush_m,
            peak_crush_m: t.peak_crush_m.max(residual_crush_m),
            front_displacement_m: mean(&order[order.len() - quarter..]),
            rear_displacement_m: mean(&order[..quarter]),
            max_deviation_ok: t.deviation_ok,
            finite: t.finite,
            peak_decel_g: t.peak_decel_g,
            peak_contact_points: t.peak_contact_points,
            state_digest: damage.digest(),
            max_roll_pitch_deg: t.max_tilt_deg,
            max_displacement_m,
            clamped_points,
            max_energy_ratio: ratio(t.max_energy_j, t.start_kinetic_j),
            rebound_speed_ratio: t.impact_speed.map_or(0.0, |v| ratio(t.max_speed_after, v)),
            damage: damage.points().to_vec(),
            rest_points: rest.clone(),
        })
    }
}

/// Extent of points along the car's length (its x axis), m.
fn length_m(points: &[Vec3]) -> f32 {
    let (lo, hi) = points
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.x), hi.max(p.x))
        });
    hi - lo
}

/// The speed of a car with velocity `v` and heading `heading` away from
/// what it hit, m/s, if it has left it: no contact, and not moving on
/// towards it (a contact that lapses while the car still moves on is
/// chatter, not the car leaving).
fn leaving_m_s(v: Vec3, heading: Vec3, contact: bool) -> Option<f32> {
    let away = -v.dot(heading);
    (!contact && away >= 0.0).then_some(away)
}

/// Angle between a body's up axis and the vertical, degrees (0 upright,
/// 180 on its roof): at least its roll and its pitch.
fn tilt_deg(rotation: glam::Quat) -> f32 {
    (rotation * Vec3::Y).y.clamp(-1.0, 1.0).acos().to_degrees()
}

/// Indices of `points` sorted by `key` (ties by index).
fn sorted_by(points: &[Vec3], key: impl Fn(&Vec3) -> f32) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| key(&points[a]).total_cmp(&key(&points[b])).then(a.cmp(&b)));
    order
}

/// Two identical cars head-on, each at the impact speed, against the same
/// car into the rigid wall at that speed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CarCarReport {
    /// The car into the rigid wall at `speed_kmh`.
    pub wall: CrashReport,
    /// The two cars of the head-on crash (each at `speed_kmh`).
    pub cars: [CrashReport; 2],
    /// Mean residual crush of the two cars over the wall crash's: about 1
    /// for two equal cars (the plane of symmetry is a rigid wall).
    pub car_car_to_wall_crush_ratio: f32,
}

/// Runs two identical cars of `mesh` head-on (each at `cfg.speed_kmh`, noses
/// `2 gap_m` apart) and the wall crash of `cfg` (`cfg.barrier` is ignored:
/// the comparison is with the full-width wall).
pub fn run_car_car(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<CarCarReport, WorldError> {
    let step = &mut |world: &mut World, inputs: &[(CarId, CarInput)]| world.step(inputs);
    let wall_cfg = CrashConfig {
        barrier: Barrier::Wall,
        ..cfg.clone()
    };
    let wall = run_crash(mesh, &wall_cfg)?;
    let model = crash_model(mesh, cfg)?;
    let mut world = empty_world(cfg)?;
    let nose = model.bounds.1.x;
    let speed = cfg.speed_kmh / 3.6;
    let a = world.spawn_car(
        model.clone(),
        Spawn {
            position: Vec3::ZERO,
            yaw: 0.0,
            speed_m_s: speed,
        },
    )?;
    let b = world.spawn_car(
        model,
        Spawn {
            position: Vec3::new(2.0 * (nose + cfg.gap_m), 0.0, 0.0),
            yaw: std::f32::consts::PI,
            speed_m_s: speed,
        },
    )?;
    let mut scene = Scene::new(world, &[a, b])?;
    scene.impact(step, Impact::UntilStopped)?;
    scene.back_off(step)?;
    scene.settle(step)?;
    let cars = [scene.report(0, cfg)?, scene.report(1, cfg)?];
    let mean = 0.5 * (cars[0].residual_crush_m + cars[1].residual_crush_m);
    Ok(CarCarReport {
        car_car_to_wall_crush_ratio: if wall.residual_crush_m > 0.0 {
            mean / wall.residual_crush_m
        } else {
            f32::NAN
        },
        wall,
        cars,
    })
}

/// A car sliding along a wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlideReport {
    /// The run (its `residual_crush_m` is the front's).
    pub run: CrashReport,
    /// Angle between the car's path and the wall, degrees.
    pub angle_deg: f32,
    /// Permanent shortening of the car along its length, m (the front's
    /// crush; a glancing slide should leave it within 2 cm).
    pub slide_front_crush_m: f32,
    /// Largest permanent inward displacement of a control point on the side
    /// that slid along the wall, m (the side dent).
    pub slide_side_dent_m: f32,
}

/// Runs a car at `cfg.speed_kmh` into a long wall on its left, its path at
/// `angle_deg` to the wall, the nearest corner `cfg.gap_m` from it; the car
/// coasts along the wall for two seconds, then brakes and settles.
pub fn run_wall_slide(
    mesh: &RenderMesh,
    cfg: &CrashConfig,
    angle_deg: f32,
) -> Result<SlideReport, WorldError> {
    let step = &mut |world: &mut World, inputs: &[(CarId, CarInput)]| world.step(inputs);
    let model = crash_model(mesh, cfg)?;
    let yaw = angle_deg.to_radians();
    let rot = glam::Quat::from_rotation_y(yaw);
    // Positive yaw turns the heading towards -Z (the car's left): the wall
    // runs along X on the -Z side.
    let (lo, hi) = model.bounds;
    let corners = [
        Vec3::new(lo.x, 0.0, lo.z),
        Vec3::new(hi.x, 0.0, lo.z),
        Vec3::new(lo.x, 0.0, hi.z),
        Vec3::new(hi.x, 0.0, hi.z),
    ];
    let near_z = corners
        .iter()
        .map(|c| (rot * *c).z)
        .fold(f32::INFINITY, f32::min);
    let travel = cfg.speed_kmh / 3.6 * 3.0;
    let mut world = empty_world(cfg)?;
    world.add_obstacle(Obstacle::Wall {
        centre: Vec3::new(0.5 * travel, 0.0, near_z - cfg.gap_m - 0.5),
        half_extents: Vec3::new(0.5 * travel + 2.0 * hi.x, 1.5, 0.5),
        yaw: 0.0,
    })?;
    let car = spawn_at_origin(&mut world, model, yaw, cfg)?;
    let run = impact_and_settle(world, car, step, Impact::For(2.0), cfg)?;
    // The left side: points in the left quarter of the width; inward is +Z.
    let order = sorted_by(&run.rest_points, |p| p.z);
    let quarter = (order.len() / 4).max(1);
    let side_dent = order[..quarter]
        .iter()
        .map(|&i| run.damage[i].to_metres().z)
        .fold(0.0f32, f32::max);
    Ok(SlideReport {
        angle_deg,
        slide_front_crush_m: run.residual_crush_m,
        slide_side_dent_m: side_dent,
        run,
    })
}

/// A rollover off the dolly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RolloverReport {
    /// The run.
    pub run: CrashReport,
    /// Mean permanent downward displacement of the top quarter of the
    /// control points (the roof), m.
    pub rollover_roof_crush_m: f32,
    /// Whether everything stayed finite and within the deviation bound.
    pub rollover_finite: bool,
    /// Whether the car turned past 90° (it rolled).
    pub rolled: bool,
    /// Turns about the car's long axis from the launch to rest, from the
    /// body's roll rate.
    pub turns: f32,
    /// Horizontal distance the centre of mass travelled from the launch to
    /// rest, m.
    pub travel_m: f32,
    /// Roll rate the trip gave the car ([`Dolly::launch`]), rad/s.
    pub launch_roll_rate_rad_s: f32,
    /// Speed of the centre of mass as it left the dolly, m/s.
    pub launch_speed_m_s: f32,
    /// The car's static stability factor
    /// ([`CarModel::static_stability_factor`]): the lower, the more easily
    /// and the further the car rolls.
    pub static_stability_factor: f32,
}

/// The dolly rollover of FMVSS 208 and SAE J2114 (the test by which US
/// regulation rolls a car): the car stands across a dolly on a 23° incline,
/// its leading side low with those tyres against a flange 229 mm above the
/// ground, and the dolly moves sideways at 48 km/h; when it stops (at 20 g or
/// more) the flange stops the low side's tyres, and the car pivots about
/// them and is thrown into a roll. Whether it goes over depends on its
/// static stability factor ([`CarModel::static_stability_factor`]) and the
/// speed.
///
/// Here the stop is one impulse at the tyres' line, perfectly plastic (the
/// textbook tripped-rollover model): the car keeps its angular momentum
/// about that line and leaves turning about it, the line at rest, at the
/// flange's height above a rigid apron that covers the floor (the apron is
/// an obstacle, so the landings dent the car; the ground below it is not).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dolly {
    /// Roll at the launch, degrees (leading side low).
    pub tilt_deg: f32,
    /// Sideways speed of the dolly when it stops, km/h.
    pub speed_kmh: f32,
    /// Height of the flange, where the low side's tyres touch it, above the
    /// apron, m.
    pub flange_m: f32,
    /// Thickness of the apron, m (thinner than the ride height).
    pub apron_m: f32,
}

impl Default for Dolly {
    /// SAE J2114's figures: 23°, 48 km/h (30 mph), a flange 229 mm (9 in)
    /// above the ground.
    fn default() -> Self {
        Self {
            tilt_deg: 23.0,
            speed_kmh: 48.0,
            flange_m: 0.229,
            apron_m: 0.08,
        }
    }
}

/// Least clearance under the body when it leaves the dolly, m.
pub const LAUNCH_CLEARANCE_M: f32 = 0.02;

impl Dolly {
    /// The car's pose and motion the instant the flange has stopped its low
    /// (left) side's tyres: rolled `tilt_deg` with that side low, the tyres'
    /// line `flange_m` above the apron, turning about the line with the
    /// angular momentum about it that the car had moving sideways (towards
    /// its left, -Z) at `speed_kmh`. At least [`LAUNCH_CLEARANCE_M`] is kept
    /// under the body.
    pub fn launch(&self, model: &CarModel) -> CarSnapshot {
        let rotation = glam::Quat::from_rotation_x(-self.tilt_deg.to_radians());
        let [_, front_left, _, rear_left] = model.tyre_contacts();
        // From the tyres' line to the centre of mass (the car frame's origin).
        let r = rotation * -(0.5 * (front_left + rear_left));
        let axis = rotation * Vec3::X;
        let v = Vec3::new(0.0, 0.0, -self.speed_kmh / 3.6);
        let momentum = model.mass_kg * axis.dot(r.cross(v));
        let r_perp = r - axis * axis.dot(r);
        let inertia = model.principal_inertia().x + model.mass_kg * r_perp.length_squared();
        let angvel = axis * (momentum / inertia);
        let lowest = (model.control.rest.iter())
            .map(|&p| (rotation * p).y)
            .fold(f32::INFINITY, f32::min);
        let y =
            (self.apron_m + self.flange_m + r.y).max(self.apron_m + LAUNCH_CLEARANCE_M - lowest);
        CarSnapshot {
            position: Vec3::new(0.0, y, 0.0),
            rotation,
            linvel: angvel.cross(r),
            angvel,
            at_rest: false,
        }
    }
}

/// Runs a car off the default [`Dolly`]: it rolls over on the apron (if it
/// is tripped hard enough for its track and centre of mass), then brakes and
/// settles (`cfg.speed_kmh` is not used: the dolly sets the speed).
pub fn run_rollover(mesh: &RenderMesh, cfg: &CrashConfig) -> Result<RolloverReport, WorldError> {
    run_rollover_on(mesh, cfg, &Dolly::default())
}

/// [`run_rollover`] off a given dolly.
pub fn run_rollover_on(
    mesh: &RenderMesh,
    cfg: &CrashConfig,
    dolly: &Dolly,
) -> Result<RolloverReport, WorldError> {
    let model = crash_model(mesh, cfg)?;
    let mut world = empty_world(cfg)?;
    let far = dolly.speed_kmh / 3.6 * 4.0 + 20.0;
    world.add_obstacle(Obstacle::Box {
        centre: Vec3::ZERO,
        half_extents: Vec3::new(far, 0.5 * dolly.apron_m, far),
        yaw: 0.0,
    })?;
    let ssf = model.static_stability_factor();
    let launch = dolly.launch(&model);
    let car = spawn_at_origin(&mut world, model, 0.0, cfg)?;
    world.place(car, launch)?;
    let dt = cfg.sim.dt;
    let (mut roll_rad, mut at) = (0.0f32, launch.position);
    let step = &mut |world: &mut World, inputs: &[(CarId, CarInput)]| {
        let stats = world.step(inputs);
        if let Ok(s) = world.snapshot(car) {
            roll_rad += (s.rotation * Vec3::X).dot(s.angvel) * dt;
            at = s.position;
        }
        stats
    };
    let run = impact_and_settle(world, car, step, Impact::For(4.0), cfg)?;
    let travel = at - launch.position;
    let order = sorted_by(&run.rest_points, |p| p.y);
    let quarter = (order.len() / 4).max(1);
    let roof = &order[order.len() - quarter..];
    let roof_crush = roof
        .iter()
        .map(|&i| -run.damage[i].to_metres().y)
        .sum::<f32>()
        / roof.len() as f32;
    Ok(RolloverReport {
        rollover_roof_crush_m: roof_crush,
        rollover_finite: run.finite && run.max_deviation_ok,
        rolled: run.max_roll_pitch_deg > 90.0,
        turns: roll_rad.abs() / std::f32::consts::TAU,
        travel_m: Vec3::new(travel.x, 0.0, travel.z).length(),
        launch_roll_rate_rad_s: launch.angvel.length(),
        launch_speed_m_s: launch.linvel.length(),
        static_stability_factor: ssf,
        run,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn a_car_leaves_only_once_out_of_contact_and_moving_away() {
        let heading = Vec3::X;
        let back = Vec3::new(-3.0, 0.5, 0.0);
        assert_eq!(leaving_m_s(back, heading, true), None);
        assert_eq!(leaving_m_s(back, heading, false), Some(3.0));
        // Contact lapsing while the car still creeps on: not a departure
        // (the Cordo Super 500 at 200 km/h read -0.003 before).
        assert_eq!(leaving_m_s(Vec3::X * 0.01, heading, false), None);
        assert_eq!(leaving_m_s(Vec3::ZERO, heading, false), Some(0.0));
    }

    #[test]
    fn tilt_is_roll_or_pitch_and_180_on_the_roof() {
        assert!(tilt_deg(Quat::IDENTITY).abs() < 0.05);
        // Yaw alone is no tilt (f32 acos near 1 resolves about 0.02°).
        assert!(tilt_deg(Quat::from_rotation_y(2.0)).abs() < 0.05);
        let roll = Quat::from_rotation_x(30f32.to_radians());
        assert!((tilt_deg(roll) - 30.0).abs() < 1e-2);
        let pitch = Quat::from_rotation_z(-50f32.to_radians());
        assert!((tilt_deg(pitch) - 50.0).abs() < 1e-2);
        let roof = Quat::from_rotation_x(std::f32::consts::PI);
        assert!((tilt_deg(roof) - 180.0).abs() < 1e-2);
    }

    /// The flange stops the low side's tyres and nothing else: the tyres'
    /// line is at rest after the trip, the car's angular momentum about it
    /// is what it was sliding sideways, no energy is made, the line is at
    /// the flange's height and the body clears the apron.
    #[test]
    fn the_dolly_trip_stops_the_low_tyres_and_keeps_the_momentum_about_them() {
        let model = CarModel::new(&crate::mesh::default_car(), 60, 1270.0).unwrap();
        let dolly = Dolly::default();
        let s = dolly.launch(&model);
        let [_, front_left, _, rear_left] = model.tyre_contacts();
        let line = s.position + s.rotation * (0.5 * (front_left + rear_left));
        let at_line = s.linvel + s.angvel.cross(line - s.position);
        assert!(at_line.length() < 1e-4, "tyres move at {at_line}");
        assert!(
            (line.y - dolly.apron_m - dolly.flange_m).abs() < 1e-4,
            "{line}"
        );
        let axis = s.rotation * Vec3::X;
        let r = s.position - line;
        let v0 = Vec3::new(0.0, 0.0, -dolly.speed_kmh / 3.6);
        let before = model.mass_kg * axis.dot(r.cross(v0));
        let i_x = model.principal_inertia().x;
        let after = model.mass_kg * axis.dot(r.cross(s.linvel)) + i_x * axis.dot(s.angvel);
        assert!(
            (after - before).abs() < 1e-3 * before.abs(),
            "{before} -> {after}"
        );
        let kinetic =
            |v: Vec3, w: f32| 0.5 * model.mass_kg * v.length_squared() + 0.5 * i_x * w * w;
        let (k0, k1) = (kinetic(v0, 0.0), kinetic(s.linvel, s.angvel.length()));
        assert!(k1 < k0 && k1 > 0.2 * k0, "{k0} J -> {k1} J");
        let lowest = (model.control.rest.iter())
            .map(|&p| (s.position + s.rotation * p).y)
            .fold(f32::INFINITY, f32::min);
        assert!(
            lowest >= dolly.apron_m + LAUNCH_CLEARANCE_M - 1e-4,
            "{lowest}"
        );
    }

    #[test]
    fn sorted_by_breaks_ties_by_index() {
        let pts = [Vec3::X, Vec3::ZERO, Vec3::X, -Vec3::X];
        assert_eq!(sorted_by(&pts, |p| p.x), vec![3, 1, 0, 2]);
    }

    #[test]
    fn energy_counts_motion_spin_and_height() {
        let t = Track {
            car: CarId(0),
            heading: Vec3::X,
            mass_kg: 1000.0,
            inertia: Vec3::new(100.0, 200.0, 300.0),
            start_y: 0.5,
            start_kinetic_j: 0.0,
            deviation_ok: true,
            finite: true,
            peak_decel_g: 0.0,
            peak_contact_points: 0.0,
            rest_length_m: 0.0,
            peak_crush_m: 0.0,
            max_tilt_deg: 0.0,
            max_energy_j: 0.0,
            impact_speed: None,
            max_speed_after: 0.0,
            leave_m_s: None,
            last_v: Vec3::ZERO,
        };
        let s = CarSnapshot {
            position: Vec3::new(3.0, 1.5, 0.0),
            rotation: Quat::IDENTITY,
            linvel: Vec3::new(10.0, 0.0, 0.0),
            angvel: Vec3::new(0.0, 2.0, 0.0),
            at_rest: false,
        };
        // 0.5·1000·100 + 0.5·200·4 + 1000·9.81·1.0
        let e = t.energy(&s, 9.81);
        assert!((e - (50_000.0 + 400.0 + 9_810.0)).abs() < 0.5, "{e}");
    }
}
