//! Issue 8, Deliver 2 ("rest is free"): once crashed cars stop, their
//! quantised damage state stops changing within 2 s, also while they stay
//! in contact (contacts keep a car awake, jittering below the quantum).

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

mod cars_support;

use crumple_shared::mesh::default_car;
use crumple_shared::scenario::{crash_model, crash_world, CrashConfig};
use crumple_shared::world::{CarId, CarInput, CarModel, Spawn, World, WorldParams};
use glam::Vec3;

const BRAKE: CarInput = CarInput::BRAKE;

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

/// Drives `car` into a wall under throttle for 5 s (it keeps pushing
/// after the impact), then brakes; returns (ticks with contact while
/// pushing, largest displacement from rest in m, tick it fell asleep, last
/// tick its quantised state changed), with the brakes on from tick 0 of the
/// second phase.
fn push_then_brake(
    car: &cars_support::TestCar,
    yaw_deg: f32,
    tick_hz: u32,
) -> (u32, f32, u64, u64) {
    let model = Arc::new(CarModel::new(&car.mesh, 60, car.mass_kg).unwrap());
    let mut params = WorldParams::default();
    params.sim.dt = 1.0 / tick_hz as f32;
    let mut world = World::new(params).unwrap();
    let wall = crumple_shared::world::Obstacle::Wall {
        centre: Vec3::new(6.0, 0.0, 0.0),
        half_extents: Vec3::new(0.3, 1.0, 10.0),
        yaw: 0.0,
    };
    world.add_obstacle(wall).unwrap();
    let spawn = Spawn {
        position: Vec3::ZERO,
        yaw: yaw_deg.to_radians(),
        speed_m_s: 0.0,
    };
    let id = world.spawn_car(model, spawn).unwrap();
    let push = CarInput {
        throttle: 0.9,
        brake: 0.0,
        steer: 0.0,
    };
    let (mut touching, mut asleep_at, mut changed_at) = (0, None, 0);
    let mut last = world.damage(id).unwrap().digest();
    for tick in 0..10 * u64::from(tick_hz) {
        let braking = tick >= 5 * u64::from(tick_hz);
        let stats = world.step(&[(id, if braking { BRAKE } else { push })]);
        if !braking && stats.contacts > 0 {
            touching += 1;
        }
        let digest = world.damage(id).unwrap().digest();
        if digest != last {
            (last, changed_at) = (digest, tick);
        }
        let rest = world.is_asleep(id).unwrap() && world.snapshot(id).unwrap().at_rest;
        if braking && rest && asleep_at.is_none() {
            asleep_at = Some(tick);
        }
        if !rest {
            asleep_at = None;
        }
    }
    let deform = world.deformable(id).unwrap();
    let dent = (deform.positions().iter().zip(deform.rest()))
        .map(|(p, r)| p.distance(*r))
        .fold(0.0, f32::max);
    (touching, dent, asleep_at.unwrap_or(u64::MAX), changed_at)
}

/// The bots' way of ending a run: drive into a wall, keep pushing, brake.
/// Before the wheels' impulses were kept out of the tick's positions, the
/// brakes pulled the car back over each tick's push and a car left against
/// a wall never slept (its damage changed until the end of an 8 s rest, on
/// 5 of 8 cars in the issue-8 acceptance run); before settling was judged
/// over a window, contact alone kept it awake.
#[test]
fn a_braked_car_left_pushing_a_wall_falls_asleep_within_three_seconds() {
    let fleet = cars_support::fleet();
    let mut runs: Vec<(&cars_support::TestCar, f32, u32)> =
        fleet.iter().map(|c| (c, 0.0, 60)).collect();
    runs.push((&fleet[0], 25.0, 60));
    runs.push((&fleet[0], 0.0, 30));
    let mut failures = Vec::new();
    for (car, yaw, hz) in runs {
        let (touching, dent, asleep_at, changed_at) = push_then_brake(car, yaw, hz);
        let brake = 5 * u64::from(hz);
        let after = |t: u64| match t {
            u64::MAX => "never".to_string(),
            t => format!("{:.2} s", t.saturating_sub(brake) as f64 / f64::from(hz)),
        };
        println!(
            "{} yaw {yaw}° {hz} Hz: {touching} ticks pushing, dent {dent:.3} m, asleep {} and last change {} after braking",
            car.name,
            after(asleep_at),
            after(changed_at),
        );
        assert!(
            touching > 10 && dent > 0.005,
            "{}: the car never pushed the wall (test proves nothing)",
            car.name
        );
        if asleep_at > brake + 3 * u64::from(hz) || changed_at > asleep_at {
            failures.push(format!("{} yaw {yaw} at {hz} Hz", car.name));
        }
    }
    assert!(
        failures.is_empty(),
        "not asleep within 3 s of braking: {failures:?}"
    );
}
