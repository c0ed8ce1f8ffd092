//! crumple-examples: runnable programs that use the client's game API
//! ([`crumple_client::game`]), each printing JSON lines a test can check:
//!
//! - `game-loop`: connect to a server, drive for N seconds with a fixed-step
//!   loop, print interpolated transforms and damage events;
//! - `custom-car`: start a server in-process with a car description file,
//!   join it, and check that the mesh the client rebuilt equals the
//!   server's;
//! - `driving-bot`: steer the own car toward a target and brake there.
//!
//! `tests/examples_run.rs` runs each against a real loopback server. This
//! library holds what the three share; it is not an API of its own.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crumple_client::game::{GameClient, GameEvent, LinkState, PoseKind};
use crumple_client::Pin;

/// The flags every networked example takes.
#[derive(Clone, Debug, clap::Args)]
pub struct ServerFlags {
    /// Server address.
    #[arg(long)]
    pub server: SocketAddr,
    /// The server certificate's SHA-256 (hex, as the server prints it).
    #[arg(long)]
    pub cert_sha256: String,
    /// Access token, if the server wants one.
    #[arg(long, default_value = "")]
    pub token: String,
}

impl ServerFlags {
    /// The pin, or an error message.
    pub fn pin(&self) -> Result<Pin, String> {
        Pin::from_hex(&self.cert_sha256).map_err(|e| format!("--cert-sha256: {e}"))
    }
}

/// A fixed-step clock: `wait` sleeps until the next step is due (steps
/// that are late run at once, none is skipped).
#[derive(Debug)]
pub struct FixedStep {
    step: Duration,
    next: Instant,
    /// Steps taken.
    pub steps: u64,
}

impl FixedStep {
    /// Steps of `hz` a second, the first one now.
    pub fn new(hz: u32) -> Self {
        Self {
            step: Duration::from_secs_f64(1.0 / f64::from(hz.max(1))),
            next: Instant::now(),
            steps: 0,
        }
    }

    /// The step length, seconds.
    pub fn dt(&self) -> f32 {
        self.step.as_secs_f32()
    }

    /// Sleeps until the next step.
    pub fn wait(&mut self) {
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        }
        self.next += self.step;
        self.steps += 1;
    }
}

/// Polls `client` (sleeping 10 ms between polls) until it is welcomed, for
/// at most `limit`; every event seen is handed to `seen`. `Err` with the
/// reason if it ended or timed out first.
pub fn wait_welcome(
    client: &mut GameClient,
    limit: Duration,
    mut seen: impl FnMut(&GameEvent),
) -> Result<Option<u32>, String> {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        while let Some(ev) = client.poll_event() {
            seen(&ev);
            match ev {
                GameEvent::Welcome { car, .. } => return Ok(car),
                GameEvent::Disconnected { reason, error } => {
                    return Err(format!("disconnected: {reason:?} {error:?}"))
                }
                _ => {}
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Err("no welcome in time".into())
}

/// One event as a JSON line (`None` for events an example does not print).
pub fn event_json(ev: &GameEvent) -> Option<serde_json::Value> {
    use serde_json::json;
    Some(match ev {
        GameEvent::Welcome {
            client,
            car,
            tick_hz,
        } => json!({"event": "welcome", "client": client, "car": car, "tick_hz": tick_hz}),
        GameEvent::CarSpawned { car, model, asset } => {
            json!({"event": "spawned", "car": car, "model": model, "asset": asset})
        }
        GameEvent::DamageChanged {
            car,
            tick,
            verified,
            changed,
            ..
        } => json!({
            "event": "damage",
            "car": car,
            "tick": tick,
            "verified": verified,
            "ranges": changed.len(),
            "vertices": changed.iter().map(|r| r.end - r.start).sum::<u32>(),
        }),
        GameEvent::Behind { .. } => return None,
        GameEvent::Disconnected { reason, error } => json!({
            "event": "disconnected",
            "reason": reason.map(|r| r.to_string()),
            "error": error.as_ref().map(ToString::to_string),
        }),
    })
}

/// A pose kind's name.
pub fn kind_name(kind: PoseKind) -> &'static str {
    match kind {
        PoseKind::Interpolated => "interpolated",
        PoseKind::Extrapolated { clamped: false, .. } => "extrapolated",
        PoseKind::Extrapolated { clamped: true, .. } => "clamped",
        PoseKind::Held => "held",
    }
}

/// Leaves and waits (at most 2 s) for the end; true if it ended.
pub fn leave(client: &mut GameClient) -> bool {
    if client.state() == LinkState::Ended {
        return true;
    }
    client.leave();
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        while let Some(ev) = client.poll_event() {
            if matches!(ev, GameEvent::Disconnected { .. }) {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}
