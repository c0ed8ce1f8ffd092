//! Issue 11: a spectator on a real server over QUIC (through the game API).
//! It gets no car but takes a client slot, and holds every car's state and
//! mesh digest equal to the server's stop line; a driver that joins after
//! it still gets the lowest car, and a third client on a two-slot server is
//! refused as full.

#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use crumple_client::game::{GameClient, GameConfig, GameEvent, LinkState};
use crumple_shared::wire::DisconnectReason;
use crumple_shared::world::CarInput;
use crumple_tests::{pin_of, raw_client, test_args, RawError, TEST_TIMEOUT};

/// Polls both clients (a 60 Hz game loop) until `done` or `limit`.
async fn run_until(
    clients: &mut [&mut GameClient],
    events: &mut [Vec<GameEvent>],
    limit: Duration,
    mut frame: impl FnMut(&mut [&mut GameClient]) -> bool,
) -> bool {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        for (c, evs) in clients.iter_mut().zip(events.iter_mut()) {
            while let Some(e) = c.poll_event() {
                evs.push(e);
            }
        }
        if frame(clients) {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(16)).await;
    }
    false
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spectator_mirrors_every_car_exactly_and_leaves_the_cars_to_drivers() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let mut args = test_args();
        args.cars = 4;
        args.max_clients = 2;
        args.ai_seconds = 3.0;
        let server = crumple_server::start(args).await.unwrap();
        let pin = pin_of(&server);
        let rt = tokio::runtime::Handle::current();
        let mut cfg = GameConfig::spectator(server.local_addr, pin);
        cfg.normals = false; // the stop line's mesh digests are positions only
        let mut spectator = GameClient::connect_on(&rt, cfg);
        let mut events = vec![Vec::new(), Vec::new()];
        let welcomed = |c: &GameClient, evs: &[GameEvent]| {
            c.replica().session().is_welcomed()
                && evs.iter().any(|e| matches!(e, GameEvent::Welcome { .. }))
        };
        // The spectator first, then a driver.
        let mut evs0 = Vec::new();
        let until = Instant::now() + Duration::from_secs(5);
        while !welcomed(&spectator, &evs0) && Instant::now() < until {
            while let Some(e) = spectator.poll_event() {
                evs0.push(e);
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert!(
            welcomed(&spectator, &evs0),
            "spectator not welcomed: {evs0:?}"
        );
        events[0] = evs0;
        let mut driver = GameClient::connect_on(&rt, GameConfig::driver(server.local_addr, pin));
        let ok = run_until(
            &mut [&mut spectator, &mut driver],
            &mut events,
            Duration::from_secs(5),
            |c| c[1].replica().session().is_welcomed(),
        )
        .await;
        assert!(ok, "driver not welcomed: {:?}", events[1]);
        assert!(events[0]
            .iter()
            .any(|e| matches!(e, GameEvent::Welcome { car: None, .. })));
        assert_eq!(spectator.car(), None, "the spectator was given a car");
        assert_eq!(
            driver.car(),
            Some(0),
            "the driver did not get the lowest car"
        );
        // Both slots are taken: a third client is refused (before its
        // handshake, or with ServerFull).
        match raw_client(server.local_addr, pin, "").await {
            Err(RawError::Closed(Some(code))) => {
                assert_eq!(code, u64::from(DisconnectReason::ServerFull.code()))
            }
            Err(RawError::Net(m)) if m.contains("refused") => {}
            other => panic!("third client: {:?}", other.map(|c| c.car)),
        }
        // The driver charges for 3 s, then brakes; the AI crashes for 3 s.
        // Wait until the damage has not changed for 1 s and the spectator
        // holds every car as the server does.
        let started = Instant::now();
        let reference = server.watch_reference();
        let ok = run_until(
            &mut [&mut spectator, &mut driver],
            &mut events,
            Duration::from_secs(25),
            |c| {
                let input = if started.elapsed() < Duration::from_secs(3) {
                    CarInput {
                        throttle: 1.0,
                        brake: 0.0,
                        steer: 0.0,
                    }
                } else {
                    CarInput::BRAKE
                };
                c[1].send_input(input);
                let r = reference.borrow().clone();
                let damaged = r
                    .cars
                    .iter()
                    .any(|c| c.points.iter().any(|q| q.0 != [0; 3]));
                let quiet = damaged && r.tick >= r.last_change_tick + 60;
                let cars = c[0].replica().session().cars();
                quiet
                    && cars.len() == r.cars.len()
                    && r.cars
                        .iter()
                        .enumerate()
                        .all(|(i, rc)| cars.get(&(i as u32)).is_some_and(|m| m.digest == rc.digest))
            },
        )
        .await;
        assert!(ok, "the spectator did not converge on the server's state");
        let summary = server.shutdown().await;
        let stop = summary.stopped;
        assert!(
            stop.cars.iter().any(|c| c.last_changed_tick > 0),
            "nothing was damaged"
        );
        let session = spectator.replica().session();
        for want in &stop.cars {
            let m = &session.cars()[&want.car];
            assert_eq!(
                m.digest.to_string(),
                want.state_digest,
                "car {} state",
                want.car
            );
            assert_eq!(m.checks_failed, 0);
            let mesh = spectator.replica().mirror().digest(want.car).unwrap();
            assert_eq!(mesh.to_string(), want.mesh_digest, "car {} mesh", want.car);
        }
        // Damage events came with the vertices they changed.
        let dents: Vec<u32> = events[0]
            .iter()
            .filter_map(|e| match e {
                GameEvent::DamageChanged { changed, .. } if !changed.is_empty() => {
                    Some(changed.iter().map(|r| r.end - r.start).sum())
                }
                _ => None,
            })
            .collect();
        assert!(!dents.is_empty(), "no damage event changed any vertex");
        // Every car has a pose, and the spectator saw the server's end.
        let until = Instant::now() + Duration::from_secs(5);
        while spectator.state() != LinkState::Ended && Instant::now() < until {
            while let Some(e) = spectator.poll_event() {
                events[0].push(e);
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert!(
            events[0].iter().any(|e| matches!(
                e,
                GameEvent::Disconnected {
                    reason: Some(DisconnectReason::Shutdown),
                    ..
                }
            )),
            "{:?}",
            events[0].last()
        );
        println!(
            "spectator: {} events, {} damage events changing {} vertices in all, {} cars",
            events[0].len(),
            dents.len(),
            dents.iter().sum::<u32>(),
            stop.cars.len()
        );
    })
    .await
    .unwrap();
}
