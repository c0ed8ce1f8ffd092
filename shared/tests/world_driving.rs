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

/// `World::place` puts a car where it is told with the velocities it is
/// given (a car thrown in flight flies: it falls and keeps its sideways
/// speed), and refuses a non-finite state, a rotation that is not a unit
/// quaternion and a car that does not exist, changing nothing.
#[test]
fn a_placed_car_flies_from_where_it_was_put_and_bad_placements_are_refused() {
    use crumple_shared::world::{CarSnapshot, WorldError};
    let (mut w, car) = drive(CarInput::BRAKE, 30);
    let rest = w.snapshot(car).unwrap();
    let thrown = CarSnapshot {
        position: Vec3::new(0.0, 3.0, 0.0),
        rotation: glam::Quat::from_rotation_x(-0.4),
        linvel: Vec3::new(0.0, 0.0, -10.0),
        angvel: Vec3::ZERO,
        ..rest
    };
    let bad = [
        CarSnapshot {
            position: Vec3::new(f32::NAN, 0.0, 0.0),
            ..thrown
        },
        CarSnapshot {
            linvel: Vec3::splat(f32::INFINITY),
            ..thrown
        },
        CarSnapshot {
            rotation: glam::Quat::from_xyzw(0.0, 0.0, 0.0, 2.0),
            ..thrown
        },
    ];
    for s in bad {
        assert!(
            matches!(w.place(car, s), Err(WorldError::Spawn(_))),
            "{s:?}"
        );
    }
    assert!(matches!(
        w.place(CarId(7), thrown),
        Err(WorldError::NoSuchCar(7))
    ));
    assert_eq!(
        w.snapshot(car).unwrap(),
        rest,
        "a refused placement changed the car"
    );
    w.place(car, thrown).unwrap();
    w.step(&[(car, CarInput::default())]);
    let s = w.snapshot(car).unwrap();
    let dt = w.params().sim.dt;
    assert!(
        (s.position.z - (-10.0 * dt)).abs() < 0.02 && s.position.y < 3.0 && s.position.y > 2.9,
        "one tick after the throw: {:?}",
        s.position
    );
}
