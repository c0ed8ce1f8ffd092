//! The render-mesh type.

use glam::Vec3;

/// A triangle mesh in the car's local frame (metres; +X forward, +Y up, +Z
/// left). Several source objects are merged into one.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles as vertex indices (counter-clockwise seen from outside).
    pub triangles: Vec<[u32; 3]>,
}
