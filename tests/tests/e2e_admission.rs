//! End to end, on real QUIC over loopback: admission under attack.
//!
//! - slowloris: connections that send two bytes of a frame header and
//!   nothing more never keep a client with a valid token out for longer than
//!   the hello deadline, even when they fill every handshake place;
//! - the per-address cap on connections in the handshake;
//! - churn: thousands of refused and rejected connections leave the
//!   server's per-connection bookkeeping as large as it was.

#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crumple_server::admission::Refusal;
use crumple_server::ServerHandle;
use crumple_shared::auth;
use crumple_shared::wire::DisconnectReason;
use crumple_tests::{pin_of, raw_client, test_args, wait_close_code, RawError, TEST_TIMEOUT};

const SECRET: &str = "admission-secret";

/// The tests of this file one at a time: the slowloris test times a
/// deadline to a second, and the churn test's 5,000 connections running
/// beside it on two cores took that second (a CI run under a fuzzer).
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

fn now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs()
}

fn token(subject: &str) -> String {
    auth::mint(SECRET.as_bytes(), subject, now() + 600).unwrap()
}

/// A connection that finishes the QUIC handshake, opens its stream and
/// sends two bytes of a four-byte frame header, then nothing.
async fn slowloris(server: &ServerHandle) -> (quinn::Endpoint, quinn::Connection) {
    let ep = crumple_client::client_endpoint(server.local_addr).unwrap();
    let conn = crumple_client::connect(&ep, server.local_addr, pin_of(server))
        .await
        .unwrap();
    let (mut send, _recv) = conn.open_bi().await.unwrap();
    send.write_all(&[7, 0]).await.unwrap();
    // Keep the stream open: forget it (the connection owns the stream state).
    std::mem::forget(send);
    (ep, conn)
}

/// Tries a valid client every 100 ms until it is welcomed; the time it took.
async fn get_in(server: &ServerHandle, subject: &str) -> (Duration, crumple_tests::RawClient) {
    let t0 = Instant::now();
    loop {
        match raw_client(server.local_addr, pin_of(server), &token(subject)).await {
            Ok(c) => return (t0.elapsed(), c),
            Err(RawError::Closed(_) | RawError::Net(_)) => {
                tokio::time::sleep(Duration::from_millis(100)).await
            }
        }
    }
}

async fn slowloris_never_keeps_a_valid_client_out() {
    let deadline = Duration::from_millis(1500);
    for handshakes in [4, 256] {
        let mut args = test_args();
        args.max_clients = 4;
        args.max_handshakes = handshakes;
        args.max_handshakes_per_addr = 64;
        args.hello_deadline_ms = deadline.as_millis() as u64;
        args.token_secret = Some(SECRET.to_owned());
        let server = crumple_server::start(args).await.unwrap();
        let mut lorises = Vec::new();
        for _ in 0..4 {
            lorises.push(slowloris(&server).await);
        }
        let (took, client) = get_in(&server, "valid").await;
        if handshakes == 4 {
            // Every handshake place is held: the client gets in once the
            // deadline has closed the slowloris connections, not later.
            assert!(
                took <= deadline + Duration::from_millis(1000),
                "valid client kept out for {took:?} (deadline {deadline:?})"
            );
        } else {
            // Pending connections hold no slot: straight in.
            assert!(took < deadline, "valid client kept out for {took:?}");
        }
        assert!(client.car.is_some());
        for (_, conn) in &lorises {
            assert_eq!(
                wait_close_code(conn).await,
                Some(u64::from(DisconnectReason::Timeout.code()))
            );
        }
        // The valid client was not disturbed by the deadline.
        assert!(client.conn.close_reason().is_none());
        // The reference is published at the end of each tick: a client can
        // see its close before the tick that made it is published.
        let mut refs = server.watch_reference();
        let timeouts = |r: &crumple_server::Reference| r.closes.get(DisconnectReason::Timeout);
        let _ =
            tokio::time::timeout(Duration::from_secs(2), refs.wait_for(|r| timeouts(r) >= 4)).await;
        let r = server.reference();
        assert_eq!(r.clients, 1);
        assert_eq!(timeouts(&r), 4, "{:?}", r.closes);
        server.shutdown().await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_slowloris_never_keeps_a_valid_client_out_past_the_deadline() {
    let _serial = ONE_AT_A_TIME.lock().await;
    tokio::time::timeout(TEST_TIMEOUT, slowloris_never_keeps_a_valid_client_out())
        .await
        .unwrap();
}

async fn per_address_cap() {
    let mut args = test_args();
    args.max_handshakes_per_addr = 2;
    args.hello_deadline_ms = 2000;
    let server = crumple_server::start(args).await.unwrap();
    let _a = slowloris(&server).await;
    let _b = slowloris(&server).await;
    let ep = crumple_client::client_endpoint(server.local_addr).unwrap();
    let third = crumple_client::connect(&ep, server.local_addr, pin_of(&server)).await;
    assert!(third.is_err(), "a third handshake from one address got in");
    // The reference is published every tick: wait for the one after.
    let sizes = settled(&server, |b| b.admission.refused[2] > 0)
        .await
        .admission;
    assert_eq!(sizes.refused, [0, 0, 1], "{sizes:?}");
    assert_eq!(sizes.pending, 2);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_handshakes_per_address_are_capped() {
    let _serial = ONE_AT_A_TIME.lock().await;
    tokio::time::timeout(TEST_TIMEOUT, per_address_cap())
        .await
        .unwrap();
}

/// Waits (at most 10 s) until the published bookkeeping satisfies `done`
/// (it is published once a tick); the bookkeeping then.
async fn settled(
    server: &ServerHandle,
    done: impl Fn(&crumple_server::Bookkeeping) -> bool,
) -> crumple_server::Bookkeeping {
    let t0 = Instant::now();
    loop {
        let b = server.reference().bookkeeping;
        if done(&b) || t0.elapsed() > Duration::from_secs(10) {
            return b;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// The endpoint has drained closed connections down to `open`.
fn drained(open: usize) -> impl Fn(&crumple_server::Bookkeeping) -> bool {
    move |b| b.endpoint_connections <= open && b.sessions <= open && b.closing == 0
}

async fn churn_leaves_bookkeeping_flat() {
    let mut args = test_args();
    args.max_clients = 1;
    // The holder of the one slot reads nothing and acks nothing: it must
    // not be dropped for that while the churn runs (a loaded machine takes
    // longer than the default ack timeout), or its slot would free up.
    args.ack_timeout_s = 3600.0;
    args.token_secret = Some(SECRET.to_owned());
    // Eight forgers on one address reconnect as soon as they see their
    // close, a moment before the server counts that connection's handshake
    // as over: with the default cap of eight handshakes per address, a
    // loaded machine refused one before its hello (a CI run under a
    // concurrent fuzzer). The cap has its own test; this one is the churn.
    args.max_handshakes_per_addr = 64;
    let server = crumple_server::start(args).await.unwrap();
    let addr = server.local_addr;
    let pin = pin_of(&server);
    // Connections rejected after their hello (a forged token): each is a
    // full handshake, a hello, a close with a reason.
    let forged = auth::mint(b"another secret", "mallory", now() + 600).unwrap();
    let mut tasks = tokio::task::JoinSet::new();
    for _ in 0..8 {
        let forged = forged.clone();
        tasks.spawn(async move {
            for _ in 0..40 {
                match raw_client(addr, pin, &forged).await {
                    Err(RawError::Closed(c)) => {
                        assert_eq!(c, Some(u64::from(DisconnectReason::BadToken.code())))
                    }
                    other => panic!("forged token: {other:?}"),
                }
            }
        });
    }
    while let Some(r) = tasks.join_next().await {
        r.unwrap();
    }
    let (_, client) = get_in(&server, "holder").await;
    let before = settled(&server, drained(1)).await;
    // The server is full: 5,000 connections refused before their handshake.
    let ep = crumple_client::client_endpoint(addr).unwrap();
    for _ in 0..50 {
        let mut batch = tokio::task::JoinSet::new();
        for _ in 0..100 {
            let ep = ep.clone();
            batch.spawn(async move { crumple_client::connect(&ep, addr, pin).await.is_err() });
        }
        while let Some(r) = batch.join_next().await {
            assert!(r.unwrap(), "a connection got past a full server");
        }
    }
    let full = Refusal::ALL
        .iter()
        .position(|x| *x == Refusal::Full)
        .unwrap();
    let after = settled(&server, |b| {
        drained(1)(b) && b.admission.refused[full] >= 5000
    })
    .await;
    let r = server.reference();
    assert_eq!(
        r.closes.get(DisconnectReason::BadToken),
        320,
        "{:?}",
        r.closes
    );
    assert_eq!(r.recent_closes.len(), crumple_server::server::RECENT_CLOSES);
    // Each attempt is refused once, unless its Initial is sent again before
    // the refusal arrives (a loaded machine): then the repeat is refused
    // too, as a new connection. None gets in (asserted above).
    let refused = after.admission.refused[full];
    assert!((5000..=5050).contains(&refused), "{after:?}");
    // Every per-connection structure is as large as before the flood.
    let shape = |b: &crumple_server::Bookkeeping| {
        (
            b.sessions,
            b.closing,
            b.subjects,
            b.log_kinds,
            b.admission.conns,
            b.admission.addrs,
            b.admission.pending,
            b.admission.active,
            b.endpoint_connections,
        )
    };
    assert_eq!(shape(&before), (1, 0, 1, 1, 1, 0, 0, 1, 1), "{before:?}");
    assert_eq!(shape(&after), shape(&before), "{before:?} -> {after:?}");
    assert!(client.conn.close_reason().is_none());
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_thousands_of_refused_connections_leave_bookkeeping_flat() {
    let _serial = ONE_AT_A_TIME.lock().await;
    tokio::time::timeout(Duration::from_secs(90), churn_leaves_bookkeeping_flat())
        .await
        .unwrap();
}
