//! Agones integration (`--agones`): the server reports its lifecycle to the
//! Agones SDK sidecar through the SDK's local REST gateway
//! (`http://127.0.0.1:$AGONES_SDK_HTTP_PORT`, the same service as its gRPC
//! API): `POST /ready` once listening, `POST /health` every
//! `--agones-health-ms`, `POST /alpha/player/connect` and
//! `/alpha/player/disconnect` with the token subject as `playerID` when a
//! session is accepted and when it ends, and `POST /shutdown` when the tick
//! loop ends (`--max-ticks` reached, or a drain by SIGTERM).
//!
//! The tick loop never waits for the sidecar: it queues calls to one task
//! that makes them in order. Ready is retried (the sidecar may start after
//! the server); other failed calls are logged and dropped.
//!
//! What it does not do: no allocation, labels, counters or lists, no
//! WatchGameServer; player tracking is an Alpha feature of Agones (enable
//! the `PlayerTracking` feature gate, or the calls fail and are only logged).

use std::net::SocketAddr;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tracing::{debug, info, warn};

/// Why an SDK call failed.
#[derive(Debug, thiserror::Error)]
pub enum AgonesError {
    /// The sidecar could not be reached or the exchange failed.
    #[error("agones sdk {path}: {source}")]
    Io {
        /// The call.
        path: String,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The sidecar answered with another status than 200.
    #[error("agones sdk {path}: HTTP status {status}")]
    Status {
        /// The call.
        path: String,
        /// The status line's code (0: no parsable status line).
        status: u16,
    },
    /// The call took longer than its bound.
    #[error("agones sdk {0}: timed out")]
    Timeout(String),
}

/// A client of the SDK's REST gateway.
#[derive(Clone, Copy, Debug)]
pub struct AgonesSdk {
    addr: SocketAddr,
}

/// Bound on one SDK call.
const CALL_TIMEOUT: Duration = Duration::from_secs(2);
/// Longest SDK response read, bytes.
const MAX_RESPONSE: usize = 64 * 1024;

impl AgonesSdk {
    /// The gateway at `addr` (normally `127.0.0.1:$AGONES_SDK_HTTP_PORT`).
    pub fn new(addr: SocketAddr) -> Self {
        Self { addr }
    }

    /// `POST path` with a JSON body; the response body.
    pub async fn post(&self, path: &str, body: &str) -> Result<String, AgonesError> {
        match tokio::time::timeout(CALL_TIMEOUT, self.exchange(path, body)).await {
            Ok(r) => r,
            Err(_) => Err(AgonesError::Timeout(path.to_owned())),
        }
    }

    async fn exchange(&self, path: &str, body: &str) -> Result<String, AgonesError> {
        let io = |source| AgonesError::Io {
            path: path.to_owned(),
            source,
        };
        let mut s = TcpStream::connect(self.addr).await.map_err(io)?;
        let req = format!(
            "POST {path} HTTP/1.1\r\nHost: {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            self.addr,
            body.len()
        );
        s.write_all(req.as_bytes()).await.map_err(io)?;
        let mut resp = Vec::new();
        let mut chunk = [0u8; 4096];
        loop {
            let n = s.read(&mut chunk).await.map_err(io)?;
            if n == 0 || resp.len() >= MAX_RESPONSE {
                break;
            }
            resp.extend_from_slice(chunk.get(..n).unwrap_or_default());
        }
        let text = String::from_utf8_lossy(&resp);
        let status = text
            .split_whitespace()
            .nth(1)
            .and_then(|c| c.parse::<u16>().ok())
            .unwrap_or(0);
        if status != 200 {
            return Err(AgonesError::Status {
                path: path.to_owned(),
                status,
            });
        }
        Ok(text
            .split_once("\r\n\r\n")
            .map(|(_, b)| b.to_owned())
            .unwrap_or_default())
    }
}

/// What the tick loop asks the SDK task to report.
#[derive(Debug)]
enum Cmd {
    Connect(String),
    Disconnect(String),
    Shutdown,
}

/// The tick loop's side of the SDK task.
#[derive(Debug)]
pub struct Agones {
    tx: mpsc::UnboundedSender<Cmd>,
    task: JoinHandle<()>,
}

impl Agones {
    /// Starts the SDK task: Ready (retried for up to `ready_for`), then
    /// Health every `health_every` and the queued player calls, in order.
    pub fn start(sdk: AgonesSdk, health_every: Duration, ready_for: Duration) -> Self {
        let (tx, rx) = mpsc::unbounded_channel();
        let task = tokio::spawn(run(sdk, rx, health_every, ready_for));
        Self { tx, task }
    }

    /// A player (token subject) joined.
    pub fn player_connect(&self, subject: &str) {
        let _ = self.tx.send(Cmd::Connect(subject.to_owned()));
    }

    /// A player left.
    pub fn player_disconnect(&self, subject: &str) {
        let _ = self.tx.send(Cmd::Disconnect(subject.to_owned()));
    }

    /// Reports Shutdown after what is queued, and waits (bounded) for it.
    pub async fn shutdown(self) {
        let _ = self.tx.send(Cmd::Shutdown);
        let _ = tokio::time::timeout(Duration::from_secs(5), self.task).await;
    }
}

async fn run(
    sdk: AgonesSdk,
    mut rx: mpsc::UnboundedReceiver<Cmd>,
    health_every: Duration,
    ready_for: Duration,
) {
    let t0 = tokio::time::Instant::now();
    loop {
        match sdk.post("/ready", "{}").await {
            Ok(_) => {
                info!("agones: ready");
                break;
            }
            Err(e) if t0.elapsed() < ready_for => {
                debug!(error = %e, "agones: sidecar not ready yet; retrying");
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
            Err(e) => {
                warn!(error = %e, "agones: Ready failed; giving up on the SDK");
                // Drain the queue so the tick loop never blocks on it.
                while let Some(cmd) = rx.recv().await {
                    if matches!(cmd, Cmd::Shutdown) {
                        return;
                    }
                }
                return;
            }
        }
    }
    let mut health = tokio::time::interval(health_every);
    health.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = health.tick() => {
                if let Err(e) = sdk.post("/health", "{}").await {
                    warn!(error = %e, "agones: Health failed");
                }
            }
            cmd = rx.recv() => {
                let (path, body) = match cmd {
                    Some(Cmd::Connect(p)) => ("/alpha/player/connect", player(&p)),
                    Some(Cmd::Disconnect(p)) => ("/alpha/player/disconnect", player(&p)),
                    Some(Cmd::Shutdown) | None => {
                        match sdk.post("/shutdown", "{}").await {
                            Ok(_) => info!("agones: shutdown"),
                            Err(e) => warn!(error = %e, "agones: Shutdown failed"),
                        }
                        return;
                    }
                };
                if let Err(e) = sdk.post(path, &body).await {
                    warn!(error = %e, "agones: player tracking call failed");
                }
            }
        }
    }
}

/// The SDK's `PlayerID` message as JSON (subjects are `[A-Za-z0-9_-]`, so
/// nothing needs escaping; anything else is dropped to be safe).
fn player(subject: &str) -> String {
    let clean: String = subject
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-')
        .collect();
    format!("{{\"playerID\":\"{clean}\"}}")
}
