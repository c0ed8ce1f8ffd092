//! The server: endpoint, tick loop, clients, shutdown.
//!
//! One task owns the world and every client's [`ServerSession`]; the
//! transport tasks ([`crate::net`]) only move bytes to and from it. The tick
//! loop runs on a tokio interval with [`MissedTickBehavior::Burst`], so a
//! late tick is caught up and tick numbers stay exact.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use bytes::Bytes;
use quinn::{Connection, Endpoint};
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio::time::MissedTickBehavior;
use tracing::{debug, info, warn};

use crumple_shared::auth::Keyring;
use crumple_shared::digest::Digest;
use crumple_shared::quant::QDisp;
use crumple_shared::session::{
    Channel, ServerEvent, ServerSession, SessionError, SessionParams, SharedDeltas,
};
use crumple_shared::wire::{DisconnectReason, Role};
use crumple_shared::world::{CarId, CarInput, WorldError};

use crate::admission::{Admission, AdmissionLimits, AdmissionSizes, SlotError};
use crate::agones::{Agones, AgonesSdk};
use crate::arena::{Arena, Driver};
use crate::config::{ConfigError, DuplicatePolicy, ServerArgs};
use crate::limits::Limits;
use crate::metrics::{ClientMetric, Published, Telemetry};
use crate::net::{self, NetEvent, StreamWriter};
use crate::ratelog::{LoggedReasons, RateLog};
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
    /// The configuration is inconsistent or a secret could not be read.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A non-loopback address without a token secret, and no `--open`.
    #[error(
        "refusing to serve {0} without a token secret: set CRUMPLE_TOKEN_SECRET or \
         --token-secret-file, or pass --open to run an open server"
    )]
    OpenOnPublicAddress(SocketAddr),
    /// The metrics listener could not be bound.
    #[error("binding the metrics endpoint {addr}: {source}")]
    MetricsBind {
        /// The address.
        addr: SocketAddr,
        /// What went wrong.
        source: std::io::Error,
    },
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
    /// Authenticated clients connected.
    pub clients: u32,
    /// Connections closed for a reason so far (not counting clients that
    /// left), by reason.
    pub closes: CloseCounts,
    /// The newest closes, `(connection id, reason)`, at most
    /// [`RECENT_CLOSES`], oldest first.
    pub recent_closes: Arc<VecDeque<(u32, DisconnectReason)>>,
    /// How large the per-connection bookkeeping is.
    pub bookkeeping: Bookkeeping,
}

/// How many recent closes [`Reference::recent_closes`] keeps.
pub const RECENT_CLOSES: usize = 64;

/// Connections closed, counted by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CloseCounts(pub [u64; DisconnectReason::ALL.len()]);

impl CloseCounts {
    /// Closes for `reason`.
    pub fn get(&self, reason: DisconnectReason) -> u64 {
        let i = reason.code().saturating_sub(1) as usize;
        self.0.get(i).copied().unwrap_or(0)
    }

    /// Closes in all.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }

    fn add(&mut self, reason: DisconnectReason) {
        let i = reason.code().saturating_sub(1) as usize;
        if let Some(n) = self.0.get_mut(i) {
            *n += 1;
        }
    }
}

/// Sizes of the server's per-connection state (each bounded by the
/// connections open, not by how many came and went).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Bookkeeping {
    /// Sessions the tick loop holds (pending and active).
    pub sessions: usize,
    /// Connections closed by the tick loop whose transport has not ended yet.
    pub closing: usize,
    /// Subjects with an active session.
    pub subjects: usize,
    /// Kinds of rate-limited log lines tracked.
    pub log_kinds: usize,
    /// Admission's bookkeeping and counts.
    pub admission: AdmissionSizes,
    /// Connections the endpoint holds (quinn's count).
    pub endpoint_connections: usize,
}

/// Longest time the tick loop goes without replicating while it catches up.
const MAX_SKIP: Duration = Duration::from_millis(100);

/// Per-phase cost of the tick loop since the last metrics line.
#[derive(Clone, Copy, Debug, Default)]
pub struct TickMetrics {
    /// Ticks run.
    pub ticks: u64,
    /// Nanoseconds spent per phase (named by [`PHASE_NAMES`]).
    pub phase_ns: [u64; PHASES],
    /// Slowest whole tick, ns.
    pub max_tick_ns: u64,
}

/// Number of tick phases.
pub const PHASES: usize = 7;
/// Tick phase names, in order (see `ServerState::tick`).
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
    /// Sessions accepted.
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
    /// The metrics endpoint's bound address (`--metrics-bind`).
    pub metrics_addr: Option<SocketAddr>,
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
    let keyring = args.keyring()?;
    if keyring.is_none() {
        if !args.bind.ip().is_loopback() && !args.open {
            return Err(ServerError::OpenOnPublicAddress(args.bind));
        }
        warn!(bind = %args.bind, "open server: no token secret, anyone may connect (anonymous identities, no session limit per player)");
    }
    let identity = match (&args.cert, &args.key, &args.cert_out) {
        (Some(c), Some(k), _) => ServerIdentity::load(c, k)?,
        (_, _, Some(dir)) => ServerIdentity::load_or_generate(dir)?,
        _ => ServerIdentity::generate()?,
    };
    let metrics_listener = match args.metrics_bind {
        Some(addr) => Some(
            tokio::net::TcpListener::bind(addr)
                .await
                .map_err(|source| ServerError::MetricsBind { addr, source })?,
        ),
        None => None,
    };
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
    let mut arena = Arena::build_with(args.cars, args.tick_hz, &models)?;
    arena.world.set_threads(args.world_threads());
    let drivers = (0..args.cars)
        .map(|i| Driver::new(args.seed, i, &arena.targets))
        .collect();
    let (events_tx, events) = mpsc::channel(4096);
    let admission = Arc::new(Admission::new(AdmissionLimits {
        max_active: args.max_clients,
        max_pending: args.max_handshakes,
        max_pending_per_addr: args.max_handshakes_per_addr,
    }));
    let limits = Limits {
        hello_deadline: Duration::from_millis(args.hello_deadline_ms),
        ..limits
    };
    tokio::spawn(net::accept_loop(
        endpoint.clone(),
        events_tx,
        limits,
        admission.clone(),
    ));
    let metrics_addr = metrics_listener.as_ref().and_then(|l| l.local_addr().ok());
    let published: Option<Published> = metrics_listener.map(|l| {
        let p = Published::default();
        tokio::spawn(crate::metrics::serve(l, p.clone()));
        p
    });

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
        keyring,
        duplicates: args.duplicate_subject,
        admission,
        subjects: BTreeMap::new(),
        closing: BTreeSet::new(),
        close_counts: CloseCounts::default(),
        recent_closes: Arc::new(VecDeque::new()),
        ratelog: RateLog::new(Duration::from_secs(10), 20),
        telemetry: Telemetry::default(),
        published,
        period_ns: (1e9 / f64::from(args.tick_hz.max(1))) as u64,
        endpoint: endpoint.clone(),
        bytes_closed: Default::default(),
        datagrams_dropped: 0,
        agones: args.agones.then(|| {
            Agones::start(
                AgonesSdk::new(SocketAddr::from(([127, 0, 0, 1], args.agones_sdk_port))),
                Duration::from_millis(args.agones_health_ms),
                Duration::from_secs(30),
            )
        }),
        arena,
        drivers,
        clients: BTreeMap::new(),
        deltas: SharedDeltas::new(),
        driven: BTreeMap::new(),
        events,
        metrics: TickMetrics::default(),
        reference: ref_tx,
        last_change_tick: 0,
        ref_cars: Arc::new(Vec::new()),
        summary: Summary::default(),
        epoch: Instant::now(),
    };
    let task = tokio::spawn(state.run(args, endpoint, stop_rx));
    Ok(ServerHandle {
        metrics_addr,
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
    remote: SocketAddr,
    /// Its hello must have been accepted by then.
    deadline: Instant,
    /// The token subject, once accepted.
    subject: Option<String>,
    /// Reasons already logged for this connection.
    logged: LoggedReasons,
    /// When its last datagram arrived (or it opened).
    last_datagram: Instant,
}

/// Everything the tick loop owns.
struct ServerState {
    params: SessionParams,
    /// Token secrets (`None`: an open server).
    keyring: Option<Keyring>,
    duplicates: DuplicatePolicy,
    admission: Arc<Admission>,
    /// The connection holding each subject's session.
    subjects: BTreeMap<String, u32>,
    /// Connections the tick loop closed whose `Closed` event has not come.
    closing: BTreeSet<u32>,
    close_counts: CloseCounts,
    recent_closes: Arc<VecDeque<(u32, DisconnectReason)>>,
    ratelog: RateLog,
    telemetry: Telemetry,
    /// Where the metrics endpoint reads from (`None`: no endpoint).
    published: Option<Published>,
    period_ns: u64,
    endpoint: Endpoint,
    /// Bytes sent to sessions that have ended.
    bytes_closed: crate::metrics::BytesByKind,
    /// Datagrams the transport refused.
    datagrams_dropped: u64,
    /// The Agones SDK task (`--agones`).
    agones: Option<Agones>,
    arena: Arena,
    drivers: Vec<Driver>,
    clients: BTreeMap<u32, Client>,
    /// This tick's damage deltas, shared by the clients with the same
    /// baseline.
    deltas: SharedDeltas,
    /// Cars driven by clients, and their newest input.
    driven: BTreeMap<CarId, (u32, CarInput)>,
    events: mpsc::Receiver<NetEvent>,
    metrics: TickMetrics,
    reference: watch::Sender<Reference>,
    last_change_tick: u64,
    ref_cars: Arc<Vec<RefCar>>,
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
        if let Some(a) = self.agones.take() {
            a.shutdown().await;
        }
        self.summary.ticks = self.arena.world.tick();
        self.summary.clone()
    }

    /// One server tick.
    ///
    /// Phases, in order (each timed into [`TickMetrics::phase_ns`]):
    /// 1. network: drain transport events: new connections get a session,
    ///    stream bytes and datagrams go to their session, closed connections
    ///    are dropped and their car returns to the AI;
    /// 2. sessions: handle session events: a hello's token is checked, the
    ///    client gets a slot and is accepted (with a free car) or rejected;
    ///    inputs are stored for the client's own car; connections without an
    ///    accepted hello past their deadline are closed;
    /// 3. ai: the built-in AI drives every car no client drives;
    /// 4. world: one fixed `World::step`;
    /// 5. replicate: every session queues this tick's transforms and damage;
    /// 6. transmit: every session's transmits go out (datagrams through
    ///    quinn, newest wins; stream bytes through the bounded writer);
    /// 7. close: sessions that closed are flushed and their connections
    ///    closed with the reason code; the reference state is published.
    fn tick(&mut self, tick_hz: u32, ai_on: bool, replicate: bool) {
        let t0 = Instant::now();
        let before = self.metrics.phase_ns;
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
        self.close_overdue(Instant::now());
        lap(&mut self.metrics, 1);
        // 3. ai
        let mut inputs = Vec::with_capacity(self.arena.cars.len());
        for (i, &car) in self.arena.cars.iter().enumerate() {
            if let Some(&(_, input)) = self.driven.get(&car) {
                inputs.push((car, input));
            } else if !ai_on {
                inputs.push((car, CarInput::BRAKE));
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
                c.session.on_tick(&self.arena.world, &mut self.deltas);
            }
        }
        lap(&mut self.metrics, 4);
        // 6. transmit
        if replicate {
            for c in self.clients.values_mut() {
                self.datagrams_dropped += transmit(c);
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
        let tick_ns = t0.elapsed().as_nanos() as u64;
        self.metrics.max_tick_ns = self.metrics.max_tick_ns.max(tick_ns);
        self.observe(tick_ns, &before);
    }

    /// Updates the telemetry after a tick and publishes it to the endpoint.
    fn observe(&mut self, tick_ns: u64, before: &[u64; PHASES]) {
        let Some(published) = self.published.clone() else {
            return;
        };
        let t = &mut self.telemetry;
        for (i, h) in t.tick_time.iter_mut().take(PHASES).enumerate() {
            h.observe_ns(self.metrics.phase_ns[i].saturating_sub(before[i]));
        }
        if let Some(h) = t.tick_time.get_mut(PHASES) {
            h.observe_ns(tick_ns);
        }
        if tick_ns > self.period_ns {
            t.overruns += 1;
        }
        t.tick = self.arena.world.tick();
        let (mut awake, mut asleep) = (0, 0);
        for &car in &self.arena.cars {
            match self.arena.world.is_asleep(car) {
                Ok(true) => asleep += 1,
                Ok(false) => awake += 1,
                Err(_) => {}
            }
        }
        t.cars_awake = awake;
        t.cars_asleep = asleep;
        t.closed = self.close_counts.0;
        t.accepted = self.summary.clients_seen;
        t.log_lines_suppressed = self.ratelog.suppressed_total();
        t.damage_deltas = self.deltas.stats();
        t.set_admission(&self.admission.sizes());
        let now = Instant::now();
        t.per_client.clear();
        let mut live = crate::metrics::BytesByKind::default();
        for (id, c) in &self.clients {
            let st = c.session.stats();
            live.damage += st.damage_bytes;
            live.transform += st.transform_bytes;
            live.keyframe += st.keyframe_bytes;
            live.other += st.other_bytes;
            if let Some(subject) = &c.subject {
                t.per_client.push(ClientMetric {
                    conn: *id,
                    subject: subject.clone(),
                    staleness_s: now.duration_since(c.last_datagram).as_secs_f64(),
                });
            }
        }
        t.clients = t.per_client.len() as u32;
        let done = self.bytes_closed;
        let mut shown = t.clone();
        shown.bytes_sent = crate::metrics::BytesByKind {
            damage: done.damage + live.damage,
            transform: done.transform + live.transform,
            keyframe: done.keyframe + live.keyframe,
            other: done.other + live.other,
        };
        shown.datagrams_dropped = self.datagrams_dropped;
        let mut p = published.lock().unwrap_or_else(|e| e.into_inner());
        *p = shown;
    }

    fn on_net_event(&mut self, ev: NetEvent) {
        match ev {
            NetEvent::Opened {
                id,
                conn,
                writer,
                remote,
                deadline,
            } => {
                let session = ServerSession::new(id, self.params);
                self.clients.insert(
                    id,
                    Client {
                        session,
                        conn,
                        writer,
                        remote,
                        deadline,
                        subject: None,
                        logged: LoggedReasons::default(),
                        last_datagram: Instant::now(),
                    },
                );
            }
            NetEvent::Stream { id, bytes } => self.feed(id, &bytes, Channel::Stream),
            NetEvent::Datagram { id, bytes } => self.feed(id, &bytes, Channel::Datagram),
            NetEvent::Closed { id, reason, detail } => {
                let closed_here = self.closing.remove(&id);
                if let (Some(r), false) = (reason, closed_here) {
                    self.record_close(id, r);
                }
                if let Some(c) = self.clients.remove(&id) {
                    match &c.subject {
                        Some(subject) => {
                            info!(conn = id, %subject, car = ?c.session.car(), %detail, "disconnected")
                        }
                        None => {
                            debug!(conn = id, remote = %c.remote, %detail, "disconnected before its hello was accepted")
                        }
                    }
                    self.forget(id, &c);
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
            Channel::Datagram => {
                c.last_datagram = Instant::now();
                c.session.handle_datagram(now_ms, bytes)
            }
        };
        match r {
            // What arrives after the close is not logged again.
            Ok(()) | Err(SessionError::Closed(_)) => {}
            Err(e) if e.reason() == DisconnectReason::ClientLeft => {}
            Err(e) => {
                if c.logged.first(e.reason()) {
                    if let Some(suppressed) = self.ratelog.allow("protocol", Instant::now()) {
                        warn!(conn = id, subject = c.subject.as_deref().unwrap_or("-"), code = e.reason().code(), error = %e, suppressed, "closing connection: protocol violation");
                    }
                }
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
            while let Some(ev) = self
                .clients
                .get_mut(&id)
                .and_then(|c| c.session.poll_event())
            {
                match ev {
                    ServerEvent::Hello { token, role } => self.on_hello(id, &token, role, now_unix),
                    ServerEvent::Input { car, input } => match self.driven.get_mut(&car) {
                        Some((owner, slot)) if *owner == id => *slot = input,
                        _ => {
                            let reason = DisconnectReason::NotYourCar;
                            if let Some(c) = self.clients.get_mut(&id) {
                                if c.logged.first(reason) {
                                    if let Some(suppressed) =
                                        self.ratelog.allow("not_your_car", Instant::now())
                                    {
                                        warn!(
                                            conn = id,
                                            subject = c.subject.as_deref().unwrap_or("-"),
                                            car = car.0,
                                            code = reason.code(),
                                            suppressed,
                                            "closing connection: input for a car it does not own"
                                        );
                                    }
                                }
                                c.session.close(reason);
                            }
                        }
                    },
                }
            }
        }
    }

    /// A hello: checks the token, settles a second session of the same
    /// subject, takes a slot and accepts the client (or rejects it). A
    /// driver gets the lowest free car (none if every car is driven); a
    /// spectator never gets one but holds a slot like any client.
    fn on_hello(&mut self, id: u32, token: &str, role: Role, now_unix: u64) {
        let now = Instant::now();
        let subject = match &self.keyring {
            Some(k) => match k.verify(token, now_unix) {
                Ok(claims) => claims.subject,
                Err(e) => {
                    let reason = DisconnectReason::BadToken;
                    if let Some(suppressed) = self.ratelog.allow("bad_token", now) {
                        let remote = self.clients.get(&id).map(|c| c.remote);
                        info!(conn = id, ?remote, code = reason.code(), error = %e, suppressed, "rejecting client: bad token");
                    }
                    self.reject(id, reason);
                    return;
                }
            },
            None => format!("anon-{id}"),
        };
        if let Some(&other) = self.subjects.get(&subject) {
            if other != id {
                match self.duplicates {
                    DuplicatePolicy::Refuse => {
                        if let Some(suppressed) = self.ratelog.allow("duplicate", now) {
                            info!(conn = id, %subject, holder = other, suppressed, "rejecting client: its identity already has a session");
                        }
                        self.reject(id, DisconnectReason::DuplicateIdentity);
                        return;
                    }
                    DuplicatePolicy::Replace => {
                        if let Some(suppressed) = self.ratelog.allow("duplicate", now) {
                            info!(conn = id, %subject, replaced = other, suppressed, "a new session replaces the old one of the same identity");
                        }
                        if let Some(old) = self.clients.get_mut(&other) {
                            old.session.close(DisconnectReason::DuplicateIdentity);
                        }
                        // Its car and its slot are the new session's now
                        // (its transport ends a little later).
                        self.release(other);
                        self.admission.release(other);
                        self.subjects.remove(&subject);
                    }
                    DuplicatePolicy::Allow => {}
                }
            }
        }
        match self.admission.authenticate(id) {
            Ok(()) => {}
            Err(SlotError::Full) => {
                if let Some(suppressed) = self.ratelog.allow("full", now) {
                    info!(conn = id, %subject, suppressed, "rejecting client: server full");
                }
                self.reject(id, DisconnectReason::ServerFull);
                return;
            }
            // The transport ended already; its Closed event follows.
            Err(SlotError::Gone(_)) => return,
        }
        let car = match role {
            Role::Driver => self.free_car(),
            Role::Spectator => None,
        };
        let Some(c) = self.clients.get_mut(&id) else {
            return;
        };
        if let Some(car) = car {
            self.driven.insert(car, (id, CarInput::default()));
        }
        c.session.accept(car, &self.arena.world);
        c.subject = Some(subject.clone());
        if self.duplicates != DuplicatePolicy::Allow || !self.subjects.contains_key(&subject) {
            self.subjects.insert(subject.clone(), id);
        }
        self.summary.clients_seen += 1;
        if let Some(a) = &self.agones {
            a.player_connect(&subject);
        }
        info!(conn = id, %subject, remote = %c.remote, ?role, car = ?car.map(|c| c.0), "client accepted");
    }

    fn reject(&mut self, id: u32, reason: DisconnectReason) {
        if let Some(c) = self.clients.get_mut(&id) {
            c.session.reject(reason);
        }
    }

    /// Closes every connection whose hello has not been accepted by its
    /// deadline (so connections that never finish a hello hold nothing for
    /// longer than `--hello-deadline-ms`).
    fn close_overdue(&mut self, now: Instant) {
        for c in self.clients.values_mut() {
            if !c.session.is_active() && c.session.close_reason().is_none() && now >= c.deadline {
                debug!(conn = c.session.client(), remote = %c.remote, "closing: no hello accepted before the deadline");
                c.session.close(DisconnectReason::Timeout);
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

    /// Drops what the tick loop holds for a removed client.
    fn forget(&mut self, id: u32, c: &Client) {
        self.release(id);
        if let Some(subject) = &c.subject {
            if self.subjects.get(subject) == Some(&id) {
                self.subjects.remove(subject);
            }
            if let Some(a) = &self.agones {
                a.player_disconnect(subject);
            }
        }
        let st = c.session.stats();
        self.bytes_closed.damage += st.damage_bytes;
        self.bytes_closed.transform += st.transform_bytes;
        self.bytes_closed.keyframe += st.keyframe_bytes;
        self.bytes_closed.other += st.other_bytes;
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
                self.datagrams_dropped += transmit(&mut c);
                if let Some(reason) = c.session.close_reason() {
                    if reason != DisconnectReason::ClientLeft {
                        self.record_close(id, reason);
                    }
                    debug!(conn = id, code = reason.code(), %reason, "closing");
                    c.writer.close_after_flush(&c.conn, reason);
                }
                self.closing.insert(id);
                self.forget(id, &c);
            }
        }
    }

    /// Counts that connection `id` was closed for `reason` (the callers
    /// make it once per connection).
    fn record_close(&mut self, id: u32, reason: DisconnectReason) {
        self.close_counts.add(reason);
        let recent = Arc::make_mut(&mut self.recent_closes);
        if recent.len() >= RECENT_CLOSES {
            recent.pop_front();
        }
        recent.push_back((id, reason));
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
            clients: self.admission.sizes().active,
            closes: self.close_counts,
            recent_closes: self.recent_closes.clone(),
            bookkeeping: Bookkeeping {
                sessions: self.clients.len(),
                closing: self.closing.len(),
                subjects: self.subjects.len(),
                log_kinds: self.ratelog.kinds(),
                admission: self.admission.sizes(),
                endpoint_connections: self.endpoint.open_connections(),
            },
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

/// Sends everything a client's session has queued; the datagrams the
/// transport refused.
fn transmit(c: &mut Client) -> u64 {
    let max_datagram = c.conn.max_datagram_size().unwrap_or(0);
    let mut dropped = 0;
    while let Some(t) = c.session.poll_transmit(max_datagram) {
        match t.channel {
            Channel::Datagram => {
                // quinn drops the oldest queued datagrams when its buffer is
                // full: newest wins. A lost connection shows up as Closed.
                if c.conn.send_datagram(Bytes::from(t.bytes)).is_err() {
                    dropped += 1;
                }
            }
            Channel::Stream => {
                if let Err(e) = c.writer.send(t.bytes) {
                    if c.logged.first(DisconnectReason::Timeout) {
                        warn!(conn = c.session.client(), subject = c.subject.as_deref().unwrap_or("-"), error = %e, "closing connection: client reads too slowly");
                    }
                    c.session.close(DisconnectReason::Timeout);
                    return dropped;
                }
            }
        }
    }
    dropped
}
