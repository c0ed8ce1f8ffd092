//! Determinism of the whole world and a golden digest of the default car's
//! crash, so that any change in results is seen.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up
// The crash goldens are for the default build (see below).
#![cfg_attr(feature = "scalar-math", allow(unused))]

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::scenario::{run_crash, CrashConfig};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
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
const GOLDEN_CRASH_50: &str = "cf093e254ea9adab";

/// Golden digest of the default car's skinned mesh (alpha 4, k 8) after that
/// crash: the bits every client must rebuild.
const GOLDEN_MESH_50: &str = "17b023efdd01118a";

// The simulation is deterministic per build (the server runs one binary);
// glam's scalar-math build rounds differently inside rapier and parry, so the
// crash goldens hold for the default build. Skinning a given quantised state
// is bit-exact across builds (tests/skin_golden.rs).
#[cfg(not(feature = "scalar-math"))]
#[test]
fn golden_digest_of_the_default_crash() {
    let r = run_crash(&default_car(), &CrashConfig::default()).unwrap();
    assert_eq!(r.state_digest.to_string(), GOLDEN_CRASH_50);
}

#[cfg(not(feature = "scalar-math"))]
#[test]
fn crash_mesh_full_and_incremental_rebuilds_are_bit_identical_and_golden() {
    let mesh = default_car();
    let r = run_crash(&mesh, &CrashConfig::default()).unwrap();
    let weights = || SkinWeights::compute(&r.rest_points, &mesh.positions, &SkinParams::default());
    let mut full = Skinner::new(&mesh, weights().unwrap()).unwrap();
    full.rebuild_full(&r.damage).unwrap();
    let mut incremental = Skinner::new(&mesh, weights().unwrap()).unwrap();
    let stats = incremental.update(&r.damage).unwrap();
    assert!(stats.changed_points > 0);
    assert!(stats.vertices_moved as usize <= mesh.positions.len());
    assert_eq!(full.digest(), incremental.digest());
    assert_eq!(full.digest().to_string(), GOLDEN_MESH_50);
}
