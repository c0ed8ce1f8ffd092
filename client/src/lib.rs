//! crumple-client: the thin client. It connects over QUIC with a pinned
//! server certificate, sends its driver's input, mirrors the server's damage
//! state through the sans-IO client session, and rebuilds every car's
//! high-detail mesh incrementally with `crumple-shared`'s skinning. The
//! `crumple-client` binary runs headless bots, mints tokens and pings a
//! server (the container's health check).
//!
//! What it does not do: no simulation (the server is authoritative), no
//! rendering, no prediction.

pub mod impair;
pub mod tls;
