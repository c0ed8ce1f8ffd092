//! End to end: the token subject is the player's identity. A replayed token
//! (a second session of the same subject) replaces the first session or is
//! refused, as `--duplicate-subject` says; tokens signed with any of the
//! rotated secrets get in, named by their key id; the metrics endpoint
//! shows every client by subject.

#![allow(clippy::unwrap_used)]

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tokio::io::{AsyncReadExt, AsyncWriteExt};

use crumple_server::config::DuplicatePolicy;
use crumple_server::metrics::parse_text;
use crumple_shared::auth;
use crumple_shared::wire::DisconnectReason;
use crumple_tests::{pin_of, raw_client, test_args, wait_close_code, RawError, TEST_TIMEOUT};

fn now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs()
}

fn code(r: DisconnectReason) -> Option<u64> {
    Some(u64::from(r.code()))
}

async fn replay(policy: DuplicatePolicy) {
    let mut args = test_args();
    args.token_secret = Some("old:first,new:second".to_owned());
    args.duplicate_subject = policy;
    let slots = 2;
    args.max_clients = slots;
    let server = crumple_server::start(args).await.unwrap();
    let (addr, pin) = (server.local_addr, pin_of(&server));
    let ann = auth::mint_with_key("old", b"first", "ann", now() + 600).unwrap();
    let first = raw_client(addr, pin, &ann).await.unwrap();
    let second = raw_client(addr, pin, &ann).await;
    // Whichever session is left stays open to the end (dropping it would
    // close it).
    let _left = match policy {
        DuplicatePolicy::Replace => {
            let second = second.unwrap();
            assert_eq!(
                wait_close_code(&first.conn).await,
                code(DisconnectReason::DuplicateIdentity)
            );
            // The new session took over; it holds a car (the old one's is free).
            assert!(second.car.is_some());
            assert!(second.conn.close_reason().is_none());
            second
        }
        DuplicatePolicy::Refuse => {
            match second {
                Err(RawError::Closed(c)) => {
                    assert_eq!(c, code(DisconnectReason::DuplicateIdentity))
                }
                other => panic!("second session of ann: {other:?}"),
            }
            assert!(first.conn.close_reason().is_none());
            first
        }
        DuplicatePolicy::Allow => unreachable!(),
    };
    // A token of a key that is not configured does not get in; another
    // subject under the other key does (the second slot).
    let gone = auth::mint_with_key("older", b"first", "cy", now() + 600).unwrap();
    assert!(matches!(
        raw_client(addr, pin, &gone).await,
        Err(RawError::Closed(c)) if c == code(DisconnectReason::BadToken)
    ));
    let bob = auth::mint_with_key("new", b"second", "bob", now() + 600).unwrap();
    let _bob = raw_client(addr, pin, &bob).await.unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    let r = server.reference();
    assert_eq!(r.clients, slots);
    assert_eq!(r.bookkeeping.subjects, slots as usize);
    assert_eq!(r.closes.get(DisconnectReason::DuplicateIdentity), 1);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_token_replay_replaces_the_older_session() {
    tokio::time::timeout(TEST_TIMEOUT, replay(DuplicatePolicy::Replace))
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_token_replay_is_refused_when_configured() {
    tokio::time::timeout(TEST_TIMEOUT, replay(DuplicatePolicy::Refuse))
        .await
        .unwrap();
}

async fn scrape(addr: std::net::SocketAddr) -> String {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(b"GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).await.unwrap();
    let (head, body) = out.split_once("\r\n\r\n").unwrap();
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    body.to_owned()
}

async fn metrics_endpoint() {
    let mut args = test_args();
    args.token_secret = Some("metrics-secret".to_owned());
    args.metrics_bind = Some("127.0.0.1:0".parse().unwrap());
    args.ai_seconds = 1.0;
    let server = crumple_server::start(args).await.unwrap();
    let maddr = server.metrics_addr.unwrap();
    let (addr, pin) = (server.local_addr, pin_of(&server));
    let token = auth::mint(b"metrics-secret", "dana", now() + 600).unwrap();
    let c = raw_client(addr, pin, &token).await.unwrap();
    let bad = raw_client(addr, pin, "dana.1.00").await;
    assert!(bad.is_err());
    // A few ticks of replication (the client does not read: bytes pile up
    // in quinn, which is fine for a second).
    tokio::time::sleep(Duration::from_millis(500)).await;
    let m = parse_text(&scrape(maddr).await).unwrap();
    assert_eq!(m["crumple_clients"], 1.0);
    assert!(
        m.contains_key("crumple_client_staleness_seconds{conn=\"1\",subject=\"dana\"}"),
        "{m:?}"
    );
    assert_eq!(
        m["crumple_sessions_closed_total{reason=\"bad_token\"}"],
        1.0
    );
    assert_eq!(m["crumple_sessions_accepted_total"], 1.0);
    let ticks = m["crumple_tick_seconds_count{phase=\"total\"}"];
    assert!(ticks > 10.0, "{ticks}");
    for phase in [
        "network",
        "sessions",
        "ai",
        "world",
        "replicate",
        "transmit",
        "close",
    ] {
        let k = format!("crumple_tick_seconds_bucket{{phase=\"{phase}\",le=\"+Inf\"}}");
        assert_eq!(m[&k], ticks, "{k}");
    }
    assert_eq!(
        m["crumple_cars{state=\"awake\"}"] + m["crumple_cars{state=\"asleep\"}"],
        4.0
    );
    assert!(m["crumple_bytes_sent_total{kind=\"keyframe\"}"] > 0.0);
    assert!(m["crumple_bytes_sent_total{kind=\"transform\"}"] > 0.0);
    for how in ["encoded", "shared"] {
        let k = format!("crumple_damage_deltas_total{{how=\"{how}\"}}");
        assert!(m.contains_key(&k), "{k} missing");
    }
    // Another path is a 404, not metrics.
    let mut s = tokio::net::TcpStream::connect(maddr).await.unwrap();
    s.write_all(b"GET / HTTP/1.1\r\n\r\n").await.unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).await.unwrap();
    assert!(out.starts_with("HTTP/1.1 404"), "{out}");
    drop(c);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_metrics_endpoint_scrapes_and_parses() {
    tokio::time::timeout(TEST_TIMEOUT, metrics_endpoint())
        .await
        .unwrap();
}
