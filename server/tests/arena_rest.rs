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
                    CarInput::BRAKE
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

/// Every car driven like the bots drive (near full throttle, a random steer
/// held for 0.5-2 s, reversing one time in five) for 32 s at the server's
/// 60 Hz, then braked: the cars end in piles against the walls and each
/// other. Returns, per car, the tick its damage last changed and whether
/// its body sleeps at the end (10 s after braking).
fn bot_pile(seed: u64) -> Vec<(u64, bool)> {
    use crumple_shared::rng::SplitMix64;
    let hz = 60;
    let mut arena = Arena::build(8, 60, hz).unwrap();
    let mut rngs: Vec<SplitMix64> = (0..8).map(|i| SplitMix64::new(seed * 1000 + i)).collect();
    let mut held = vec![(CarInput::default(), 0u32); 8];
    let brake_at = 32 * u64::from(hz);
    let mut last = [None; 8];
    let mut last_change = [0u64; 8];
    for tick in 0..brake_at + 10 * u64::from(hz) {
        let inputs: Vec<_> = (arena.cars.iter().zip(&mut rngs).zip(&mut held))
            .map(|((&car, rng), (input, left))| {
                if tick >= brake_at {
                    return (car, CarInput::BRAKE);
                }
                if *left == 0 {
                    let throttle = if rng.unit() < 0.2 { -0.6 } else { 0.9 };
                    let steer = rng.unit() * 2.0 - 1.0;
                    *input = CarInput {
                        throttle,
                        brake: 0.0,
                        steer,
                    };
                    *left = 30 + (rng.unit() * 90.0) as u32;
                }
                *left -= 1;
                (car, *input)
            })
            .collect();
        arena.world.step(&inputs);
        for (i, &car) in arena.cars.iter().enumerate() {
            let d = Some(arena.world.damage(car).unwrap().digest());
            if d != last[i] {
                last[i] = d;
                last_change[i] = tick;
            }
        }
    }
    (arena.cars.iter().zip(last_change))
        .map(|(&car, t)| (t, arena.world.snapshot(car).unwrap().at_rest))
        .collect()
}

/// The issue-8 acceptance's ending without a network: bots brake 8 s before
/// the server stops. Seed 2 leaves two cars leaning on each other (without
/// friction between cars they slid along each other for 11 s); seed 4 two
/// cars wedged in a corner (put to sleep one at a time, each woke the other
/// for ever). Every car must sleep, its damage settled, within 7 s, a
/// second before the server stops. Seed 4 is the slow one: since the wheels
/// stand only on what lies below their mounts (a wheel no longer pushes off
/// the wall it touches), a car struck 0.2 s before braking rocks against
/// the wall for 6 s: its damage last changes at tick 2281, 6.02 s after
/// braking (the car wedged beside it at 2278; the test prints both). A
/// probe of this drive over seeds 1-3 and 5-10 (not kept) found every car
/// settled within 3.1 s.
#[test]
fn cars_the_bots_leave_in_piles_sleep_within_seven_seconds_of_braking() {
    for seed in [2, 4] {
        let cars = bot_pile(seed);
        println!("seed {seed}: (last change tick, asleep) {cars:?}; braked at tick 1920");
        for (i, &(changed, asleep)) in cars.iter().enumerate() {
            assert!(
                asleep && changed <= 1920 + 7 * 60,
                "seed {seed}, car {i}: damage last changed at tick {changed} (braked at 1920), asleep {asleep}"
            );
        }
    }
}

/// Issue 8, "rest is free": the server's AI drives for 33 s (as
/// `--ai-seconds 33` does), then every car brakes. The damage stream must
/// fall silent within 2 s of the last car stopping (no car's centre moving
/// faster than 1 cm/s over the ground), every car asleep. Before, a car
/// pressed on by another touched nothing itself, so its body never slept
/// with the pile: it brought the pair back into the solver each tick, woke
/// the other with no velocity and started its settling again (seed 6:
/// damage changed 4.1 s after the last car stopped; seed 8, 6.7 s).
#[test]
fn damage_stops_within_two_seconds_of_the_last_car_stopping() {
    let hz = 60;
    let cars = 8u32;
    for seed in [4, 6, 8] {
        let mut arena = Arena::build(cars, 60, hz).unwrap();
        let mut drivers: Vec<Driver> = (0..cars)
            .map(|i| Driver::new(seed, i, &arena.targets))
            .collect();
        let ai_stops = 33 * u64::from(hz);
        let mut last = vec![None; cars as usize];
        let (mut last_change, mut last_moving, mut contacts) = (0u64, 0u64, 0u32);
        for tick in 0..ai_stops + 8 * u64::from(hz) {
            let inputs: Vec<_> = (arena.cars.iter().enumerate())
                .map(|(i, &car)| {
                    if tick >= ai_stops {
                        return (car, CarInput::BRAKE);
                    }
                    let snap = arena.world.snapshot(car).unwrap();
                    (car, drivers[i].input(&snap, &arena.targets, hz))
                })
                .collect();
            contacts += arena.world.step(&inputs).contacts;
            for (i, &car) in arena.cars.iter().enumerate() {
                let snap = arena.world.snapshot(car).unwrap();
                if snap.linvel.x.hypot(snap.linvel.z) > 0.01 {
                    last_moving = tick;
                }
                let d = Some(arena.world.damage(car).unwrap().digest());
                if d != last[i] {
                    last[i] = d;
                    last_change = tick;
                }
            }
        }
        let s = |t: u64| (t as f64 - ai_stops as f64) / f64::from(hz);
        println!(
            "seed {seed}: last car stopped {:.2} s, damage last changed {:.2} s after braking",
            s(last_moving),
            s(last_change)
        );
        assert!(contacts > 0, "seed {seed}: nothing crashed");
        assert!(
            last_change <= last_moving + 2 * u64::from(hz),
            "seed {seed}: damage changed {:.2} s after the last car stopped",
            s(last_change) - s(last_moving)
        );
        for &car in &arena.cars {
            assert!(
                arena.world.snapshot(car).unwrap().at_rest,
                "seed {seed}: {car:?} awake"
            );
        }
    }
}
