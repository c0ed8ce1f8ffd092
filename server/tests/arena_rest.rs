//! The arena comes to rest once the AI stops: every car, including cars left
//! pressed against each other by a crash, falls asleep within a few seconds
//! of braking, so its damage stops changing and costs no bandwidth.
//!
//! This runs the server's own scene and AI without a network: the AI's
//! duty cycle of `e2e_long_rest` (drive 3 s, rest 5.5 s, drive until
//! 11.5 s) at 120 Hz. Before the wheels' brakes ran after the contact
//! impulses, two cars left touching there crept apart at 1-2 cm/s and
//! changed their damage until the end of the run.

#![allow(clippy::unwrap_used)] // the test unwraps what it sets up

use crumple_server::arena::{Arena, Driver};
use crumple_server::ServerArgs;
use crumple_shared::world::CarInput;

#[test]
fn every_car_sleeps_within_three_seconds_of_the_ai_stopping() {
    let hz = 120;
    let cars = 8;
    let mut arena = Arena::build(cars, 24, hz).unwrap();
    let seed = ServerArgs::loopback().seed;
    let mut drivers: Vec<Driver> = (0..cars)
        .map(|i| Driver::new(seed, i, &arena.targets))
        .collect();
    let ai_stops_s = 11.5;
    let mut last = vec![None; cars as usize];
    let mut last_change = vec![0u64; cars as usize];
    let mut contacts_before_stop = 0;
    for tick in 0..(15 * hz) as u64 {
        let t = tick as f64 / f64::from(hz);
        let ai_on = t < ai_stops_s && t.rem_euclid(8.5) < 3.0;
        let inputs: Vec<_> = arena
            .cars
            .iter()
            .enumerate()
            .map(|(i, &car)| {
                let input = if ai_on {
                    let snap = arena.world.snapshot(car).unwrap();
                    drivers[i].input(&snap, &arena.targets, hz)
                } else {
                    CarInput {
                        brake: 1.0,
                        ..CarInput::default()
                    }
                };
                (car, input)
            })
            .collect();
        let stats = arena.world.step(&inputs);
        if t < ai_stops_s {
            contacts_before_stop += stats.contacts;
        }
        for (i, &car) in arena.cars.iter().enumerate() {
            let d = Some(arena.world.damage(car).unwrap().digest());
            if d != last[i] {
                last[i] = d;
                last_change[i] = tick;
            }
        }
    }
    assert!(
        contacts_before_stop > 0,
        "nothing crashed: the test proves nothing"
    );
    let limit = ((ai_stops_s + 3.0) * f64::from(hz)) as u64;
    for (i, &car) in arena.cars.iter().enumerate() {
        let snap = arena.world.snapshot(car).unwrap();
        assert!(
            last_change[i] <= limit && snap.at_rest,
            "car {i}: damage last changed at tick {} (AI stopped at tick {}), at rest {}, speed {} m/s",
            last_change[i],
            (ai_stops_s * f64::from(hz)) as u64,
            snap.at_rest,
            snap.linvel.length()
        );
    }
}
