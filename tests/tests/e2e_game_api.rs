//! Issue 11: the game API's promises over real QUIC on 127.0.0.1. Connect
//! returns at once and a failed handshake (a wrong pin) arrives as an
//! event; a spectator that sends input every frame is never closed for it
//! (its session sends none) and still mirrors every car.

#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use crumple_client::game::{GameClient, GameConfig, GameError, GameEvent, LinkState};
use crumple_client::Pin;
use crumple_shared::world::CarInput;
use crumple_tests::{pin_of, test_args, TEST_TIMEOUT};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connect_never_blocks_and_a_wrong_pin_ends_with_a_connect_error() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let server = crumple_server::start(test_args()).await.unwrap();
        let wrong = Pin::from_hex(&"ab".repeat(32)).unwrap();
        let t = Instant::now();
        // The thread-owning variant, as a game without tokio would use it.
        let mut client = GameClient::connect(GameConfig::driver(server.local_addr, wrong)).unwrap();
        let returned_in = t.elapsed();
        assert!(returned_in < Duration::from_millis(100), "{returned_in:?}");
        assert_eq!(client.state(), LinkState::Connecting);
        let mut events = Vec::new();
        while client.state() != LinkState::Ended && t.elapsed() < Duration::from_secs(10) {
            while let Some(e) = client.poll_event() {
                events.push(e);
            }
            tokio::time::sleep(Duration::from_millis(16)).await;
        }
        while let Some(e) = client.poll_event() {
            events.push(e);
        }
        println!(
            "wrong pin: returned in {returned_in:?}, ended after {:?}",
            t.elapsed()
        );
        assert!(!events
            .iter()
            .any(|e| matches!(e, GameEvent::Welcome { .. })));
        assert!(
            matches!(
                events.last(),
                Some(GameEvent::Disconnected {
                    error: Some(GameError::Connect(_)),
                    ..
                })
            ),
            "{events:?}"
        );
        server.shutdown().await;
    })
    .await
    .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spectator_that_sends_input_is_not_closed() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let server = crumple_server::start(test_args()).await.unwrap();
        let rt = tokio::runtime::Handle::current();
        let mut client = GameClient::connect_on(
            &rt,
            GameConfig::spectator(server.local_addr, pin_of(&server)),
        );
        let mut events = Vec::new();
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(2) {
            client.send_input(CarInput {
                throttle: 1.0,
                brake: 0.0,
                steer: 0.5,
            });
            while let Some(e) = client.poll_event() {
                events.push(e);
            }
            tokio::time::sleep(Duration::from_millis(16)).await;
        }
        assert_eq!(client.state(), LinkState::Connected, "{events:?}");
        assert!(!events
            .iter()
            .any(|e| matches!(e, GameEvent::Disconnected { .. })));
        assert!(events
            .iter()
            .any(|e| matches!(e, GameEvent::Welcome { car: None, .. })));
        let spawned = events
            .iter()
            .filter(|e| matches!(e, GameEvent::CarSpawned { .. }))
            .count();
        assert_eq!(spawned, 4);
        // Every car has a mesh and an interpolated pose.
        for car in client.cars().collect::<Vec<_>>() {
            let mesh = client.mesh(car).unwrap();
            assert_eq!(mesh.positions.len(), mesh.normals.len());
            assert!(!mesh.triangles.is_empty());
            assert!(client.pose(car).is_some(), "car {car}: no pose");
        }
        let reference = server.reference();
        assert_eq!(reference.closes.total(), 0, "the server closed someone");
        server.shutdown().await;
    })
    .await
    .unwrap();
}
