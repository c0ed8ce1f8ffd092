//! The world type: construction, spawning and read access.

use std::sync::Arc;

use glam::{Quat, Vec3};
use rapier3d::control::{DynamicRayCastVehicleController, WheelTuning};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::car::Car;
use super::car_model::{CarModel, WHEEL_RADIUS_M};
use super::damage::DamageState;
use super::error::WorldError;
use super::input::CarInput;
use super::obstacle::Obstacle;
use crate::digest::{Digest, Digester};
use crate::solver::{Deformable, SimParams};

/// A car's id: its index in spawn order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CarId(pub u32);

/// World-wide parameters (data, not constants in code).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldParams {
    /// Deformation solver and tick.
    pub sim: SimParams,
    /// Gravity, m/s² (downwards).
    pub gravity_m_s2: f32,
    /// Drive force per rear wheel at full throttle for a car of the default
    /// car's mass ([`crate::mesh::DEFAULT_CAR_MASS_KG`]), N; scaled with
    /// each car's mass.
    pub engine_force_n: f32,
    /// Brake impulse scale per wheel at full brake, for a car of the
    /// default car's mass; scaled with each car's mass.
    pub brake: f32,
    /// Front-wheel steering angle at full lock, rad.
    pub max_steer_rad: f32,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            sim: SimParams::default(),
            gravity_m_s2: 9.81,
            engine_force_n: 3000.0,
            brake: 40.0,
            max_steer_rad: 0.55,
        }
    }
}

/// Where and how a car enters the world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spawn {
    /// Position on the ground (x, z; y is set to the ride height).
    pub position: Vec3,
    /// Heading about +Y, radians (0 faces +X).
    pub yaw: f32,
    /// Initial forward speed, m/s.
    pub speed_m_s: f32,
}

/// A car's rigid state for rendering or replication.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarSnapshot {
    /// Position of the car-frame origin.
    pub position: Vec3,
    /// Orientation.
    pub rotation: Quat,
    /// Linear velocity, m/s.
    pub linvel: Vec3,
    /// Angular velocity, rad/s.
    pub angvel: Vec3,
    /// Whether the rigid body is asleep.
    pub at_rest: bool,
}

/// What a car's contacts (obstacles, other cars; not the ground under its
/// wheels, nor gravity) gave its body in one tick, from the change of its
/// momentum over the tick's substeps: how hard it hit, for audio, haptics or
/// a camera shake, and where the push acted relative to the centre of mass
/// (an angular impulse over a linear one is the push's lever arm).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactImpulse {
    /// Linear impulse, N·s (world frame).
    pub linear_ns: Vec3,
    /// Angular impulse about the centre of mass, N·m·s (world frame).
    pub angular_nms: Vec3,
    /// Control points the contacts held, on average over the tick's
    /// substeps: how many points carried the push (points pressed into the
    /// ground count too, though the ground's push is not in the impulses).
    pub points: f32,
}

pub(super) const GROUP_GROUND: Group = Group::GROUP_1;
pub(super) const GROUP_CAR: Group = Group::GROUP_2;
pub(super) const GROUP_OBSTACLE: Group = Group::GROUP_3;
/// Collider user data: kind in the high 64 bits, index in the low.
pub(super) const KIND_OBSTACLE: u128 = 1 << 64;
pub(super) const KIND_CAR: u128 = 2 << 64;
/// Suspension rest length, m.
const SUSPENSION_REST_M: f32 = 0.25;
/// Height of the suspension mount above the wheel hub, m. With the rest
/// length this hangs an unloaded wheel 0.2 m below the body's lowest point;
/// the static sag (g / 4 / stiffness = 8 cm) leaves about 12 cm of clearance.
const MOUNT_ABOVE_HUB_M: f32 = 0.05;
/// Ride height of the lowest body point over the ground at spawn, m.
pub(super) const SPAWN_CLEARANCE_M: f32 = 0.12;

/// Cars and obstacles at a fixed tick. See the module docs.
pub struct World {
    pub(super) params: WorldParams,
    pub(super) physics: PhysicsWorld,
    pub(super) cars: Vec<Car>,
    pub(super) obstacles: Vec<Obstacle>,
    /// World AABB of each obstacle `(min, max)`.
    pub(super) obstacle_aabbs: Vec<(Vec3, Vec3)>,
    pub(super) obstacle_colliders: Vec<ColliderHandle>,
    pub(super) tick: u64,
    /// Colliders were added since rapier last built its query tree: the
    /// broad phase must scan them itself (a car spawned fast just in front
    /// of a wall would otherwise pass it in its first tick).
    pub(super) queries_stale: bool,
    /// Threads for the islands' deformation (1: the calling thread only).
    /// Not part of the state: every count gives the same bits.
    pub(super) threads: usize,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("tick", &self.tick)
            .field("cars", &self.cars.len())
            .field("obstacles", &self.obstacles.len())
            .finish()
    }
}

impl World {
    /// Threads the deformation of independent islands (cars that cannot
    /// touch each other this tick) may use; 1 (the default) solves them on
    /// the calling thread. The result is bit-identical for any count.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// See [`World::set_threads`].
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// An empty world: flat ground at y = 0 and nothing else.
    pub fn new(params: WorldParams) -> Result<Self, WorldError> {
        params
            .sim
            .validate()
            .map_err(|e| WorldError::Deform(crate::solver::DeformError::Params(e)))?;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, -params.gravity_m_s2, 0.0);
        physics.integration_parameters.dt = params.sim.dt;
        let ground = ColliderBuilder::cuboid(2000.0, 1.0, 2000.0)
            .translation(Vector::new(0.0, -1.0, 0.0))
            .friction(1.0)
            .collision_groups(InteractionGroups::new(
                GROUP_GROUND,
                GROUP_CAR,
                InteractionTestMode::And,
            ));
        physics.insert_collider(ground, None);
        Ok(Self {
            params,
            physics,
            cars: Vec::new(),
            obstacles: Vec::new(),
            obstacle_aabbs: Vec::new(),
            obstacle_colliders: Vec::new(),
            tick: 0,
            queries_stale: true,
            threads: 1,
        })
    }

    /// Adds a static obstacle.
    pub fn add_obstacle(&mut self, obstacle: Obstacle) -> Result<(), WorldError> {
        if !obstacle.is_valid() {
            return Err(WorldError::Obstacle(format!("{obstacle:?}")));
        }
        let (shape, at, rot) = obstacle.shape();
        let pose = Pose::from_parts(at, rot);
        let aabb = shape.compute_aabb(&pose);
        let collider = ColliderBuilder::new(shape)
            .position(pose)
            .user_data(KIND_OBSTACLE | self.obstacles.len() as u128)
            .collision_groups(InteractionGroups::new(
                GROUP_OBSTACLE,
                Group::NONE,
                InteractionTestMode::And,
            ));
        let handle = self.physics.insert_collider(collider, None);
        self.obstacles.push(obstacle);
        self.queries_stale = true;
        self.obstacle_aabbs.push((aabb.mins, aabb.maxs));
        self.obstacle_colliders.push(handle);
        Ok(())
    }

    /// Spawns a car of `model`; returns its id.
    pub fn spawn_car(&mut self, model: Arc<CarModel>, spawn: Spawn) -> Result<CarId, WorldError> {
        if !(spawn.position.is_finite() && spawn.yaw.is_finite() && spawn.speed_m_s.is_finite()) {
            return Err(WorldError::Spawn(format!("{spawn:?}")));
        }
        let id = CarId(self.cars.len() as u32);
        let deform = Deformable::new(
            &model.control,
            &model.materials,
            &model.table,
            &self.params.sim,
        )?;
        let rot = Quat::from_rotation_y(spawn.yaw);
        let y = -model.bounds.0.y + SPAWN_CLEARANCE_M;
        let pos = Vector::new(spawn.position.x, y, spawn.position.z);
        let inertia = model.principal_inertia();
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(pos, rot))
            .linvel(rot * Vec3::X * spawn.speed_m_s)
            .additional_mass_properties(MassProperties::new(Vec3::ZERO, model.mass_kg, inertia))
            .can_sleep(true);
        let hull = SharedShape::convex_hull(&model.control.rest)
            .ok_or_else(|| WorldError::Spawn("control hull is degenerate".into()))?;
        let collider = ColliderBuilder::new(hull)
            .density(0.0)
            .friction(0.6)
            .user_data(KIND_CAR | u128::from(id.0))
            .collision_groups(InteractionGroups::new(
                GROUP_CAR,
                GROUP_GROUND,
                InteractionTestMode::And,
            ));
        let (body, collider) = self.physics.insert(body, collider);
        let mut vehicle = DynamicRayCastVehicleController::new(body);
        let tuning = WheelTuning {
            suspension_stiffness: 30.0,
            suspension_compression: 3.3,
            suspension_damping: 5.5,
            max_suspension_travel: 0.25,
            side_friction_stiffness: 1.0,
            friction_slip: 2.0,
            max_suspension_force: 40_000.0,
        };
        for hub in model.wheel_hubs() {
            vehicle.add_wheel(
                hub + Vec3::Y * MOUNT_ABOVE_HUB_M,
                -Vec3::Y,
                // Axle along +Z: with rapier's convention the wheels then
                // roll the car towards +X under positive engine force.
                Vec3::Z,
                SUSPENSION_REST_M,
                WHEEL_RADIUS_M,
                &tuning,
            );
        }
        let n = model.control.len();
        self.queries_stale = true;
        self.cars.push(Car {
            hull_points: model.control.rest.clone(),
            hull_age: 0,
            model,
            body,
            collider,
            vehicle,
            deform,
            input: CarInput::default(),
            settled_ticks: 0,
            asleep: false,
            damage: DamageState::new(n),
            contacts: 0,
            handed_back: None,
            settle_anchor: None,
            impulse: ContactImpulse::default(),
        });
        Ok(id)
    }

    /// Puts a car's body at `snapshot`'s pose with its velocities (a
    /// respawn, or a scene that starts in flight, as a car thrown off a
    /// dolly); its deformation and damage are kept, and it wakes. Typed
    /// error for an unknown car or a non-finite or non-unit state.
    pub fn place(&mut self, id: CarId, snapshot: CarSnapshot) -> Result<(), WorldError> {
        let CarSnapshot {
            position,
            rotation,
            linvel,
            angvel,
            ..
        } = snapshot;
        let unit = rotation.is_finite() && (rotation.length() - 1.0).abs() < 1e-4;
        if !(unit && position.is_finite() && linvel.is_finite() && angvel.is_finite()) {
            return Err(WorldError::Spawn(format!("{snapshot:?}")));
        }
        let car = self
            .cars
            .get_mut(id.0 as usize)
            .ok_or(WorldError::NoSuchCar(id.0))?;
        let rb = &mut self.physics.bodies[car.body];
        rb.set_position(Pose::from_parts(position, rotation.normalize()), true);
        rb.set_linvel(linvel, true);
        rb.set_angvel(angvel, true);
        car.asleep = false;
        car.settled_ticks = 0;
        car.settle_anchor = None;
        self.queries_stale = true;
        Ok(())
    }

    /// The parameters.
    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    /// Ticks stepped so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Number of cars.
    pub fn car_count(&self) -> usize {
        self.cars.len()
    }

    /// The obstacles, in insertion order.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    fn car(&self, id: CarId) -> Result<&Car, WorldError> {
        self.cars
            .get(id.0 as usize)
            .ok_or(WorldError::NoSuchCar(id.0))
    }

    /// A car's model.
    pub fn model(&self, id: CarId) -> Result<&Arc<CarModel>, WorldError> {
        Ok(&self.car(id)?.model)
    }

    /// A car's authoritative damage state.
    pub fn damage(&self, id: CarId) -> Result<&DamageState, WorldError> {
        Ok(&self.car(id)?.damage)
    }

    /// A car's deformable state (float positions; for tests and tools).
    pub fn deformable(&self, id: CarId) -> Result<&Deformable, WorldError> {
        Ok(&self.car(id)?.deform)
    }

    /// Whether a car's deformation is asleep.
    pub fn is_asleep(&self, id: CarId) -> Result<bool, WorldError> {
        Ok(self.car(id)?.asleep)
    }

    /// A car's rigid state.
    pub fn snapshot(&self, id: CarId) -> Result<CarSnapshot, WorldError> {
        let car = self.car(id)?;
        let rb = &self.physics.bodies[car.body];
        Ok(CarSnapshot {
            position: rb.translation(),
            rotation: *rb.rotation(),
            linvel: rb.linvel(),
            angvel: rb.angvel(),
            at_rest: rb.is_sleeping(),
        })
    }

    /// What the car's contacts gave its body in the last tick (zero if it
    /// touched nothing).
    pub fn contact_impulse(&self, id: CarId) -> Result<ContactImpulse, WorldError> {
        Ok(self.car(id)?.impulse)
    }

    /// Digest of every car's quantised damage state, in id order.
    pub fn state_digest(&self) -> Digest {
        let mut d = Digester::new();
        d.u32(self.cars.len() as u32);
        for car in &self.cars {
            d.u64(car.damage.digest().0);
        }
        d.finish()
    }

    /// Digest of every car's rigid state bits and damage (for determinism
    /// tests of the whole simulation, not only the damage).
    pub fn full_digest(&self) -> Digest {
        let mut d = Digester::new();
        d.u64(self.state_digest().0);
        for car in &self.cars {
            let rb = &self.physics.bodies[car.body];
            let t = rb.translation();
            let r = *rb.rotation();
            for v in [t.x, t.y, t.z, r.x, r.y, r.z, r.w] {
                d.f32(v);
            }
            for p in car.deform.positions() {
                for c in p.to_array() {
                    d.f32(c);
                }
            }
        }
        d.finish()
    }
}
