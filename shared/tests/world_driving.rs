//! Driving: throttle moves a car forward (+X in its frame), reverse moves it
//! back, positive steer turns it left, brakes stop it.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::world::{CarId, CarInput, CarModel, Spawn, World, WorldParams};
use glam::Vec3;

fn drive(input: CarInput, ticks: u32) -> (World, CarId) {
    let model = Arc::new(CarModel::new(&default_car(), 24, 1270.0).unwrap());
    let mut w = World::new(WorldParams::default()).unwrap();
    let car = w
        .spawn_car(
            model,
            Spawn {
                position: Vec3::ZERO,
                yaw: 0.0,
                speed_m_s: 0.0,
            },
        )
        .unwrap();
    for _ in 0..ticks {
        w.step(&[(car, input)]);
    }
    (w, car)
}

#[test]
fn throttle_reverse_steer_and_brake_do_what_they_say() {
    let forward = CarInput {
        throttle: 1.0,
        ..CarInput::default()
    };
    let (w, car) = drive(forward, 120);
    let s = w.snapshot(car).unwrap();
    assert!(s.position.x > 3.0, "forward moved to {:?}", s.position);
    assert!(s.linvel.x > 2.0);

    let (w, car) = drive(
        CarInput {
            throttle: -1.0,
            ..CarInput::default()
        },
        120,
    );
    assert!(w.snapshot(car).unwrap().position.x < -3.0);

    // +Z is the car's right, so a left turn heads towards -Z.
    let (w, car) = drive(
        CarInput {
            throttle: 1.0,
            steer: 1.0,
            ..CarInput::default()
        },
        150,
    );
    assert!(w.snapshot(car).unwrap().position.z < -1.0);

    let (mut w, car) = drive(forward, 120);
    let brake = CarInput::BRAKE;
    for _ in 0..180 {
        w.step(&[(car, brake)]);
    }
    assert!(w.snapshot(car).unwrap().linvel.length() < 0.2);
}
