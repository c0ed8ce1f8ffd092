//! Determinism of the whole world and a golden digest of the default car's
//! crash, so that any change in results is seen.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::scenario::{run_crash, CrashConfig};
use crumple_shared::world::{CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

/// Three cars: one into a wall, two into each other, for 600 ticks.
fn scene() -> (u64, u64) {
    let model = Arc::new(CarModel::new(&default_car(), 60, 1270.0).unwrap());
    let mut w = World::new(WorldParams::default()).unwrap();
    w.add_obstacle(Obstacle::Wall {
        centre: Vec3::new(12.0, 0.0, 0.0),
        half_extents: Vec3::new(0.5, 1.0, 5.0),
        yaw: 0.2,
    })
    .unwrap();
    w.add_obstacle(Obstacle::Post {
        centre: Vec3::new(0.0, 0.0, 12.0),
        radius: 0.2,
        height: 2.0,
    })
    .unwrap();
    let spawns = [
        (Vec3::new(0.0, 0.0, 0.0), 0.0, 14.0),
        (Vec3::new(-10.0, 0.0, 20.0), 0.0, 12.0),
        (Vec3::new(10.0, 0.0, 20.3), std::f32::consts::PI, 12.0),
    ];
    let ids: Vec<_> = spawns
        .iter()
        .map(|&(position, yaw, speed_m_s)| {
            w.spawn_car(
                model.clone(),
                Spawn {
                    position,
                    yaw,
                    speed_m_s,
                },
            )
            .unwrap()
        })
        .collect();
    for t in 0..600u32 {
        let inputs: Vec<_> = ids
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let phase = (t / 60 + k as u32) % 3;
                let input = CarInput {
                    throttle: [0.8, -0.4, 0.0][phase as usize],
                    brake: 0.0,
                    steer: [0.0, 0.3, -0.2][phase as usize],
                };
                (id, input)
            })
            .collect();
        w.step(&inputs);
    }
    (w.state_digest().0, w.full_digest().0)
}

#[test]
fn six_hundred_ticks_twice_give_identical_digests() {
    let a = scene();
    let b = scene();
    assert_eq!(a, b);
}

/// Golden digest of the default car's 50 km/h wall crash. If a change to
/// the core moves any control point by one quantum, this fails: update the
/// constant only for a change in results that is intended, and say so.
const GOLDEN_CRASH_50: &str = "0636604ba40d0aa3";

#[test]
fn golden_digest_of_the_default_crash() {
    let r = run_crash(&default_car(), &CrashConfig::default()).unwrap();
    assert_eq!(r.state_digest.to_string(), GOLDEN_CRASH_50);
}
