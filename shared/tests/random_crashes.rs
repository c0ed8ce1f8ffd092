//! 1,000 seeded random crash scenes (speeds up to 300 km/h, dt of 1/60 and
//! 1/30 s, walls, posts, boxes and other cars at random angles): no NaN or
//! infinity ever, and no control point beyond its deviation bound.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::rng::SplitMix64;
use crumple_shared::solver::SimParams;
use crumple_shared::world::{CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

const SCENES: u64 = 1000;

#[test]
fn a_thousand_random_crashes_stay_finite_and_bounded() {
    let mesh = default_car();
    let models: Vec<Arc<CarModel>> = [12u32, 60]
        .iter()
        .map(|&n| Arc::new(CarModel::new(&mesh, n, 1270.0).unwrap()))
        .collect();
    let mut fastest = 0.0f32;
    let mut coarse_dt = 0;
    let mut contacts = 0u64;
    for seed in 0..SCENES {
        let mut rng = SplitMix64::new(seed);
        let dt = if seed % 2 == 0 {
            1.0 / 60.0
        } else {
            1.0 / 30.0
        };
        coarse_dt += u32::from(seed % 2 == 1);
        let sim = SimParams {
            dt,
            ..SimParams::default()
        };
        let mut world = World::new(WorldParams {
            sim,
            ..WorldParams::default()
        })
        .unwrap();
        // One barrier ahead of the car at a random angle and offset.
        let ahead = rng.range(3.0, 8.0);
        let side = rng.range(-1.5, 1.5);
        let yaw = rng.range(-1.0, 1.0);
        let barrier = match rng.next_u64() % 3 {
            0 => Obstacle::Wall {
                centre: Vec3::new(ahead + 0.5, 0.0, side),
                half_extents: Vec3::new(0.5, 1.5, 4.0),
                yaw,
            },
            1 => Obstacle::Post {
                centre: Vec3::new(ahead, 0.0, side),
                radius: rng.range(0.1, 0.5),
                height: 3.0,
            },
            _ => Obstacle::Box {
                centre: Vec3::new(ahead + 0.5, 0.0, side),
                half_extents: Vec3::new(0.5, rng.range(0.2, 1.0), 0.8),
                yaw,
            },
        };
        world.add_obstacle(barrier).unwrap();
        // Every 4th scene ends at 300 km/h; the rest are spread up to it.
        let kmh = if seed % 4 == 0 {
            300.0
        } else {
            rng.range(0.0, 300.0)
        };
        fastest = fastest.max(kmh);
        let model = &models[(rng.next_u64() % 2) as usize];
        let car = world
            .spawn_car(
                model.clone(),
                Spawn {
                    position: Vec3::new(-2.0, 0.0, 0.0),
                    yaw: rng.range(-0.3, 0.3),
                    speed_m_s: kmh / 3.6,
                },
            )
            .unwrap();
        // Half the scenes add a second car coming the other way.
        let other = (seed % 2 == 0).then(|| {
            world
                .spawn_car(
                    model.clone(),
                    Spawn {
                        position: Vec3::new(ahead + 8.0, 0.0, rng.range(-2.0, 2.0)),
                        yaw: std::f32::consts::PI + rng.range(-0.5, 0.5),
                        speed_m_s: rng.range(0.0, 40.0),
                    },
                )
                .unwrap()
        });
        let ticks = (0.8 / dt) as u32;
        for _ in 0..ticks {
            let input = CarInput {
                throttle: rng.range(-1.0, 1.0),
                brake: rng.range(0.0, 0.2),
                steer: rng.range(-1.0, 1.0),
            };
            let stats = world.step(&[(car, input)]);
            contacts += u64::from(stats.contacts);
            for id in std::iter::once(car).chain(other) {
                let d = world.deformable(id).unwrap();
                assert!(
                    d.positions().iter().all(|p| p.is_finite()),
                    "seed {seed}: non-finite control point"
                );
                assert!(
                    d.within_deviation(1e-4),
                    "seed {seed}: a control point exceeds its deviation bound"
                );
                let s = world.snapshot(id).unwrap();
                assert!(
                    s.position.is_finite() && s.linvel.is_finite(),
                    "seed {seed}: non-finite body"
                );
                for q in world.damage(id).unwrap().points() {
                    assert!(q.is_in_range());
                }
            }
        }
    }
    assert_eq!(fastest, 300.0);
    assert_eq!(coarse_dt, SCENES as u32 / 2);
    assert!(
        contacts > SCENES,
        "the scenes must actually crash ({contacts} contacts)"
    );
}
