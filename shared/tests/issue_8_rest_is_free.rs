//! Issue 8, Deliver 2 ("rest is free"): once crashed cars stop, their
//! quantised damage state stops changing within 2 s, also while they stay
//! in contact (contacts keep a car awake, jittering below the quantum).

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::scenario::{crash_model, crash_world, CrashConfig};
use crumple_shared::world::{CarId, CarInput, CarModel, Spawn, World, WorldParams};
use glam::Vec3;

const BRAKE: CarInput = CarInput {
    throttle: 0.0,
    brake: 1.0,
    steer: 0.0,
};

/// Steps `world` for `ticks`, every car braking once anything touched;
/// returns (last tick any car moved faster than 5 cm/s, last tick any
/// quantised state changed, ticks with changes).
fn run(world: &mut World, ticks: u64) -> (u64, u64, u64) {
    let (mut moving, mut changed, mut changes) = (0, 0, 0);
    let mut touched = false;
    let cars: Vec<CarId> = (0..world.car_count() as u32).map(CarId).collect();
    for _ in 0..ticks {
        let input = if touched { BRAKE } else { CarInput::default() };
        let inputs: Vec<_> = cars.iter().map(|&c| (c, input)).collect();
        let stats = world.step(&inputs);
        touched |= stats.contacts > 0;
        if cars
            .iter()
            .any(|&c| world.snapshot(c).unwrap().linvel.length() > 0.05)
        {
            moving = world.tick();
        }
        if stats.changed_points > 0 {
            changed = world.tick();
            changes += 1;
        }
    }
    (moving, changed, changes)
}

fn check(what: &str, (moving, changed, changes): (u64, u64, u64), ticks: u64, tick_hz: u64) {
    println!(
        "{what}: stopped after tick {moving}, last change at tick {changed}, {changes} ticks with changes"
    );
    assert!(
        moving + 2 * tick_hz < ticks,
        "{what}: the cars never stopped (tick {moving})"
    );
    assert!(
        changed <= moving + 2 * tick_hz,
        "{what}: quantised state still changed at tick {changed}, {:.1} s after the cars stopped at tick {moving}",
        (changed - moving) as f64 / tick_hz as f64
    );
}

#[test]
fn a_car_crashed_into_a_wall_stops_changing_within_two_seconds_of_stopping() {
    let cfg = CrashConfig::default();
    let tick_hz = (1.0 / cfg.sim.dt).round() as u64;
    let (mut world, _) = crash_world(crash_model(&default_car(), &cfg).unwrap(), &cfg).unwrap();
    let ticks = 10 * tick_hz;
    check("wall", run(&mut world, ticks), ticks, tick_hz);
}

#[test]
fn cars_that_crashed_into_each_other_and_rest_in_contact_stop_changing() {
    let model = Arc::new(CarModel::new(&default_car(), 60, 1270.0).unwrap());
    let mut world = World::new(WorldParams::default()).unwrap();
    let tick_hz = (1.0 / world.params().sim.dt).round() as u64;
    let spawns = [
        (Vec3::new(-4.0, 0.0, 0.0), 0.0, 9.0),
        (Vec3::new(4.0, 0.0, 0.3), std::f32::consts::PI, 9.0),
        (Vec3::new(-2.0, 0.0, 6.0), -0.3, 7.0),
    ];
    for (position, yaw, speed_m_s) in spawns {
        let spawn = Spawn {
            position,
            yaw,
            speed_m_s,
        };
        world.spawn_car(model.clone(), spawn).unwrap();
    }
    let ticks = 12 * tick_hz;
    check("head-on", run(&mut world, ticks), ticks, tick_hz);
}
