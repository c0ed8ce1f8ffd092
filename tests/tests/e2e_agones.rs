//! End to end: the server under `--agones` against a local stand-in for the
//! Agones SDK sidecar (its REST gateway, as the SDK's published API gives
//! it: `POST /ready`, `/health`, `/shutdown`, `/alpha/player/connect` and
//! `/alpha/player/disconnect` with a `{"playerID": ...}` body). The stand-in
//! records the calls; the order must be Ready, Health..., the player's
//! connect and disconnect, Shutdown (at `--max-ticks`), and nothing after.

#![allow(clippy::unwrap_used)]

use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpListener;

use crumple_shared::auth;
use crumple_tests::{pin_of, raw_client, test_args, TEST_TIMEOUT};

type Calls = Arc<Mutex<Vec<(String, String)>>>;

/// Serves the SDK's REST paths on `listener`, recording `(path, body)`.
async fn stand_in(listener: TcpListener, calls: Calls) {
    loop {
        let Ok((mut s, _)) = listener.accept().await else {
            return;
        };
        let calls = calls.clone();
        tokio::spawn(async move {
            let mut buf = Vec::new();
            let mut chunk = [0u8; 1024];
            let (head, body) = loop {
                let n = s.read(&mut chunk).await.unwrap();
                assert!(n > 0, "request cut short");
                buf.extend_from_slice(&chunk[..n]);
                let text = String::from_utf8_lossy(&buf).into_owned();
                if let Some((head, body)) = text.split_once("\r\n\r\n") {
                    let len: usize = head
                        .lines()
                        .find_map(|l| l.strip_prefix("Content-Length: "))
                        .map(|v| v.trim().parse().unwrap())
                        .unwrap_or(0);
                    if body.len() >= len {
                        break (head.to_owned(), body.to_owned());
                    }
                }
            };
            let mut words = head.split_whitespace();
            let (method, path) = (words.next().unwrap(), words.next().unwrap());
            let known = [
                "/ready",
                "/health",
                "/shutdown",
                "/alpha/player/connect",
                "/alpha/player/disconnect",
            ];
            let (status, reply) = if method == "POST" && known.contains(&path) {
                calls.lock().unwrap().push((path.to_owned(), body));
                let reply = if path.starts_with("/alpha/") {
                    "{\"bool\":true}"
                } else {
                    "{}"
                };
                ("200 OK", reply)
            } else {
                ("404 Not Found", "{}")
            };
            let resp = format!(
                "HTTP/1.1 {status}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{reply}",
                reply.len()
            );
            s.write_all(resp.as_bytes()).await.unwrap();
            let _ = s.shutdown().await;
        });
    }
}

async fn agones_lifecycle() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = listener.local_addr().unwrap().port();
    let calls = Calls::default();
    tokio::spawn(stand_in(listener, calls.clone()));
    let mut args = test_args();
    args.agones = true;
    args.agones_sdk_port = port;
    args.agones_health_ms = 150;
    args.tick_hz = 60;
    args.max_ticks = 150;
    args.token_secret = Some("agones-secret".to_owned());
    let server = crumple_server::start(args).await.unwrap();
    let token = auth::mint(
        b"agones-secret",
        "eve",
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_secs()
            + 600,
    )
    .unwrap();
    let c = raw_client(server.local_addr, pin_of(&server), &token)
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(400)).await;
    c.conn.close(0u32.into(), b"bye");
    drop(c);
    let summary = server.wait().await;
    assert_eq!(summary.ticks, 150);
    let calls = calls.lock().unwrap().clone();
    let paths: Vec<&str> = calls.iter().map(|(p, _)| p.as_str()).collect();
    assert_eq!(paths.first(), Some(&"/ready"), "{paths:?}");
    assert_eq!(paths.last(), Some(&"/shutdown"), "{paths:?}");
    assert_eq!(paths.iter().filter(|p| **p == "/shutdown").count(), 1);
    assert_eq!(paths.iter().filter(|p| **p == "/ready").count(), 1);
    let health = paths.iter().filter(|p| **p == "/health").count();
    assert!(health >= 3, "{health} health calls in 2.5 s: {paths:?}");
    let at = |what: &str| paths.iter().position(|p| *p == what).unwrap();
    let (conn, disc) = (at("/alpha/player/connect"), at("/alpha/player/disconnect"));
    assert!(conn < disc && disc < paths.len() - 1, "{paths:?}");
    let body = |i: usize| serde_json_like(&calls[i].1);
    assert_eq!(body(conn), "eve");
    assert_eq!(body(disc), "eve");
}

/// The `playerID` of a `{"playerID":"..."}` body.
fn serde_json_like(body: &str) -> String {
    body.trim()
        .strip_prefix("{\"playerID\":\"")
        .and_then(|r| r.strip_suffix("\"}"))
        .unwrap_or_else(|| panic!("body {body:?}"))
        .to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_agones_sdk_sees_ready_health_players_shutdown_in_order() {
    tokio::time::timeout(TEST_TIMEOUT, agones_lifecycle())
        .await
        .unwrap();
}
