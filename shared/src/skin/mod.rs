//! Skinning (paper Eq. 1): rebuilds the high-detail render mesh from the
//! quantised displacements of the coarse control points, bit-exactly on every
//! machine and build.
//!
//! What it does:
//! - [`SkinWeights::compute`]: inverse-distance weights
//!   `phi_ij = 1 / |c_i - v_j|^alpha` at rest ([`SkinParams`]), top-k per
//!   vertex, normalised and quantised to integers that sum to exactly 2^15
//!   per vertex; plus an inverted index (per control point, the vertices it
//!   influences) for incremental rebuilds.
//! - [`Skinner`]: `v'_j = v_j + sum_i w_ij d_i` in integer fixed point, one
//!   IEEE add per axis at the end, plus deterministic vertex normals; a full
//!   rebuild ([`Skinner::rebuild_full`]) or an incremental one
//!   ([`Skinner::update`]) that touches only the vertices the changed control
//!   points influence, with bit-identical results; a full rebuild on scoped
//!   threads ([`Skinner::rebuild_full_threaded`]), also bit-identical; and a
//!   [`Skinner::digest`].
//!
//! What it does not do: no dynamics (see `solver`), no quantisation of the
//! control points (see `quant`), no rotation of normals by the deformation
//! (normals are recomputed from the deformed positions), no dual-quaternion
//! or other smooth skinning, no I/O, no clock, no randomness.

mod error;
mod kernel;
mod params;
mod skinner;
mod weights;

pub use error::SkinError;
pub use params::SkinParams;
pub use skinner::{Skinner, UpdateStats};
pub use weights::{Influence, SkinWeights, MAX_CONTROL_POINTS, WEIGHT_BITS, WEIGHT_ONE};
