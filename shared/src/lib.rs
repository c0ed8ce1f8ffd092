//! crumple-shared: the deterministic vehicle-damage core that the server and
//! every client run.
//!
//! What it does: loads car assets (description files, Trigger Rally
//! `.vehicle` files, bare meshes) into car models ([`asset`]), loads and
//! validates render meshes ([`mesh`]), builds a car's
//! coarse control mesh from its convex hull ([`control`]), deforms it with
//! position-based dynamics with elastic and plastic ranges ([`solver`]),
//! rebuilds the high-detail mesh with inverse-distance skinning in integer
//! fixed point ([`skin`]), and steps a world of cars and obstacles at a fixed
//! tick ([`world`]). The quantised damage state ([`quant`]) is the truth that
//! goes on the wire; [`digest`] hashes bit patterns so that tests (and peers)
//! can compare states. [`auth`] mints and verifies the HMAC-signed
//! connection tokens (time passed in).
//!
//! What it does not do: no sockets, no clock, no OS randomness, no
//! environment. Time is a tick number and randomness is a seed passed in.
//! Networking, configuration and logging live in `crumple-server` and
//! `crumple-client`.

pub mod asset;
pub mod auth;
pub mod codec;
pub mod control;
pub mod digest;
pub mod export;
pub mod fit;
pub mod harness;
pub mod mesh;
pub mod quant;
pub mod rng;
pub mod scenario;
pub mod session;
pub mod skin;
pub mod solver;
pub mod wire;
pub mod world;
