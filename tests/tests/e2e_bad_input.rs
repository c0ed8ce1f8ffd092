//! End to end: hostile and broken clients each get their own connection
//! closed with the right reason code, while the server keeps ticking and
//! well-behaved bots (with valid tokens) still converge.

#![allow(clippy::unwrap_used)]

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use bytes::Bytes;
use crumple_client::{run_swarm, SwarmConfig};
use crumple_server::limits::Limits;
use crumple_shared::auth;
use crumple_shared::wire::framing::frame;
use crumple_shared::wire::{encode_client, ClientMsg, DisconnectReason, Role, WireInput};
use crumple_tests::{pin_of, raw_client, test_args, wait_close_code, RawError, TEST_TIMEOUT};

const SECRET: &str = "e2e-secret";

/// Builds a bad client's datagrams from the car it was given.
type MakeDatagrams = Box<dyn Fn(Option<u32>) -> Vec<Bytes>>;

fn now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs()
}

fn code(r: DisconnectReason) -> Option<u64> {
    Some(u64::from(r.code()))
}

async fn bad_input() {
    let mut args = test_args();
    args.cars = 6;
    args.ai_seconds = 2.0;
    args.token_secret = Some(SECRET.to_owned());
    // The swarm's bots and the raw clients share one token (one subject).
    args.duplicate_subject = crumple_server::config::DuplicatePolicy::Allow;
    let limits = Limits {
        max_datagram: 300,
        ..Limits::default()
    };
    let server = crumple_server::start_with_limits(args, limits)
        .await
        .unwrap();
    let addr = server.local_addr;
    let pin = pin_of(&server);
    let good = auth::mint(SECRET.as_bytes(), "bot", now() + 600).unwrap();
    let swarm = tokio::spawn(run_swarm(SwarmConfig {
        server: addr,
        pin,
        token: good.clone(),
        bots: 2,
        seconds: 8.0,
        late_join_after: None,
        impair: None,
        seed: 5,
        settle_s: 5.0,
        normals: false,
        assets: None,
    }));
    tokio::time::sleep(Duration::from_millis(500)).await;
    let tick_before = server.reference().tick;

    // Tokens: none, another secret's, expired.
    let expired = auth::mint(SECRET.as_bytes(), "bot", now() - 10).unwrap();
    let forged = auth::mint(b"not the secret", "bot", now() + 600).unwrap();
    for (what, token) in [("no token", ""), ("forged", &forged), ("expired", &expired)] {
        match raw_client(addr, pin, token).await {
            Err(RawError::Closed(c)) => {
                assert_eq!(c, code(DisconnectReason::BadToken), "{what}")
            }
            other => panic!("{what}: {other:?}"),
        }
    }

    // Datagrams after a valid welcome.
    // The Input kind with its body cut off.
    let garbage = Bytes::from_static(&[1, 0xff]);
    let unknown = Bytes::from_static(&[99]);
    let oversized = Bytes::from(vec![0u8; 600]);
    let cases: Vec<(&str, MakeDatagrams, DisconnectReason)> = vec![
        (
            "garbage datagram",
            Box::new(move |_| vec![garbage.clone()]),
            DisconnectReason::Malformed,
        ),
        (
            "unknown kind",
            Box::new(move |_| vec![unknown.clone()]),
            DisconnectReason::UnknownKind,
        ),
        (
            "oversized datagram",
            Box::new(move |_| vec![oversized.clone()]),
            DisconnectReason::TooLarge,
        ),
        (
            "flood",
            Box::new(|_| {
                let ack = Bytes::from(encode_client(&ClientMsg::Ack {
                    cars: vec![],
                    transforms: 0,
                }));
                vec![ack; 400]
            }),
            DisconnectReason::Flooding,
        ),
        (
            "someone else's car",
            Box::new(|car| {
                let other = (car.unwrap_or(0) + 1) % 6;
                vec![Bytes::from(encode_client(&ClientMsg::Input {
                    seq: 1,
                    car: other,
                    input: WireInput::default(),
                }))]
            }),
            DisconnectReason::NotYourCar,
        ),
        (
            "absurd input",
            Box::new(|car| {
                vec![Bytes::from(encode_client(&ClientMsg::Input {
                    seq: 1,
                    car: car.unwrap_or(0),
                    input: WireInput {
                        throttle: i8::MIN,
                        brake: 0,
                        steer: 0,
                    },
                }))]
            }),
            DisconnectReason::BadInput,
        ),
    ];
    for (what, make, want) in cases {
        let c = raw_client(addr, pin, &good).await.unwrap();
        assert!(c.car.is_some(), "{what}: a free car");
        for d in make(c.car) {
            // Oversized datagrams may exceed the path's limit; then the
            // driver-side limit is tested with what fits.
            if c.conn.send_datagram(d.clone()).is_err() {
                break;
            }
        }
        assert_eq!(wait_close_code(&c.conn).await, code(want), "{what}");
    }

    // Stream: a garbage frame, a frame header over the limit, a second hello.
    let hello_again = frame(&encode_client(&ClientMsg::Hello {
        protocol: 1,
        token: good.clone(),
        role: Role::Driver,
    }));
    let mut huge = (1u32 << 20).to_le_bytes().to_vec();
    huge.extend_from_slice(&[0; 16]);
    for (what, bytes, want) in [
        (
            "garbage frame",
            frame(&[0, 0xff]),
            DisconnectReason::Malformed,
        ),
        ("huge frame", huge, DisconnectReason::TooLarge),
        ("hello twice", hello_again, DisconnectReason::OutOfOrder),
    ] {
        let mut c = raw_client(addr, pin, &good).await.unwrap();
        c.send.write_all(&bytes).await.unwrap();
        assert_eq!(wait_close_code(&c.conn).await, code(want), "{what}");
    }

    // The server kept ticking; only the bad connections were closed.
    let r = server.reference();
    assert!(
        r.tick > tick_before + 10,
        "ticks {tick_before} -> {}",
        r.tick
    );
    let report = swarm.await.unwrap().unwrap();
    assert!(report.all_converged, "{:?}", report.problems);
    for b in &report.bots {
        assert!(b.closed.is_none() && b.error.is_none(), "{b:?}");
    }
    let closes = server.reference().closes;
    assert_eq!(closes.total(), 12, "{closes:?}");
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_bad_input_closes_only_that_connection() {
    tokio::time::timeout(TEST_TIMEOUT, bad_input())
        .await
        .unwrap();
}
