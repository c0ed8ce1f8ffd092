//! The coarse control mesh (paper section 4): the car's convex hull reduced to
//! a requested number of control points (level of detail), a rigid core at
//! the hull's centroid, a surface triangulation whose edges become distance
//! constraints, and per-point masses from the tetrahedra that each surface
//! triangle forms with the core (Fig. 6).
//!
//! Pure and deterministic: the same input points and parameters give the same
//! control mesh, bit for bit. It does not simulate anything (see
//! [`crate::solver`]) nor skin (see [`crate::skin`]).

mod control_mesh;
mod error;
mod mass;
mod reduce;
mod topology;

pub use control_mesh::{ControlMesh, ControlParams};
pub use error::ControlError;

/// Fewest control points a control mesh may have.
pub const MIN_CONTROL_POINTS: u32 = 8;
/// Most control points a control mesh may have.
pub const MAX_CONTROL_POINTS: u32 = 4096;
/// The paper's default level of detail.
pub const DEFAULT_CONTROL_POINTS: u32 = 60;
