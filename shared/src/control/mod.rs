//! The coarse control mesh (paper section 4): the car's convex hull reduced to
//! a requested number of control points spread evenly over its surface
//! (level of detail), a rigid core at the hull's centroid with a rigid inner
//! layer around it, a surface triangulation, and the tetrahedra of the shell
//! between the surface and the inner layer (the volume elements of the
//! solver, Fig. 6), whose volumes give every point its mass.
//!
//! Pure and deterministic: the same input points and parameters give the same
//! control mesh, bit for bit. It does not simulate anything (see
//! [`crate::solver`]) nor skin (see [`crate::skin`]).

mod centroid;
mod control_mesh;
mod error;
mod reduce;
mod tetra;
mod topology;

pub use control_mesh::{ControlMesh, ControlParams};
pub use error::ControlError;
pub use tetra::{ShellSplit, INNER_LAYER_SCALE};

/// Fewest control points a control mesh may have.
pub const MIN_CONTROL_POINTS: u32 = 8;
/// Most control points a control mesh may have.
pub const MAX_CONTROL_POINTS: u32 = 4096;
/// The paper's default level of detail.
pub const DEFAULT_CONTROL_POINTS: u32 = 60;
