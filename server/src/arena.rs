//! The embedded default scene: a walled arena with posts and boxes, cars on a
//! ring, and the built-in AI that drives every car no client drives.
//!
//! The AI is deterministic: a seeded generator picks targets; it steers
//! toward them at full throttle, and after an impact (a sudden loss of
//! forward speed) or when stuck it reverses for a while and picks another
//! target, so the cars crash again and again.

use std::f32::consts::PI;
use std::sync::Arc;

use glam::Vec3;

use crumple_shared::mesh::default_car;
use crumple_shared::rng::SplitMix64;
use crumple_shared::world::{
    CarId, CarInput, CarModel, CarSnapshot, Obstacle, Spawn, World, WorldError, WorldParams,
};

/// Half the side of the square arena, m.
pub const ARENA_HALF_M: f32 = 30.0;
/// Mass of every car, kg.
const CAR_MASS_KG: f32 = 1270.0;

/// The built world and what the AI aims at.
#[derive(Debug)]
pub struct Arena {
    /// The world with every obstacle and car.
    pub world: World,
    /// The car ids, in spawn order.
    pub cars: Vec<CarId>,
    /// Points the AI drives at (obstacles and wall spots).
    pub targets: Vec<Vec3>,
}

impl Arena {
    /// Builds the default scene with `cars` cars of `control_points` points
    /// at `tick_hz`.
    pub fn build(cars: u32, control_points: u32, tick_hz: u32) -> Result<Self, WorldError> {
        let model = Arc::new(CarModel::new(&default_car(), control_points, CAR_MASS_KG)?);
        Self::build_with(cars, tick_hz, &[model])
    }

    /// Builds the default scene with `cars` cars at `tick_hz`, car `i` of
    /// model `models[i % models.len()]` (no models: the default car at 60
    /// points).
    pub fn build_with(
        cars: u32,
        tick_hz: u32,
        models: &[Arc<CarModel>],
    ) -> Result<Self, WorldError> {
        if models.is_empty() {
            return Self::build(cars, 60, tick_hz);
        }
        let mut params = WorldParams::default();
        params.sim.dt = 1.0 / tick_hz.max(1) as f32;
        let mut world = World::new(params)?;
        let h = ARENA_HALF_M;
        let wall = |centre: Vec3, yaw: f32| Obstacle::Wall {
            centre,
            half_extents: Vec3::new(h + 0.5, 1.0, 0.5),
            yaw,
        };
        let mut targets = Vec::new();
        for (c, yaw) in [
            (Vec3::new(0.0, 0.0, h), 0.0),
            (Vec3::new(0.0, 0.0, -h), 0.0),
            (Vec3::new(h, 0.0, 0.0), PI / 2.0),
            (Vec3::new(-h, 0.0, 0.0), PI / 2.0),
        ] {
            world.add_obstacle(wall(c, yaw))?;
            targets.push(c * 0.95);
            let side = Vec3::new(c.z, 0.0, c.x) * 0.4;
            targets.push(c * 0.95 + side);
        }
        for (x, z) in [(-10.0, -10.0), (10.0, -10.0), (-10.0, 10.0), (10.0, 10.0)] {
            world.add_obstacle(Obstacle::Post {
                centre: Vec3::new(x, 0.0, z),
                radius: 0.3,
                height: 2.0,
            })?;
            targets.push(Vec3::new(x, 0.0, z));
        }
        for (x, z, yaw) in [(0.0, 0.0, 0.3), (16.0, -6.0, 0.0), (-16.0, 6.0, 1.0)] {
            world.add_obstacle(Obstacle::Box {
                centre: Vec3::new(x, 0.0, z),
                half_extents: Vec3::new(1.5, 0.75, 1.5),
                yaw,
            })?;
            targets.push(Vec3::new(x, 0.0, z));
        }
        let mut ids = Vec::new();
        for i in 0..cars {
            // Rings of up to 12 cars, facing along the ring.
            let ring = (i / 12) as f32;
            let a = (i % 12) as f32 / 12.0 * 2.0 * PI + ring * 0.26;
            let r = 22.0 - ring * 5.0;
            let position = Vec3::new(r * a.cos(), 0.0, r * a.sin());
            ids.push(world.spawn_car(
                models[i as usize % models.len()].clone(),
                Spawn {
                    position,
                    yaw: -a - PI / 2.0,
                    speed_m_s: 0.0,
                },
            )?);
        }
        Ok(Self {
            world,
            cars: ids,
            targets,
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Drive,
    Reverse,
}

/// The AI of one car.
#[derive(Clone, Debug)]
pub struct Driver {
    rng: SplitMix64,
    target: Vec3,
    phase: Phase,
    ticks: u32,
    last_speed: f32,
    reverse_steer: f32,
    /// Impacts detected so far.
    pub impacts: u32,
}

/// Loss of forward speed in one tick that counts as an impact, m/s.
const IMPACT_DV_M_S: f32 = 1.5;

impl Driver {
    /// The AI of car number `index` under `seed`.
    pub fn new(seed: u64, index: u32, targets: &[Vec3]) -> Self {
        let mut rng =
            SplitMix64::new(seed ^ (u64::from(index) + 1).wrapping_mul(0xA24B_AED4_963E_E407));
        let target = pick(&mut rng, targets);
        Self {
            rng,
            target,
            phase: Phase::Drive,
            ticks: 0,
            last_speed: 0.0,
            reverse_steer: 0.0,
            impacts: 0,
        }
    }

    /// This tick's input for the car whose rigid state is `snap`.
    pub fn input(&mut self, snap: &CarSnapshot, targets: &[Vec3], tick_hz: u32) -> CarInput {
        let hz = tick_hz.max(1);
        let forward = snap.rotation * Vec3::X;
        let speed = snap.linvel.dot(forward);
        self.ticks += 1;
        match self.phase {
            Phase::Drive => {
                let impact = self.last_speed > 3.0 && self.last_speed - speed > IMPACT_DV_M_S;
                let stuck = self.ticks > 2 * hz && speed.abs() < 0.3;
                let too_long = self.ticks > 10 * hz;
                let to = self.target - snap.position;
                let arrived = Vec3::new(to.x, 0.0, to.z).length() < 2.0;
                if impact {
                    self.impacts += 1;
                }
                if impact || stuck || too_long {
                    self.phase = Phase::Reverse;
                    self.ticks = 0;
                    self.reverse_steer = if self.rng.unit() < 0.5 { -0.6 } else { 0.6 };
                } else if arrived {
                    self.target = pick(&mut self.rng, targets);
                }
            }
            Phase::Reverse => {
                if self.ticks > hz + hz / 4 {
                    self.phase = Phase::Drive;
                    self.ticks = 0;
                    self.target = pick(&mut self.rng, targets);
                }
            }
        }
        self.last_speed = speed;
        match self.phase {
            Phase::Drive => CarInput {
                throttle: THROTTLE_SIGN,
                brake: 0.0,
                steer: steer_toward(snap, self.target),
            },
            Phase::Reverse => CarInput {
                throttle: -0.7 * THROTTLE_SIGN,
                brake: 0.0,
                steer: self.reverse_steer,
            },
        }
    }
}

fn pick(rng: &mut SplitMix64, targets: &[Vec3]) -> Vec3 {
    targets
        .get(rng.below(targets.len()))
        .copied()
        .unwrap_or(Vec3::ZERO)
}

/// Steering (+1 full left) that turns the car's nose toward `target`.
fn steer_toward(snap: &CarSnapshot, target: Vec3) -> f32 {
    let yaw_of = |v: Vec3| (-v.z).atan2(v.x);
    let forward = snap.rotation * Vec3::X;
    let to = target - snap.position;
    let mut d = yaw_of(to) - yaw_of(forward);
    while d > PI {
        d -= 2.0 * PI;
    }
    while d < -PI {
        d += 2.0 * PI;
    }
    (d * STEER_SIGN * 2.0).clamp(-1.0, 1.0)
}

/// +1 when a positive steer turns a car that drives forwards toward positive yaw (left).
const STEER_SIGN: f32 = 1.0;
/// The throttle that drives the car nose first (+1: the core's wheel axle
/// fix made positive throttle drive forward; `arena_ai_steers_toward_and_crashes`
/// checks it).
const THROTTLE_SIGN: f32 = 1.0;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn arena_ai_steers_toward_and_crashes() {
        let mut arena = Arena::build(2, 24, 60).unwrap();
        let mut ai: Vec<Driver> = (0..2).map(|i| Driver::new(7, i, &arena.targets)).collect();
        for _ in 0..60 * 12 {
            let inputs: Vec<_> = arena
                .cars
                .iter()
                .zip(&mut ai)
                .map(|(&c, d)| {
                    let s = arena.world.snapshot(c).unwrap();
                    (c, d.input(&s, &arena.targets, 60))
                })
                .collect();
            arena.world.step(&inputs);
        }
        let impacts: u32 = ai.iter().map(|d| d.impacts).sum();
        let damaged = arena
            .cars
            .iter()
            .filter(|&&c| {
                arena
                    .world
                    .damage(c)
                    .unwrap()
                    .points()
                    .iter()
                    .any(|q| q.0 != [0; 3])
            })
            .count();
        assert!(impacts >= 2, "impacts {impacts}");
        assert!(damaged >= 1, "damaged {damaged}");
    }

    #[test]
    fn splitmix_is_seeded() {
        let a: Vec<u64> = {
            let mut r = SplitMix64::new(3);
            (0..4).map(|_| r.next_u64()).collect()
        };
        let mut r = SplitMix64::new(3);
        assert_eq!(a, (0..4).map(|_| r.next_u64()).collect::<Vec<_>>());
        assert!((0..100).all(|_| r.unit() < 1.0));
    }
}
