//! Issue 8, Deliver 6 and 7 on the simulated link in virtual time: a
//! per-client budget with priorities, damage deltas too large for one
//! datagram split by point ranges (never the stream), transforms coded
//! against acknowledged baselines, a client that stops acknowledging
//! dropped with its reason, and a client that comes back converging from a
//! keyframe.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

mod session_support;

use crumple_shared::session::sim_link::Impairment;
use crumple_shared::session::{ClientEvent, SessionParams};
use crumple_shared::wire::DisconnectReason;
use crumple_shared::world::CarId;
use glam::Vec3;
use session_support::{Pair, Scripted, TICK_MS};

fn lossy(loss: f64, seed: u64) -> Impairment {
    Impairment {
        loss,
        reorder: 0.1,
        duplicate: 0.05,
        seed,
        ..Impairment::NONE
    }
}

/// Every point of car 1 crushed hard for 8 ticks at tick 60: a delta of
/// 60 points with large values does not fit a 160-byte datagram.
fn big_dent(world: &Scripted) -> Vec<(usize, usize, Vec3)> {
    let t = world.tick;
    if !(60..68).contains(&t) {
        return Vec::new();
    }
    (0..60)
        .map(|p| {
            (
                1,
                p,
                Vec3::new(-0.03, 0.011 * (p % 5) as f32, 0.007 * (p % 3) as f32),
            )
        })
        .collect()
}

#[test]
fn a_delta_too_large_for_a_datagram_is_split_by_point_ranges_never_keyframed() {
    for (impair, seed) in [
        (Impairment::NONE, 0),
        (lossy(0.2, 21), 21),
        (lossy(0.3, 22), 22),
    ] {
        let mut world = Scripted::new(2);
        let mut pair = Pair::new(SessionParams::default(), impair, None);
        pair.max_datagram = 160;
        let mut keyframe_bytes_at_join = None;
        let mut split_ticks = 0;
        for tick in 0..400u64 {
            let push = big_dent(&world);
            world.step(&push);
            let before = pair.server.stats().datagrams;
            pair.exchange(&world);
            if pair.server.stats().datagrams - before >= 2 {
                split_ticks += 1;
            }
            if tick == 30 {
                keyframe_bytes_at_join = Some(pair.server.stats().keyframe_bytes);
            }
        }
        let stale = pair
            .events
            .iter()
            .filter_map(|e| match e {
                ClientEvent::Damage { stale_ticks, .. } => Some(*stale_ticks),
                _ => None,
            })
            .max()
            .unwrap_or(0);
        println!(
            "seed {seed}: {split_ticks} ticks with the delta in several datagrams; most ticks behind what was sent {stale}"
        );
        // The damage messages tell the client how long it was behind what
        // the server had sent: never on a perfect link, sometimes under loss.
        if impair.loss == 0.0 {
            assert_eq!(stale, 0, "seed {seed}");
        } else {
            assert!(stale > 0, "seed {seed}: losses must show as staleness");
        }
        assert!(split_ticks > 0, "seed {seed}: the delta was never split");
        assert_eq!(
            Some(pair.server.stats().keyframe_bytes),
            keyframe_bytes_at_join,
            "seed {seed}: a keyframe went out on the stream"
        );
        assert!(pair.converged(&world), "seed {seed}: client differs");
        let dented = world.damage[1]
            .points()
            .iter()
            .filter(|q| q.0 != [0; 3])
            .count();
        assert!(dented >= 50, "{dented}");
        assert!(
            !pair.events.iter().any(|e| matches!(
                e,
                ClientEvent::Damage {
                    verified: false,
                    ..
                }
            )),
            "seed {seed}: a digest check failed"
        );
    }
}

/// 64 cars, every one driving and dented every tick for 3 s (about 70
/// kbit/s of transforms and damage), through a
/// 32 kbit/s budget: the server stays within it, the client's own car (the
/// last id, so not first by order) stays fresh, no car starves, and once
/// everything stops the client converges.
#[test]
fn sixty_four_crashing_cars_stay_within_the_budget_own_car_first() {
    let params = SessionParams {
        budget_bytes_per_s: 32_000 / 8,
        ..SessionParams::default()
    };
    let cars = 64;
    let own = cars - 1;
    let mut world = Scripted::new(cars);
    world.speed = vec![12.0; cars];
    let mut pair = Pair::new(params, Impairment::NONE, Some(CarId(own as u32)));
    let (drive, total) = (180u64, 600u64);
    let mut own_age = Vec::new();
    let mut worst_age = 0;
    for tick in 0..total {
        let push: Vec<_> = if tick < drive {
            (0..cars)
                .map(|c| (c, (tick as usize + c) % 60, Vec3::new(0.0, -0.002, 0.001)))
                .collect()
        } else {
            world.speed = vec![0.0; cars];
            Vec::new()
        };
        world.step(&push);
        pair.exchange(&world);
        if (60..drive).contains(&tick) {
            let age = |c: usize| {
                pair.client.cars()[&(c as u32)]
                    .transform
                    .map_or(u64::MAX, |(t, _)| world.tick - t)
            };
            own_age.push(age(own));
            worst_age = worst_age.max((0..cars).map(age).max().unwrap_or(0));
        }
    }
    let seconds = total as f64 / 60.0;
    let sent: u64 = pair.datagram_bytes.iter().sum();
    let allowed = f64::from(params.budget_bytes_per_s) * seconds + 2400.0;
    own_age.sort_unstable();
    let own_p95 = own_age[own_age.len() * 95 / 100];
    println!(
        "sent {sent} B in {seconds} s (allowed {allowed:.0}); own car transform age p95 {own_p95} ticks; worst car {worst_age} ticks"
    );
    assert!(sent as f64 <= allowed, "{sent} B over the budget {allowed}");
    // While everything moves and dents, it needs more than the budget.
    let driving: u64 = pair.datagram_bytes[..drive as usize].iter().sum();
    let budget_then = f64::from(params.budget_bytes_per_s) * drive as f64 / 60.0;
    assert!(
        driving as f64 >= 0.8 * budget_then,
        "the budget was not used: {driving} B of {budget_then}"
    );
    assert!(own_p95 <= 6, "own car {own_p95} ticks old");
    assert!(
        worst_age <= 120,
        "a car went {worst_age} ticks without a transform"
    );
    assert!(pair.converged(&world), "not converged after the rest");
    assert_eq!(pair.server.close_reason(), None);
}

/// Four cars driving steadily: coded against the acknowledged transforms a
/// car costs far fewer than the raw 80 bits a snapshot.
#[test]
fn steady_motion_costs_well_under_80_bits_a_snapshot() {
    let mut world = Scripted::new(4);
    world.speed = vec![8.0, 15.0, 20.0, 30.0];
    let mut pair = Pair::new(SessionParams::default(), Impairment::NONE, None);
    let mut before = (0, 0);
    // 6 s: the fastest car stays inside the ±256 m the transform covers.
    let ticks = 360u64;
    for tick in 0..ticks {
        world.step(&[]);
        pair.exchange(&world);
        if tick == 60 {
            before = (
                pair.server.stats().transform_bytes,
                pair.server.stats().datagrams,
            );
        }
    }
    let bytes = pair.server.stats().transform_bytes - before.0;
    let messages = pair.server.stats().datagrams - before.1;
    let per_car_snapshot = bytes as f64 * 8.0 / (messages as f64 * 4.0);
    println!("{messages} transform messages, {per_car_snapshot:.1} bits per car per snapshot");
    assert!(per_car_snapshot < 40.0, "{per_car_snapshot} bits");
    for (&car, m) in pair.client.cars() {
        let (t, q) = m.transform.unwrap();
        let s = crumple_shared::session::ReplicaSource::snapshot(&world, CarId(car)).unwrap();
        assert!(world.tick - t <= 4, "car {car} {t}");
        let lag_m = 30.0 * 4.0 / 60.0 + 0.01;
        assert!((q.position - s.position).length() < lag_m, "car {car}");
    }
}

/// A client that stops acknowledging is dropped with `AckTimeout` once the
/// limit has passed (not before); a new connection of it converges again
/// from a keyframe.
#[test]
fn a_client_that_stops_acking_is_dropped_and_a_reconnect_converges() {
    let params = SessionParams::default();
    let mut world = Scripted::new(3);
    world.speed = vec![10.0, 0.0, 0.0];
    let mut pair = Pair::new(params, Impairment::NONE, Some(CarId(0)));
    let silent_from = 60u64;
    let limit = params.ack_timeout_ticks;
    let mut dropped_at = None;
    for tick in 0..silent_from + limit + 60 {
        pair.client_sends = tick < silent_from;
        let dent = tick % 50 < 3;
        let push: Vec<_> = (0..3)
            .filter(|_| dent)
            .map(|c| (c, tick as usize / 50, Vec3::new(0.0, -0.004, 0.0)))
            .collect();
        world.step(&push);
        pair.exchange(&world);
        if dropped_at.is_none() && pair.server.close_reason().is_some() {
            dropped_at = Some(tick);
        }
    }
    let at = dropped_at.unwrap_or_else(|| panic!("never dropped"));
    println!("silent from tick {silent_from}, dropped at {at} (limit {limit} ticks)");
    assert_eq!(
        pair.server.close_reason(),
        Some(DisconnectReason::AckTimeout)
    );
    assert!(at > silent_from + limit - 10, "dropped early, at {at}");
    assert!(at <= silent_from + limit + 10, "dropped late, at {at}");
    assert!(pair.events.contains(&ClientEvent::Closed {
        reason: DisconnectReason::AckTimeout
    }));
    // It comes back (a new connection, a new session) and converges.
    let mut again = Pair::new(params, lossy(0.2, 5), Some(CarId(0)));
    for _ in 0..300 {
        world.step(&[(1, 7, Vec3::new(0.0, 0.0, 1e-5))]);
        again.exchange(&world);
    }
    assert!(again.server.stats().keyframe_bytes > 0);
    assert!(again.converged(&world), "the reconnected client differs");
    let _ = TICK_MS;
}
