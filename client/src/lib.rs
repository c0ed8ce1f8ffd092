//! crumple-client: the thin client. It connects over QUIC with a pinned
//! server certificate, as a driver or a spectator, sends its driver's
//! input, mirrors the server's damage state through the sans-IO client
//! session, and rebuilds every car's high-detail mesh incrementally with
//! `crumple-shared`'s skinning. [`game`] is the API a game loop embeds
//! (non-blocking connect, input, events, meshes with changed vertex ranges,
//! snapshot interpolation of transforms). The `crumple-client` binary runs
//! headless bots (many on one runtime, optionally behind a seeded lossy
//! relay; each bot is a user of [`game`]), mints tokens, pings a server
//! (the container's health check), writes every car as glTF binary with
//! a damage heat map, joined as a spectator ([`snapshot`]), and serves a
//! live viewer to the browser ([`view`], a spectator too).
//!
//! What it does not do: no simulation (the server is authoritative), no
//! rendering of its own (the viewer's page draws with the browser's
//! WebGL2), no prediction (the own car is shown as the server sends it;
//! transforms are interpolated a few ticks in the past, see
//! [`game::interp`]).

pub mod bot;
pub mod expect;
pub mod game;
pub mod impair;
pub mod mirror;
pub mod snapshot;
pub mod swarm;
pub mod tls;
pub mod view;

pub use bot::{client_endpoint, connect, connect_with_backoff, BotReport, ClientError};
pub use expect::{ExpectError, Expected};
pub use game::{GameClient, GameConfig, GameError, GameEvent};
pub use swarm::{run_swarm, SwarmConfig, SwarmReport};
pub use tls::Pin;
