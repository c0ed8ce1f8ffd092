//! The embeddable client for a game loop: connect to a server, send the
//! driver's input each frame, poll events, read every car's deformed mesh
//! and an interpolated transform to render it at.
//!
//! ```no_run
//! use std::time::Duration;
//! use crumple_client::game::{GameClient, GameConfig, GameEvent};
//! use crumple_client::Pin;
//! use crumple_shared::world::CarInput;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let pin = Pin::from_hex("0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef")?;
//! let mut client = GameClient::connect(GameConfig::driver("127.0.0.1:4433".parse()?, pin))?;
//! loop {
//!     client.send_input(CarInput { throttle: 0.5, brake: 0.0, steer: 0.0 });
//!     while let Some(ev) = client.poll_event() {
//!         match ev {
//!             GameEvent::DamageChanged { car, changed, .. } => {
//!                 // Upload `changed` ranges of client.mesh(car) to the GPU.
//!                 let mesh = client.mesh(car).expect("spawned");
//!                 for r in &changed {
//!                     let _dirty = &mesh.positions[r.start as usize..r.end as usize];
//!                 }
//!             }
//!             GameEvent::Disconnected { reason, error } => {
//!                 eprintln!("disconnected: {reason:?} {error:?}");
//!                 return Ok(());
//!             }
//!             _ => {}
//!         }
//!     }
//!     for car in client.cars().collect::<Vec<_>>() {
//!         if let Some(pose) = client.pose(car) {
//!             let _model_matrix = glam::Mat4::from_rotation_translation(pose.rotation, pose.position);
//!         }
//!     }
//!     std::thread::sleep(Duration::from_millis(16)); // the game's frame
//! }
//! # }
//! ```
//!
//! How it is built, and why: the protocol state, the meshes and the
//! transform buffers live on the game's side in a sans-IO [`Replica`]
//! (the same one the headless bot drives), and a network task owns only
//! the QUIC connection and moves bytes over channels. [`GameClient::connect`]
//! starts that task on a background thread with its own single-threaded
//! tokio runtime, so a game that has no async runtime never blocks and
//! never sees one: every call returns at once, the handshake happens while
//! the game renders, and its result arrives as an event. A program that
//! already runs tokio uses [`GameClient::connect_on`] instead (same API,
//! the task on its runtime) and may `await` [`GameClient::changed`] rather
//! than poll each frame. Mesh updates happen on the game's thread when it
//! polls (the game needs them there to upload; only the vertices a change
//! influences are recomputed). Acknowledgements go out when the game
//! polls, so a game should poll at least a few times a second; a game that
//! stops for longer than the server's ack timeout (10 s) is dropped.
//!
//! What it does: one connection, driver or spectator ([`GameConfig::role`]),
//! pinned certificate ([`Pin`]), handshake retried with backoff, events
//! for welcome, spawns, damage (with the changed vertex ranges) and the
//! end with its [`DisconnectReason`], every car's positions, normals and
//! triangles, snapshot interpolation ([`interp`]).
//! What it does not do: no reconnect (a game decides; connect again, a new
//! session gets a keyframe), no simulation or prediction (the server is
//! authoritative: the own car too is shown as the server sends it, a few
//! ticks late), no rendering.

pub mod interp;
mod link;
mod replica;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use quinn::ConnectionStats;
use tokio::sync::mpsc;

use crumple_shared::session::SessionError;
use crumple_shared::wire::{DisconnectReason, Role};
use crumple_shared::world::CarInput;

pub use interp::{Clock, InterpParams, Pose, PoseKind, TransformBuffer};
pub use replica::{CarMesh, GameEvent, Replica};

use crate::bot::ClientError;
use crate::mirror::{MeshMirror, MirrorError};
use crate::tls::Pin;
use link::{Shared, ToGame, ToNet};

/// Why a game client could not connect, or why its session ended.
#[derive(Clone, Debug, thiserror::Error)]
pub enum GameError {
    /// Connecting failed: the TLS setup, the local socket, the handshake
    /// (wrong pin, nothing listening, refused) or its time limit.
    #[error("connect: {0}")]
    Connect(Arc<ClientError>),
    /// The connection was lost or closed by the transport.
    #[error("connection: {0}")]
    Connection(#[from] quinn::ConnectionError),
    /// Writing the stream failed.
    #[error("stream write: {0}")]
    Write(#[from] quinn::WriteError),
    /// The server broke the protocol (we close with its reason).
    #[error("protocol: {0}")]
    Session(#[from] SessionError),
    /// A car's mesh could not be built (an asset we lack, a mismatch).
    #[error("mesh: {0}")]
    Mirror(Arc<MirrorError>),
    /// The background thread or its runtime could not be started.
    #[error("runtime: {0}")]
    Runtime(Arc<std::io::Error>),
    /// The network task is gone without saying why.
    #[error("the network task ended")]
    LinkGone,
}

impl From<ClientError> for GameError {
    fn from(e: ClientError) -> Self {
        Self::Connect(Arc::new(e))
    }
}

impl GameError {
    /// The reason to close the connection with, if the error is one of the
    /// protocol's (a server that broke it), or the server's close code.
    pub fn close_reason(&self) -> Option<DisconnectReason> {
        match self {
            Self::Session(e) => Some(e.reason()),
            Self::Connection(quinn::ConnectionError::ApplicationClosed(a)) => {
                DisconnectReason::from_code(a.error_code.into_inner())
            }
            _ => None,
        }
    }
}

/// How to connect.
#[derive(Clone, Debug)]
pub struct GameConfig {
    /// The server's address.
    pub server: SocketAddr,
    /// The server certificate's SHA-256 ([`Pin::from_hex`] of the
    /// `cert_sha256` the server prints).
    pub pin: Pin,
    /// Access token (empty: the server needs none).
    pub token: String,
    /// Driver (a car if one is free) or spectator (never a car).
    pub role: Role,
    /// Keep vertex normals up to date (costs about 5x the positions alone).
    pub normals: bool,
    /// A folder of car assets to load meshes from instead of receiving
    /// them (each checked against the server's digest).
    pub assets: Option<PathBuf>,
    /// Interpolation tunables.
    pub interp: InterpParams,
}

impl GameConfig {
    /// A driver, no token, with normals, default interpolation.
    pub fn driver(server: SocketAddr, pin: Pin) -> Self {
        Self {
            server,
            pin,
            token: String::new(),
            role: Role::Driver,
            normals: true,
            assets: None,
            interp: InterpParams::default(),
        }
    }

    /// A spectator, no token, with normals, default interpolation.
    pub fn spectator(server: SocketAddr, pin: Pin) -> Self {
        Self {
            role: Role::Spectator,
            ..Self::driver(server, pin)
        }
    }

    /// The same with `token`.
    pub fn with_token(mut self, token: impl Into<String>) -> Self {
        self.token = token.into();
        self
    }
}

/// Where the connection is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkState {
    /// The handshake is under way.
    Connecting,
    /// Connected (the welcome may still be on its way).
    Connected,
    /// Ended ([`GameEvent::Disconnected`] was queued).
    Ended,
}

/// A non-blocking client for a game loop (see the module docs).
#[derive(Debug)]
pub struct GameClient {
    replica: Replica,
    to_net: mpsc::UnboundedSender<ToNet>,
    from_net: mpsc::Receiver<ToGame>,
    shared: Arc<Shared>,
    epoch: Instant,
    state: LinkState,
    handshake_retries: u32,
    stats: Option<Box<ConnectionStats>>,
}

impl GameClient {
    /// Starts connecting on a background thread with its own runtime and
    /// returns at once; fails only if that thread cannot start.
    pub fn connect(cfg: GameConfig) -> Result<Self, GameError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| GameError::Runtime(Arc::new(e)))?;
        let (client, task) = Self::parts(cfg);
        std::thread::Builder::new()
            .name("crumple-net".into())
            .spawn(move || runtime.block_on(task))
            .map_err(|e| GameError::Runtime(Arc::new(e)))?;
        Ok(client)
    }

    /// Starts connecting on `runtime` (for programs that run tokio already).
    pub fn connect_on(runtime: &tokio::runtime::Handle, cfg: GameConfig) -> Self {
        let (client, task) = Self::parts(cfg);
        runtime.spawn(task);
        client
    }

    fn parts(cfg: GameConfig) -> (Self, impl std::future::Future<Output = ()> + Send) {
        let (to_net, net_rx) = mpsc::unbounded_channel();
        let (net_tx, from_net) = mpsc::channel(link::TO_GAME_CAPACITY);
        let shared = Arc::new(Shared::default());
        let mirror = MeshMirror::new(cfg.normals).with_assets(cfg.assets.clone());
        let task = link::run(cfg.server, cfg.pin, net_rx, net_tx, shared.clone());
        let client = Self {
            replica: Replica::new(cfg.token, cfg.role, mirror, cfg.interp),
            to_net,
            from_net,
            shared,
            epoch: Instant::now(),
            state: LinkState::Connecting,
            handshake_retries: 0,
            stats: None,
        };
        (client, task)
    }

    /// The local time the client measures in (since it was created).
    pub fn now(&self) -> Duration {
        self.epoch.elapsed()
    }

    /// Takes in what the network received and sends what is due; never
    /// blocks. [`Self::poll_event`] and [`Self::send_input`] call it.
    pub fn poll(&mut self) {
        while let Ok(item) = self.from_net.try_recv() {
            match item {
                ToGame::Connected { retries } => {
                    self.state = LinkState::Connected;
                    self.handshake_retries = retries;
                }
                ToGame::Stream(bytes) => {
                    if let Err(e) = self.replica.handle_stream(&bytes) {
                        self.close_for(&e);
                    }
                }
                ToGame::Datagram(bytes, at) => {
                    let at = at.saturating_duration_since(self.epoch);
                    if let Err(e) = self.replica.handle_datagram(at, &bytes) {
                        self.close_for(&e);
                    }
                }
                ToGame::Ended {
                    reason,
                    error,
                    stats,
                } => {
                    self.state = LinkState::Ended;
                    self.stats = stats;
                    self.replica.end(reason, error);
                }
            }
        }
        if self.state == LinkState::Connecting && self.from_net.is_closed() {
            self.state = LinkState::Ended;
            self.replica.end(None, Some(GameError::LinkGone));
        }
        self.flush();
    }

    fn close_for(&mut self, e: &GameError) {
        let reason = e.close_reason().unwrap_or(DisconnectReason::Malformed);
        let _ = self.to_net.send(ToNet::Close(reason));
    }

    fn flush(&mut self) {
        let max = self.shared.max_datagram.load(Ordering::Relaxed);
        while let Some(t) = self.replica.poll_transmit(max) {
            if self.to_net.send(ToNet::Send(t)).is_err() {
                break;
            }
        }
    }

    /// The next event (polls the network first when none is queued).
    pub fn poll_event(&mut self) -> Option<GameEvent> {
        if let Some(ev) = self.replica.poll_event() {
            return Some(ev);
        }
        self.poll();
        self.replica.poll_event()
    }

    /// This frame's input for our car, sent at once (ignored until we
    /// drive one, and always for a spectator).
    pub fn send_input(&mut self, input: CarInput) {
        self.replica.set_input(input);
        self.poll();
    }

    /// Waits until the network has something new (for async callers; a
    /// game loop polls instead).
    pub async fn changed(&self) {
        self.shared.notify.notified().await;
    }

    /// Says goodbye and closes the connection; a
    /// [`GameEvent::Disconnected`] follows.
    pub fn leave(&mut self) {
        if self.state == LinkState::Ended {
            return;
        }
        self.replica.leave();
        self.flush();
        let _ = self.to_net.send(ToNet::Close(DisconnectReason::ClientLeft));
    }

    /// Where the connection is.
    pub fn state(&self) -> LinkState {
        self.state
    }

    /// Handshakes that failed before the one that succeeded.
    pub fn handshake_retries(&self) -> u32 {
        self.handshake_retries
    }

    /// The transport's counters at the end (once ended).
    pub fn connection_stats(&self) -> Option<&ConnectionStats> {
        self.stats.as_deref()
    }

    /// The sans-IO state: session (damage states, digests, byte counts)
    /// and meshes.
    pub fn replica(&self) -> &Replica {
        &self.replica
    }

    /// The car we drive, once welcomed.
    pub fn car(&self) -> Option<u32> {
        self.replica.car()
    }

    /// Every car's id, ascending.
    pub fn cars(&self) -> impl Iterator<Item = u32> + '_ {
        self.replica.cars()
    }

    /// `car`'s mesh: deformed positions, normals and triangles.
    pub fn mesh(&self, car: u32) -> Option<CarMesh<'_>> {
        self.replica.mesh(car)
    }

    /// The server tick rendered now.
    pub fn render_tick(&self) -> Option<f64> {
        self.replica.render_tick(self.now())
    }

    /// `car`'s interpolated pose to render now.
    pub fn pose(&self, car: u32) -> Option<Pose> {
        self.replica.pose(car, self.now())
    }

    /// `car`'s pose at server tick `tick`.
    pub fn pose_at(&self, car: u32, tick: f64) -> Option<Pose> {
        self.replica.pose_at(car, tick)
    }
}

impl Drop for GameClient {
    fn drop(&mut self) {
        if self.state != LinkState::Ended {
            let _ = self.to_net.send(ToNet::Close(DisconnectReason::ClientLeft));
        }
    }
}
