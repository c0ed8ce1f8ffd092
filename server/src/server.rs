//! The server: endpoint, tick loop, clients, shutdown.
//!
//! One task owns the world and every client's [`ServerSession`]; the
//! transport tasks ([`crate::net`]) only move bytes to and from it. The tick
//! loop runs on a tokio interval with [`MissedTickBehavior::Burst`], so a
//! late tick is caught up and tick numbers stay exact.

use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use bytes::Bytes;
use quinn::{Connection, Endpoint};
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio::time::MissedTickBehavior;
use tracing::{debug, info, warn};

use crumple_shared::auth;
use crumple_shared::digest::Digest;
use crumple_shared::quant::QDisp;
use crumple_shared::session::{Channel, ServerEvent, ServerSession, SessionParams};
use crumple_shared::wire::DisconnectReason;
use crumple_shared::world::{CarId, CarInput, WorldError};

use crate::arena::{Arena, Driver};
use crate::config::ServerArgs;
use crate::limits::Limits;
use crate::net::{self, NetEvent, StreamWriter};
use crate::stopped::Stopped;
use crate::tls::{ServerIdentity, TlsError};

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// Certificate or QUIC configuration.
    #[error(transparent)]
    Tls(#[from] TlsError),
    /// The scene could not be built.
    #[error("scene: {0}")]
    World(#[from] WorldError),
    /// A `--car` file could not be loaded.
    #[error("car: {0}")]
    Car(#[from] crate::cars::CarError),
    /// The UDP socket could not be bound.
    #[error("binding {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// What went wrong.
        source: std::io::Error,
    },
}

/// One car of the server's reference state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RefCar {
    /// Digest of its quantised damage state.
    pub digest: Digest,
    /// Its quantised damage state.
    pub points: Vec<QDisp>,
}

/// The server's authoritative damage state after a tick (for tests and tools).
#[derive(Clone, Debug, Default)]
pub struct Reference {
    /// The tick.
    pub tick: u64,
    /// Every car, in id order.
    pub cars: Arc<Vec<RefCar>>,
    /// The last tick at which any car's quantised damage changed.
    pub last_change_tick: u64,
    /// Clients connected.
    pub clients: u32,
    /// Every connection closed for a reason so far: `(connection id, reason)`.
    pub closes: Arc<Vec<(u32, DisconnectReason)>>,
}

/// Longest time the tick loop goes without replicating while it catches up.
const MAX_SKIP: Duration = Duration::from_millis(100);

/// Per-phase cost of the tick loop since the last metrics line.
#[derive(Clone, Copy, Debug, Default)]
pub struct TickMetrics {
    /// Ticks run.
    pub ticks: u64,
    /// Nanoseconds spent per phase (see [`Phase`]).
    pub phase_ns: [u64; PHASES],
    /// Slowest whole tick, ns.
    pub max_tick_ns: u64,
}

/// Number of tick phases.
pub const PHASES: usize = 7;
/// Tick phase names, in order (see [`ServerState::tick`]).
pub const PHASE_NAMES: [&str; PHASES] = [
    "network",
    "sessions",
    "ai",
    "world",
    "replicate",
    "transmit",
    "close",
];

/// What a finished server did.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// Ticks run.
    pub ticks: u64,
    /// Connections that said hello.
    pub clients_seen: u64,
    /// The final state (what the server prints when it stops).
    pub stopped: Stopped,
}

/// A running server.
#[derive(Debug)]
pub struct ServerHandle {
    /// The bound address (the real port when bound to port 0).
    pub local_addr: SocketAddr,
    /// Hex SHA-256 of the certificate clients pin.
    pub cert_sha256: String,
    reference: watch::Receiver<Reference>,
    stop: watch::Sender<bool>,
    task: JoinHandle<Summary>,
}

impl ServerHandle {
    /// The newest reference state.
    pub fn reference(&self) -> Reference {
        self.reference.borrow().clone()
    }

    /// A receiver of reference states (one per tick).
    pub fn watch_reference(&self) -> watch::Receiver<Reference> {
        self.reference.clone()
    }

    /// Asks the server to shut down gracefully.
    pub fn stop(&self) {
        let _ = self.stop.send(true);
    }

    /// Whether the tick loop has ended.
    pub fn is_finished(&self) -> bool {
        self.task.is_finished()
    }

    /// Stops the server and waits for it.
    pub async fn shutdown(self) -> Summary {
        self.stop();
        self.task.await.unwrap_or_default()
    }

    /// Waits for the server to end by itself (`--max-ticks`) or by [`Self::stop`].
    pub async fn wait(self) -> Summary {
        self.task.await.unwrap_or_default()
    }
}

/// Builds the scene, binds the endpoint and starts the tick loop.
pub async fn start(args: ServerArgs) -> Result<ServerHandle, ServerError> {
    start_with_limits(args, Limits::default()).await
}

/// [`start`] with explicit per-connection limits.
pub async fn start_with_limits(
    args: ServerArgs,
    limits: Limits,
) -> Result<ServerHandle, ServerError> {
    let identity = match (&args.cert, &args.key) {
        (Some(c), Some(k)) => ServerIdentity::load(c, k)?,
        _ => ServerIdentity::generate()?,
    };
    if let Some(dir) = &args.cert_out {
        identity.write_to(dir)?;
    }
    let endpoint = Endpoint::server(identity.server_config()?, args.bind).map_err(|source| {
        ServerError::Bind {
            addr: args.bind,
            source,
        }
    })?;
    let local_addr = endpoint.local_addr().map_err(|source| ServerError::Bind {
        addr: args.bind,
        source,
    })?;
    let models = crate::cars::load_models(&args.car_files, args.control_points)?;
    let arena = Arena::build_with(args.cars, args.tick_hz, &models)?;
    let drivers = (0..args.cars)
        .map(|i| Driver::new(args.seed, i, &arena.targets))
        .collect();
    let (events_tx, events) = mpsc::channel(4096);
    tokio::spawn(net::accept_loop(
        endpoint.clone(),
        events_tx,
        limits,
        args.max_clients,
    ));
    let (ref_tx, reference) = watch::channel(Reference::default());
    let (stop, stop_rx) = watch::channel(false);
    let state = ServerState {
        params: SessionParams {
            tick_hz: args.tick_hz.min(u32::from(u16::MAX)) as u16,
            budget_bytes_per_s: args.budget_kbit.saturating_mul(1000) / 8,
            ack_timeout_ticks: (args.ack_timeout_s.clamp(0.5, 3600.0) * f64::from(args.tick_hz))
                as u64,
            ..SessionParams::default()
        },
        secret: args.token_secret.clone().map(String::into_bytes),
        arena,
        drivers,
        clients: BTreeMap::new(),
        driven: BTreeMap::new(),
        events,
        metrics: TickMetrics::default(),
        reference: ref_tx,
        last_change_tick: 0,
        ref_cars: Arc::new(Vec::new()),
        closes: Vec::new(),
        summary: Summary::default(),
        epoch: Instant::now(),
    };
    let task = tokio::spawn(state.run(args, endpoint, stop_rx));
    Ok(ServerHandle {
        local_addr,
        cert_sha256: identity.fingerprint,
        reference,
        stop,
        task,
    })
}

/// A connected client.
struct Client {
    session: ServerSession,
    conn: Connection,
    writer: StreamWriter,
}

/// Everything the tick loop owns.
struct ServerState {
    params: SessionParams,
    secret: Option<Vec<u8>>,
    arena: Arena,
    drivers: Vec<Driver>,
    clients: BTreeMap<u32, Client>,
    /// Cars driven by clients, and their newest input.
    driven: BTreeMap<CarId, (u32, CarInput)>,
    events: mpsc::Receiver<NetEvent>,
    metrics: TickMetrics,
    reference: watch::Sender<Reference>,
    last_change_tick: u64,
    ref_cars: Arc<Vec<RefCar>>,
    closes: Vec<(u32, DisconnectReason)>,
    summary: Summary,
    /// The clock sessions are given (milliseconds since this instant).
    epoch: Instant,
}

impl ServerState {
    async fn run(
        mut self,
        args: ServerArgs,
        endpoint: Endpoint,
        mut stop: watch::Receiver<bool>,
    ) -> Summary {
        let period = Duration::from_secs_f64(1.0 / f64::from(args.tick_hz.max(1)));
        let mut interval = tokio::time::interval(period);
        interval.set_missed_tick_behavior(MissedTickBehavior::Burst);
        let metrics_every = u64::from(args.metrics_every_s.max(1)) * u64::from(args.tick_hz);
        self.publish();
        info!(cars = args.cars, tick_hz = args.tick_hz, "ticking");
        let mut last_replicated = tokio::time::Instant::now();
        loop {
            let due = tokio::select! {
                due = interval.tick() => due,
                _ = stop.changed() => break,
            };
            let t_s = self.arena.world.tick() as f64 / f64::from(args.tick_hz);
            let ai_on = (args.ai_seconds <= 0.0 || t_s < args.ai_seconds)
                && args.ai_duty.is_none_or(|d| d.drives_at(t_s));
            // Catching up after a stall (the next tick is already due): step
            // the world but replicate only the newest tick, not the backlog
            // (and at least every `MAX_SKIP`, should the server stay behind).
            let now = tokio::time::Instant::now();
            let replicate = now < due + period || now >= last_replicated + MAX_SKIP;
            if replicate {
                last_replicated = now;
            }
            self.tick(args.tick_hz, ai_on, replicate);
            if self.metrics.ticks >= metrics_every {
                self.log_metrics();
            }
            if args.max_ticks > 0 && self.arena.world.tick() >= args.max_ticks {
                break;
            }
        }
        self.summary.stopped = Stopped::of(&self.arena.world, &self.params);
        self.shutdown(&endpoint).await;
        self.summary.ticks = self.arena.world.tick();
        self.summary.clone()
    }

    /// One server tick.
    ///
    /// Phases, in order (each timed into [`TickMetrics::phase_ns`]):
    /// 1. network: drain transport events: new connections get a session,
    ///    stream bytes and datagrams go to their session, closed connections
    ///    are dropped and their car returns to the AI;
    /// 2. sessions: handle session events: a hello's token is checked and the
    ///    client accepted (with a free car) or rejected; inputs are stored
    ///    for the client's own car;
    /// 3. ai: the built-in AI drives every car no client drives;
    /// 4. world: one fixed `World::step`;
    /// 5. replicate: every session queues this tick's transforms and damage;
    /// 6. transmit: every session's transmits go out (datagrams through
    ///    quinn, newest wins; stream bytes through the bounded writer);
    /// 7. close: sessions that closed are flushed and their connections
    ///    closed with the reason code; the reference state is published.
    fn tick(&mut self, tick_hz: u32, ai_on: bool, replicate: bool) {
        let t0 = Instant::now();
        let mut mark = t0;
        let mut lap = |m: &mut TickMetrics, i: usize| {
            let now = Instant::now();
            m.phase_ns[i] += (now - mark).as_nanos() as u64;
            mark = now;
        };
        // 1. network
        while let Ok(ev) = self.events.try_recv() {
            self.on_net_event(ev);
        }
        lap(&mut self.metrics, 0);
        // 2. sessions
        self.handle_session_events();
        lap(&mut self.metrics, 1);
        // 3. ai
        let mut inputs = Vec::with_capacity(self.arena.cars.len());
        for (i, &car) in self.arena.cars.iter().enumerate() {
            if let Some(&(_, input)) = self.driven.get(&car) {
                inputs.push((car, input));
            } else if !ai_on {
                inputs.push((
                    car,
                    CarInput {
                        throttle: 0.0,
                        brake: 1.0,
                        steer: 0.0,
                    },
                ));
            } else if let (Ok(snap), Some(d)) =
                (self.arena.world.snapshot(car), self.drivers.get_mut(i))
            {
                inputs.push((car, d.input(&snap, &self.arena.targets, tick_hz)));
            }
        }
        lap(&mut self.metrics, 2);
        // 4. world
        let stats = self.arena.world.step(&inputs);
        lap(&mut self.metrics, 3);
        // 5. replicate (skipped while catching up after a stall)
        if replicate {
            for c in self.clients.values_mut() {
                c.session.on_tick(&self.arena.world);
            }
        }
        lap(&mut self.metrics, 4);
        // 6. transmit
        if replicate {
            for c in self.clients.values_mut() {
                transmit(c);
            }
        }
        lap(&mut self.metrics, 5);
        // 7. close
        self.close_finished();
        if stats.changed_points > 0 || self.ref_cars.len() != self.arena.cars.len() {
            self.last_change_tick = self.arena.world.tick();
            self.ref_cars = Arc::new(self.reference_cars());
        }
        self.publish();
        lap(&mut self.metrics, 6);
        self.metrics.ticks += 1;
        self.metrics.max_tick_ns = self.metrics.max_tick_ns.max(t0.elapsed().as_nanos() as u64);
    }

    fn on_net_event(&mut self, ev: NetEvent) {
        match ev {
            NetEvent::Opened { id, conn, writer } => {
                let session = ServerSession::new(id, self.params);
                self.clients.insert(
                    id,
                    Client {
                        session,
                        conn,
                        writer,
                    },
                );
            }
            NetEvent::Stream { id, bytes } => self.feed(id, &bytes, Channel::Stream),
            NetEvent::Datagram { id, bytes } => self.feed(id, &bytes, Channel::Datagram),
            NetEvent::Closed { id, reason, detail } => {
                if let Some(r) = reason {
                    self.record_close(id, r);
                }
                if let Some(c) = self.clients.remove(&id) {
                    info!(conn = id, car = ?c.session.car(), %detail, "disconnected");
                    self.release(id);
                }
            }
        }
    }

    fn feed(&mut self, id: u32, bytes: &Bytes, channel: Channel) {
        let now_ms = self.epoch.elapsed().as_millis() as u64;
        let Some(c) = self.clients.get_mut(&id) else {
            return;
        };
        let r = match channel {
            Channel::Stream => c.session.handle_stream(bytes),
            Channel::Datagram => c.session.handle_datagram(now_ms, bytes),
        };
        if let Err(e) = r {
            if c.session.close_reason() != Some(DisconnectReason::ClientLeft) {
                warn!(conn = id, code = e.reason().code(), error = %e, "closing connection: protocol violation");
            }
        }
    }

    fn handle_session_events(&mut self) {
        let now_unix = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let ids: Vec<u32> = self.clients.keys().copied().collect();
        for id in ids {
            loop {
                let free = self.free_car();
                let Some(c) = self.clients.get_mut(&id) else {
                    break;
                };
                let Some(ev) = c.session.poll_event() else {
                    break;
                };
                match ev {
                    ServerEvent::Hello { token } => {
                        if let Some(secret) = &self.secret {
                            if let Err(e) = auth::verify(secret, &token, now_unix) {
                                warn!(conn = id, code = DisconnectReason::BadToken.code(), error = %e, "rejecting client: bad token");
                                c.session.reject(DisconnectReason::BadToken);
                                continue;
                            }
                        }
                        let car = free;
                        if let Some(car) = car {
                            self.driven.insert(car, (id, CarInput::default()));
                        }
                        c.session.accept(car, &self.arena.world);
                        self.summary.clients_seen += 1;
                        info!(conn = id, car = ?car.map(|c| c.0), "client accepted");
                    }
                    ServerEvent::Input { car, input } => match self.driven.get_mut(&car) {
                        Some((owner, slot)) if *owner == id => *slot = input,
                        _ => {
                            warn!(
                                conn = id,
                                car = car.0,
                                code = DisconnectReason::NotYourCar.code(),
                                "closing connection: input for a car it does not own"
                            );
                            c.session.close(DisconnectReason::NotYourCar);
                        }
                    },
                }
            }
        }
    }

    /// The lowest car no client drives.
    fn free_car(&self) -> Option<CarId> {
        let taken: BTreeSet<CarId> = self.driven.keys().copied().collect();
        self.arena.cars.iter().copied().find(|c| !taken.contains(c))
    }

    /// Returns the cars of client `id` to the AI.
    fn release(&mut self, id: u32) {
        self.driven.retain(|_, (owner, _)| *owner != id);
    }

    fn close_finished(&mut self) {
        let done: Vec<u32> = self
            .clients
            .iter()
            .filter(|(_, c)| c.session.close_reason().is_some())
            .map(|(id, _)| *id)
            .collect();
        for id in done {
            if let Some(mut c) = self.clients.remove(&id) {
                transmit(&mut c);
                if let Some(reason) = c.session.close_reason() {
                    if reason != DisconnectReason::ClientLeft {
                        self.record_close(id, reason);
                    }
                    debug!(conn = id, code = reason.code(), %reason, "closing");
                    c.writer.close_after_flush(&c.conn, reason);
                }
                self.release(id);
            }
        }
    }

    /// Records that connection `id` was closed for `reason` (once per connection).
    fn record_close(&mut self, id: u32, reason: DisconnectReason) {
        if !self.closes.iter().any(|(c, _)| *c == id) {
            self.closes.push((id, reason));
        }
    }

    fn reference_cars(&self) -> Vec<RefCar> {
        self.arena
            .cars
            .iter()
            .filter_map(|&c| self.arena.world.damage(c).ok())
            .map(|d| RefCar {
                digest: d.digest(),
                points: d.points().to_vec(),
            })
            .collect()
    }

    fn publish(&mut self) {
        let r = Reference {
            tick: self.arena.world.tick(),
            cars: self.ref_cars.clone(),
            last_change_tick: self.last_change_tick,
            clients: self.clients.len() as u32,
            closes: Arc::new(self.closes.clone()),
        };
        self.reference.send_replace(r);
    }

    fn log_metrics(&mut self) {
        let m = std::mem::take(&mut self.metrics);
        let per_tick_us = |ns: u64| ns as f64 / m.ticks.max(1) as f64 / 1000.0;
        let phases: Vec<String> = PHASE_NAMES
            .iter()
            .zip(m.phase_ns)
            .map(|(n, ns)| format!("{n}={:.1}", per_tick_us(ns)))
            .collect();
        let total: u64 = m.phase_ns.iter().sum();
        info!(
            tick = self.arena.world.tick(),
            clients = self.clients.len(),
            mean_tick_us = format!("{:.1}", per_tick_us(total)),
            max_tick_us = m.max_tick_ns / 1000,
            phases_us = phases.join(" "),
            "tick metrics"
        );
    }

    async fn shutdown(&mut self, endpoint: &Endpoint) {
        info!(clients = self.clients.len(), "shutting down");
        for c in self.clients.values_mut() {
            c.session.close(DisconnectReason::Shutdown);
        }
        self.close_finished();
        // Give the writers a moment to deliver the disconnect messages.
        let deadline = Instant::now() + Duration::from_millis(600);
        while Instant::now() < deadline && endpoint.open_connections() > 0 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let reason = DisconnectReason::Shutdown;
        endpoint.close(quinn::VarInt::from_u32(reason.code()), b"shutdown");
        let _ = tokio::time::timeout(Duration::from_secs(1), endpoint.wait_idle()).await;
        self.publish();
    }
}

/// Sends everything a client's session has queued.
fn transmit(c: &mut Client) {
    let max_datagram = c.conn.max_datagram_size().unwrap_or(0);
    while let Some(t) = c.session.poll_transmit(max_datagram) {
        match t.channel {
            Channel::Datagram => {
                // quinn drops the oldest queued datagrams when its buffer is
                // full: newest wins. A lost connection shows up as Closed.
                let _ = c.conn.send_datagram(Bytes::from(t.bytes));
            }
            Channel::Stream => {
                if let Err(e) = c.writer.send(t.bytes) {
                    warn!(conn = c.session.client(), error = %e, "closing connection: client reads too slowly");
                    c.session.close(DisconnectReason::Timeout);
                    return;
                }
            }
        }
    }
}
