//! Connecting, and the headless bot: a [`GameClient`] (the game-loop API)
//! driven by a seeded policy, with a report of what it saw.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use quinn::{Connection, Endpoint};
use serde::Serialize;
use tokio::sync::watch;
use tracing::{debug, warn};

use crumple_shared::rng::SplitMix64;
use crumple_shared::wire::{DisconnectReason, Role};
use crumple_shared::world::CarInput;

use crate::game::{GameClient, GameConfig, GameError, GameEvent, InterpParams, LinkState};
use crate::tls::{client_config, Pin, PinError};

/// Why a client could not connect or lost its connection.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The TLS configuration could not be built.
    #[error(transparent)]
    Pin(#[from] PinError),
    /// The local UDP socket could not be opened.
    #[error("endpoint: {0}")]
    Endpoint(std::io::Error),
    /// The connection could not be started.
    #[error("connect: {0}")]
    Connect(#[from] quinn::ConnectError),
    /// The handshake failed (wrong pin, no server, refused).
    #[error("connection: {0}")]
    Connection(#[from] quinn::ConnectionError),
    /// Timed out.
    #[error("timed out: {0}")]
    Timeout(&'static str),
    /// Writing the stream failed.
    #[error("stream write: {0}")]
    Write(#[from] quinn::WriteError),
}

/// A client endpoint on an ephemeral port of the right address family.
pub fn client_endpoint(server: SocketAddr) -> Result<Endpoint, ClientError> {
    let bind: SocketAddr = if server.is_ipv6() {
        (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
    } else {
        (std::net::Ipv4Addr::UNSPECIFIED, 0).into()
    };
    Endpoint::client(bind).map_err(ClientError::Endpoint)
}

/// Connects to `server` pinning its certificate; 5 s handshake bound.
pub async fn connect(
    endpoint: &Endpoint,
    server: SocketAddr,
    pin: Pin,
) -> Result<Connection, ClientError> {
    let connecting = endpoint.connect_with(client_config(pin)?, server, "localhost")?;
    match tokio::time::timeout(Duration::from_secs(5), connecting).await {
        Ok(r) => Ok(r?),
        Err(_) => Err(ClientError::Timeout("handshake")),
    }
}

/// Handshake attempts [`connect_with_backoff`] makes.
pub const HANDSHAKE_ATTEMPTS: u32 = 5;

/// [`connect`], retried with exponential backoff (0.2, 0.4, 0.8, 1.6 s)
/// while the handshake fails or times out (a lossy path loses handshake
/// packets too); returns the connection and the retries it took.
pub async fn connect_with_backoff(
    endpoint: &Endpoint,
    server: SocketAddr,
    pin: Pin,
    attempts: u32,
) -> Result<(Connection, u32), ClientError> {
    let mut delay = Duration::from_millis(200);
    let mut retry = 0;
    loop {
        match connect(endpoint, server, pin).await {
            Ok(c) => return Ok((c, retry)),
            // Only a handshake that timed out is retried: a refusal or a
            // pin that does not match will not change next time.
            Err(e) if retry + 1 >= attempts || !timed_out(&e) => return Err(e),
            Err(e) => {
                debug!(error = %e, retry, "handshake failed; retrying");
                tokio::time::sleep(delay).await;
                delay *= 2;
                retry += 1;
            }
        }
    }
}

fn timed_out(e: &ClientError) -> bool {
    matches!(
        e,
        ClientError::Timeout(_) | ClientError::Connection(quinn::ConnectionError::TimedOut)
    )
}

/// How one bot runs.
#[derive(Clone, Debug)]
pub struct BotConfig {
    /// Its name in the report.
    pub name: String,
    /// Server (or relay) address.
    pub server: SocketAddr,
    /// Certificate pin.
    pub pin: Pin,
    /// Token for the hello (empty: none).
    pub token: String,
    /// Seed of the driving policy.
    pub seed: u64,
    /// Drive until this long after the swarm started (`run_bot`'s
    /// `started`), then brake and hold still (the session keeps running).
    /// Measured from the swarm's start, not the connection's, so a bot that
    /// got in late (a handshake retried, a reconnect) brakes with the
    /// others and the cars have the same time to settle.
    pub drive_for: Duration,
    /// Keep vertex normals in the meshes (slower).
    pub normals: bool,
    /// Folder of local car assets (`--assets DIR`); `None`: built-in and
    /// received meshes only.
    pub assets: Option<std::path::PathBuf>,
}

/// What one bot saw (the per-bot part of the report).
#[derive(Clone, Debug, Default, Serialize)]
pub struct BotReport {
    /// The bot's name.
    pub name: String,
    /// Client id the server gave.
    pub client: Option<u32>,
    /// The car it drove.
    pub car: Option<u32>,
    /// Seconds after the run started that it connected.
    pub joined_after_s: f64,
    /// Seconds it was connected.
    pub connected_s: f64,
    /// UDP bytes received.
    pub bytes_down: u64,
    /// UDP bytes sent.
    pub bytes_up: u64,
    /// QUIC datagrams received.
    pub datagrams_down: u64,
    /// QUIC datagrams sent.
    pub datagrams_up: u64,
    /// Damage datagram bytes received.
    pub damage_bytes: u64,
    /// Transform datagram bytes received.
    pub transform_bytes: u64,
    /// Keyframe bytes received.
    pub keyframe_bytes: u64,
    /// Distinct server ticks seen in damage or transforms.
    pub ticks_seen: u64,
    /// Cars mirrored.
    pub cars_seen: u64,
    /// Digest checks passed (state equals the server's announced digest).
    pub digest_checks_passed: u64,
    /// Digest checks failed.
    pub digest_checks_failed: u64,
    /// Per car: tick held and hex state digest at the end.
    pub final_state: BTreeMap<u32, (u64, String)>,
    /// Per car: hex mesh digest at the end.
    pub final_mesh: BTreeMap<u32, String>,
    /// Vertices recomputed incrementally.
    pub vertices_updated: u64,
    /// The longest time, s, the bot held a car's state older than one the
    /// server had already sent it: a delta it could not apply, until it
    /// held that tick or newer, and the ticks the server says it had been
    /// sending a newer state before one arrived (lost datagrams).
    pub max_staleness_s: f64,
    /// Handshakes that failed before one succeeded (all connections).
    pub handshake_retries: u32,
    /// Times the bot connected again after its connection was dropped.
    pub reconnects: u32,
    /// Why each dropped connection ended, in order.
    pub drops: Vec<String>,
    /// Why the connection ended, if the server closed it.
    pub closed: Option<String>,
    /// A local error, if one ended the bot.
    pub error: Option<String>,
}

/// What the runner tells its bots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BotCtl {
    /// Keep going.
    Run,
    /// Take the final snapshot and leave.
    Finish,
}

/// The bot's driving policy: full throttle with a steer that changes every
/// second or so, and a reverse now and then.
#[derive(Clone, Debug)]
struct Policy {
    rng: SplitMix64,
    steer: f32,
    ticks_left: u32,
    reversing: bool,
}

impl Policy {
    fn new(seed: u64) -> Self {
        Self {
            rng: SplitMix64::new(seed),
            steer: 0.0,
            ticks_left: 0,
            reversing: false,
        }
    }

    fn next(&mut self) -> CarInput {
        if self.ticks_left == 0 {
            self.reversing = self.rng.unit() < 0.2;
            self.steer = self.rng.unit() * 2.0 - 1.0;
            self.ticks_left = 30 + (self.rng.unit() * 90.0) as u32;
        }
        self.ticks_left -= 1;
        CarInput {
            throttle: if self.reversing { -0.6 } else { 0.9 },
            brake: 0.0,
            steer: self.steer,
        }
    }
}

/// Runs one bot until `ctl` says finish or the server closes it.
pub async fn run_bot(
    cfg: BotConfig,
    started: Instant,
    mut ctl: watch::Receiver<BotCtl>,
) -> BotReport {
    let mut report = BotReport {
        name: cfg.name.clone(),
        joined_after_s: started.elapsed().as_secs_f64(),
        ..BotReport::default()
    };
    let mut backoff = RECONNECT_BACKOFF;
    loop {
        report.closed = None;
        let ended = one_connection(&cfg, started, &mut report, &mut ctl).await;
        let finishing = *ctl.borrow() == BotCtl::Finish;
        let retry = !finishing
            && report.error.is_none()
            && report.reconnects < MAX_RECONNECTS
            && matches!(
                ended,
                None | Some(
                    DisconnectReason::Timeout
                        | DisconnectReason::AckTimeout
                        | DisconnectReason::ServerFull
                        | DisconnectReason::Flooding
                )
            );
        if !retry {
            break;
        }
        // Dropped: come back (a new session; the server sends a keyframe).
        let why = report
            .closed
            .take()
            .unwrap_or_else(|| "connection lost".into());
        debug!(bot = %cfg.name, %why, "dropped; reconnecting");
        report.drops.push(why);
        report.reconnects += 1;
        tokio::select! {
            () = tokio::time::sleep(backoff) => {}
            _ = ctl.changed() => {}
        }
        backoff = (backoff * 2).min(Duration::from_secs(4));
        if *ctl.borrow() == BotCtl::Finish {
            break;
        }
    }
    report
}

/// Most reconnects of one bot.
pub const MAX_RECONNECTS: u32 = 5;
/// Wait before the first reconnect (doubling up to 4 s).
const RECONNECT_BACKOFF: Duration = Duration::from_millis(200);
/// Longest wait for a closed connection's transport to end (its figures).
const END_WAIT: Duration = Duration::from_secs(3);

/// Runs one connection (a [`GameClient`] on this runtime) to its end; the
/// report's connection figures add up over connections, its final state is
/// this connection's. Returns the close reason, if there was one (`None`:
/// the connection was lost or could not be made).
async fn one_connection(
    cfg: &BotConfig,
    started: Instant,
    report: &mut BotReport,
    ctl: &mut watch::Receiver<BotCtl>,
) -> Option<DisconnectReason> {
    let game = GameConfig {
        server: cfg.server,
        pin: cfg.pin,
        token: cfg.token.clone(),
        role: Role::Driver,
        normals: cfg.normals,
        assets: cfg.assets.clone(),
        interp: InterpParams::default(),
    };
    let mut client = GameClient::connect_on(&tokio::runtime::Handle::current(), game);
    let reason = drive(cfg, started, &mut client, report, ctl).await;
    // Close what is still open, and wait (bounded) for the transport's
    // figures.
    client.leave();
    let until = Instant::now() + END_WAIT;
    while client.state() != LinkState::Ended && Instant::now() < until {
        let _ = tokio::time::timeout(Duration::from_millis(100), client.changed()).await;
        client.poll();
    }
    if let Some(st) = client.connection_stats() {
        report.bytes_down += st.udp_rx.bytes;
        report.bytes_up += st.udp_tx.bytes;
        report.datagrams_down += st.frame_rx.datagram;
        report.datagrams_up += st.frame_tx.datagram;
    }
    report.handshake_retries += client.handshake_retries();
    let replica = client.replica();
    let session = replica.session();
    let ss = session.stats();
    report.damage_bytes += ss.damage_bytes;
    report.transform_bytes += ss.transform_bytes;
    report.keyframe_bytes += ss.keyframe_bytes;
    report.car = session.car();
    report.cars_seen = session.cars().len() as u64;
    report.final_state.clear();
    report.final_mesh.clear();
    for (&id, c) in session.cars() {
        report.digest_checks_passed += c.checks_passed;
        report.digest_checks_failed += c.checks_failed;
        if let Some(t) = c.tick {
            report.final_state.insert(id, (t, c.digest.to_string()));
        }
        if let Some(d) = replica.mirror().digest(id) {
            report.final_mesh.insert(id, d.to_string());
        }
    }
    report.vertices_updated += replica.mirror().vertices_updated;
    reason
}

/// Drives until the session ends or `ctl` says finish; the close reason.
async fn drive(
    cfg: &BotConfig,
    started: Instant,
    client: &mut GameClient,
    report: &mut BotReport,
    ctl: &mut watch::Receiver<BotCtl>,
) -> Option<DisconnectReason> {
    let hz = 60u32;
    let mut inputs = tokio::time::interval(Duration::from_secs_f64(1.0 / f64::from(hz)));
    inputs.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut policy = Policy::new(cfg.seed);
    let mut connected: Option<Instant> = None;
    let mut last_tick = 0u64;
    // Per car: since when, and for which server tick, the bot is behind.
    let mut behind: BTreeMap<u32, (Instant, u64)> = BTreeMap::new();
    let reason = loop {
        tokio::select! {
            () = client.changed() => client.poll(),
            _ = inputs.tick() => {
                if connected.is_some() && client.car().is_some() {
                    let input = if started.elapsed() < cfg.drive_for {
                        policy.next()
                    } else {
                        CarInput::BRAKE
                    };
                    client.send_input(input);
                }
            },
            changed = ctl.changed() => {
                if changed.is_err() || *ctl.borrow() == BotCtl::Finish {
                    break None;
                }
            },
        }
        if connected.is_none() && client.state() != LinkState::Connecting {
            connected = Some(Instant::now());
        }
        let mut ended = None;
        while let Some(ev) = client.poll_event() {
            match ev {
                GameEvent::Welcome {
                    client: id, car, ..
                } => {
                    report.client = Some(id);
                    debug!(bot = %cfg.name, client = id, ?car, "welcomed");
                }
                GameEvent::CarSpawned { .. } => {}
                GameEvent::DamageChanged {
                    car,
                    tick,
                    verified,
                    stale_ticks,
                    ..
                } => {
                    let hz = f64::from(client.replica().session().tick_hz().max(1));
                    let s = f64::from(stale_ticks) / hz;
                    report.max_staleness_s = report.max_staleness_s.max(s);
                    if tick > last_tick {
                        last_tick = tick;
                        report.ticks_seen += 1;
                    }
                    if let Some(&(since, wanted)) = behind.get(&car) {
                        if tick >= wanted {
                            behind.remove(&car);
                            let s = since.elapsed().as_secs_f64();
                            report.max_staleness_s = report.max_staleness_s.max(s);
                        }
                    }
                    if !verified {
                        warn!(bot = %cfg.name, car, tick, "digest check failed");
                    }
                }
                GameEvent::Behind { car, tick } => {
                    behind.entry(car).or_insert((Instant::now(), tick));
                }
                GameEvent::Disconnected { reason, error } => {
                    match error {
                        // Lost on the way: a drop, not an error of ours.
                        Some(e @ (GameError::Connection(_) | GameError::Write(_))) => {
                            report.closed = Some(e.to_string());
                        }
                        Some(e) => report.error = Some(e.to_string()),
                        None => {
                            if let Some(r) = reason {
                                report.closed = Some(format!("{r} (code {})", r.code()));
                            }
                        }
                    }
                    ended = Some(reason);
                }
            }
        }
        let newest = client
            .replica()
            .session()
            .cars()
            .values()
            .filter_map(|c| c.transform.map(|(t, _)| t))
            .max()
            .unwrap_or(0);
        if newest > last_tick {
            last_tick = newest;
            report.ticks_seen += 1;
        }
        for (since, _) in behind.values() {
            let s = since.elapsed().as_secs_f64();
            report.max_staleness_s = report.max_staleness_s.max(s);
        }
        if let Some(reason) = ended {
            break reason;
        }
    };
    if let Some(at) = connected {
        report.connected_s += at.elapsed().as_secs_f64();
    }
    reason
}
