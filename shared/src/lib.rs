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
//!
//! # Examples
//!
//! The embedded default car, its control mesh, one dent, the skinned mesh
//! and a glTF binary of it with the displacement heat map ([`export`]):
//!
//! ```
//! use crumple_shared::asset::CarAsset;
//! use crumple_shared::control::{ControlMesh, ControlParams};
//! use crumple_shared::export::{write_glb, DeformedMesh, GlbOptions};
//! use crumple_shared::quant::QDisp;
//! use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
//! use glam::Vec3;
//!
//! let car = CarAsset::embedded();
//! let control = ControlMesh::build(
//!     &car.mesh.positions,
//!     &ControlParams {
//!         points: car.control_points,
//!         total_mass_kg: car.mass_kg,
//!         ..ControlParams::default()
//!     },
//! )?;
//! assert_eq!(control.len(), 60);
//!
//! // Push the front-most control point 10 cm back, quantised as on the wire.
//! let front = (0..control.len())
//!     .max_by(|&a, &b| control.rest[a].x.total_cmp(&control.rest[b].x))
//!     .ok_or("no control points")?;
//! let mut damage = vec![QDisp::ZERO; control.len()];
//! damage[front] = QDisp::from_metres(Vec3::new(-0.1, 0.0, 0.0));
//!
//! // Eq. 1 weights at rest, then the integer skinning kernel.
//! let weights = SkinWeights::compute(&control.rest, &car.mesh.positions, &SkinParams::default())?;
//! let mut skinner = Skinner::new(&car.mesh, weights)?;
//! skinner.rebuild_full(&damage)?;
//! let moved = car.mesh.positions.iter().zip(skinner.positions())
//!     .filter(|(a, b)| a != b)
//!     .count();
//! assert!(moved > 0 && moved < car.mesh.positions.len());
//!
//! // The deformed car as GLB: red where it moved most, blue at rest.
//! let glb = write_glb(&DeformedMesh::skinned(&car.mesh, &skinner)?, None, &GlbOptions::default())?;
//! assert_eq!(&glb.bytes[..4], b"glTF");
//! assert!(glb.largest_displacement_m > 0.05 && glb.largest_displacement_m <= 0.1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! One head-on crash into a rigid wall, as the crash demo and the tests run
//! it ([`scenario`]): the damage is the quantised state a server sends.
//!
//! ```
//! use crumple_shared::mesh::default_car;
//! use crumple_shared::scenario::{run_crash, CrashConfig};
//!
//! let report = run_crash(&default_car(), &CrashConfig { speed_kmh: 30.0, ..CrashConfig::default() })?;
//! assert!(report.finite && report.max_deviation_ok);
//! assert!(report.residual_crush_m > 0.05 && report.residual_crush_m < 0.3);
//! assert_eq!(report.damage.len(), 60);
//! # Ok::<(), crumple_shared::world::WorldError>(())
//! ```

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
