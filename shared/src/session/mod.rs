//! The replication protocol as sans-IO state machines (quinn-proto is the
//! model): [`ServerSession`] is the server's view of one client,
//! [`ClientSession`] the client's mirror of the server. They are fed bytes
//! and world ticks and hand back bytes to send; they own no socket and read
//! no clock, so tests run them over a simulated lossy link in virtual time.
//!
//! How damage converges exactly under loss: every damage datagram carries,
//! per car, *all* points that changed after the baseline tick the client last
//! acknowledged, coded against their values at the baseline (which the
//! client keeps), and the digest of the car's state at the datagram's tick.
//! A client holding the baseline decodes the absolute values and then holds
//! exactly the server's state; it acknowledges the tick it holds, and the
//! baseline moves on. Lost datagrams or acks only mean the next delta repeats
//! the change. A delta too large for one datagram is split by point ranges,
//! each against the same baseline, never pushed onto the stream. A car at
//! rest whose changes are acknowledged costs nothing. Only a new client
//! (late joiner) or a change left unacknowledged longer than the ack window
//! gets a keyframe on the reliable stream.
//!
//! Transforms ride datagrams, newest wins, coded against the last two
//! transforms of the car the client acknowledged; a car at rest whose rest
//! transform is acknowledged is no longer sent.
//!
//! Every client has a budget of datagram bytes a second; each tick the cars
//! with something to send are taken by priority (an accumulator that grows
//! every tick a car waits, fastest for the client's own car and cars near
//! it), always with their newest state, until the budget is spent. A client
//! that stops acknowledging is dropped.
//!
//! What it does not do: sockets, TLS, tokens (the driver checks the token
//! that [`ServerEvent::Hello`] carries), timers.

mod client;
mod rate;
mod server;
mod shared_deltas;
pub mod sim_link;
mod source;

pub use client::{ClientEvent, ClientSession, MirrorCar};
pub use server::{ServerEvent, ServerSession};
pub use shared_deltas::{SharedDeltaStats, SharedDeltas};
pub use source::ReplicaSource;

use crate::wire::{DisconnectReason, WireError};

/// Which QUIC channel a transmit belongs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Unreliable, unordered datagram (transient state; newest wins).
    Datagram,
    /// The reliable, ordered stream (bytes already framed).
    Stream,
}

/// Bytes to send.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Transmit {
    /// Where.
    pub channel: Channel,
    /// What.
    pub bytes: Vec<u8>,
}

/// Tunables of a server session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SessionParams {
    /// Server ticks per second (told to the client).
    pub tick_hz: u16,
    /// Datagrams a second a client may send on average (token bucket).
    pub datagram_rate_hz: u32,
    /// Datagrams a client may send at once (the bucket's size): a
    /// transport that delivers seconds of datagrams together after a stall
    /// is not a flood.
    pub datagram_burst: u32,
    /// A change left unacknowledged longer than this many ticks is sent as
    /// a keyframe.
    pub keyframe_after_ticks: u64,
    /// A client that leaves what it was sent unacknowledged for longer than
    /// this many ticks is dropped ([`DisconnectReason::AckTimeout`]).
    pub ack_timeout_ticks: u64,
    /// The client's downstream budget for datagrams, bytes a second (the
    /// reliable stream is paced by QUIC alone).
    pub budget_bytes_per_s: u32,
    /// Transforms go out every this many ticks (2: 30 Hz at 60 Hz).
    pub transform_every_ticks: u32,
    /// Damage deltas go out every this many ticks (3: 20 Hz at 60 Hz).
    /// Deltas hold every change since the acknowledged baseline, so a slower
    /// rate loses nothing; it sends each change fewer times while its ack is
    /// in flight.
    pub damage_every_ticks: u32,
    /// A car's delta is repeated against the same baseline (its ack not
    /// back yet) no sooner than this many ticks after it was sent: on a
    /// link whose round trip exceeds the delta interval, each change goes
    /// out about once instead of twice, and a lost one is repeated then.
    pub damage_resend_ticks: u32,
    /// Skinning falloff power told to clients.
    pub skin_alpha: f32,
    /// Skinning influences per vertex told to clients (0 = dense).
    pub skin_k: u16,
}

impl Default for SessionParams {
    fn default() -> Self {
        Self {
            tick_hz: 60,
            datagram_rate_hz: 240,
            datagram_burst: 480,
            keyframe_after_ticks: 600,
            ack_timeout_ticks: 600,
            budget_bytes_per_s: 256_000 / 8,
            transform_every_ticks: 2,
            damage_every_ticks: 3,
            damage_resend_ticks: 6,
            skin_alpha: 4.0,
            skin_k: 8,
        }
    }
}

/// Bytes handed to the driver, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SessionStats {
    /// Damage delta datagrams, bytes.
    pub damage_bytes: u64,
    /// Transform datagrams, bytes.
    pub transform_bytes: u64,
    /// Keyframes on the stream, bytes.
    pub keyframe_bytes: u64,
    /// Everything else (welcome, models, spawns, acks, inputs), bytes.
    pub other_bytes: u64,
    /// Datagrams.
    pub datagrams: u64,
}

/// A protocol violation by the peer; the connection must close with
/// [`SessionError::reason`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SessionError {
    /// The peer sent something the wire format refuses.
    #[error("{reason}: {source}")]
    Wire {
        /// The close reason.
        reason: DisconnectReason,
        /// What was wrong.
        source: WireError,
    },
    /// The peer broke the protocol's rules.
    #[error("{0}")]
    Protocol(DisconnectReason),
    /// The session is closed.
    #[error("session closed: {0}")]
    Closed(DisconnectReason),
}

impl SessionError {
    /// The close reason to send.
    pub fn reason(&self) -> DisconnectReason {
        match self {
            Self::Wire { reason, .. } => *reason,
            Self::Protocol(r) | Self::Closed(r) => *r,
        }
    }

    fn wire(source: WireError) -> Self {
        let reason = match source {
            WireError::UnknownKind(_) => DisconnectReason::UnknownKind,
            WireError::TooLarge { .. } => DisconnectReason::TooLarge,
            WireError::OutOfRange(_) => DisconnectReason::BadInput,
            WireError::Malformed(_) | WireError::Truncated => DisconnectReason::Malformed,
        };
        Self::Wire { reason, source }
    }
}
