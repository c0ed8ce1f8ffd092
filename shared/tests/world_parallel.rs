//! Islands solved on 1, 2 and 4 threads give bit-identical worlds, tick by
//! tick, in a scene with several islands: cars crashing into their own
//! walls, two cars crashing into each other (one island of two), a car
//! driving about and a parked car that sleeps; several cars' hulls are
//! rebuilt in the same tick.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::world::{CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

const TICKS: u32 = 150;

/// The full digest after every tick.
fn run(threads: usize) -> Vec<u64> {
    let model = Arc::new(CarModel::new(&default_car(), 40, 1270.0).unwrap());
    let mut w = World::new(WorldParams::default()).unwrap();
    w.set_threads(threads);
    assert_eq!(w.threads(), threads);
    let mut ids = Vec::new();
    for lane in 0..4 {
        let z = lane as f32 * 8.0;
        w.add_obstacle(Obstacle::Wall {
            centre: Vec3::new(6.0 + lane as f32, 0.0, z),
            half_extents: Vec3::new(0.5, 1.5, 2.0),
            yaw: 0.1 * lane as f32,
        })
        .unwrap();
        ids.push(
            w.spawn_car(
                model.clone(),
                Spawn {
                    position: Vec3::new(0.0, 0.0, z),
                    yaw: 0.0,
                    speed_m_s: 10.0 + 2.0 * lane as f32,
                },
            )
            .unwrap(),
        );
    }
    for (x, yaw) in [(-8.0f32, 0.0f32), (8.0, std::f32::consts::PI)] {
        ids.push(
            w.spawn_car(
                model.clone(),
                Spawn {
                    position: Vec3::new(x, 0.0, 40.0),
                    yaw,
                    speed_m_s: 12.0,
                },
            )
            .unwrap(),
        );
    }
    let driver = w
        .spawn_car(
            model.clone(),
            Spawn {
                position: Vec3::new(-30.0, 0.0, 0.0),
                yaw: 0.0,
                speed_m_s: 5.0,
            },
        )
        .unwrap();
    w.spawn_car(
        model,
        Spawn {
            position: Vec3::new(-30.0, 0.0, 30.0),
            yaw: 0.0,
            speed_m_s: 0.0,
        },
    )
    .unwrap();
    let mut out = Vec::new();
    let mut crashed_together = false;
    let mut hulls_together = 0;
    for t in 0..TICKS {
        let input = CarInput {
            throttle: 0.6,
            brake: 0.0,
            steer: if t % 60 < 30 { 0.3 } else { -0.3 },
        };
        let stats = w.step(&[(driver, input)]);
        crashed_together |= stats.deforming_cars >= 4 && stats.contacts > 0;
        hulls_together = hulls_together.max(stats.hulls_rebuilt);
        out.push(w.full_digest().0);
    }
    // The scene does exercise several islands deforming at once, in contact.
    assert!(
        crashed_together,
        "no tick had 4 cars deforming and a contact"
    );
    // ... and several hulls rebuilt in one tick (built on the threads).
    assert!(
        hulls_together >= 3,
        "at most {hulls_together} hulls per tick"
    );
    out
}

#[test]
fn islands_on_1_2_and_4_threads_give_the_same_world_every_tick() {
    let serial = run(1);
    // The crashes change the state (the digests are not all one value).
    assert!(serial.windows(2).any(|w| w[0] != w[1]));
    for threads in [2, 4] {
        let parallel = run(threads);
        let first = serial.iter().zip(&parallel).position(|(a, b)| a != b);
        assert_eq!(first, None, "{threads} threads: first differing tick");
    }
}
