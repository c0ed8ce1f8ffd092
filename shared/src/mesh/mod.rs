//! Render meshes: the high-detail triangle meshes that clients draw.
//!
//! Loading (OBJ, glTF 2.0), validation with typed errors, and the embedded
//! default car. A [`RenderMesh`] is always valid once constructed: finite
//! coordinates, indices in range, at least one triangle, non-degenerate.

mod error;
pub mod normals;
mod render_mesh;

pub use error::MeshError;
pub use render_mesh::RenderMesh;

/// Limits on what a mesh may hold (configurable: a server must not load a
/// mesh that would exhaust its memory).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshLimits {
    /// Most vertices accepted.
    pub max_vertices: u32,
}

impl Default for MeshLimits {
    fn default() -> Self {
        Self {
            max_vertices: 4_000_000,
        }
    }
}
