//! crumple-server: the authoritative server. It drives the deterministic core
//! (`crumple-shared`) and its sans-IO replication sessions with tokio and
//! quinn: accepts QUIC connections with a self-signed or loaded certificate,
//! checks tokens, feeds client input into the world, ticks at a fixed rate,
//! and sends each client what its session asks for (datagrams for transient
//! transforms, the reliable stream for what must arrive). It also owns what
//! an operator needs on a public address: admission (`admission`: hello
//! deadline, slots only for authenticated sessions, handshake caps),
//! identities from token subjects, rate-limited logs (`ratelog`), a
//! Prometheus endpoint (`metrics`), the config file (`config`), the
//! persistent certificate (`tls`) and the Agones SDK (`agones`); see
//! docs/operations.md.
//!
//! What it does not do: no simulation or wire format of its own (those live
//! in `crumple-shared`), no persistence of the world, no matchmaking.

pub mod admission;
pub mod agones;
pub mod arena;
pub mod cars;
pub mod limits;
pub mod logging;
pub mod metrics;
pub mod net;
pub mod ratelog;
pub mod server;
pub mod stopped;

pub use config::ServerArgs;
pub use server::{
    start, start_with_limits, Bookkeeping, CloseCounts, RefCar, Reference, ServerError,
    ServerHandle,
};
pub use stopped::{Stopped, StoppedCar};
pub mod config;
pub mod tls;
