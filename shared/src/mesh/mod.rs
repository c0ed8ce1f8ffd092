//! Render meshes: the high-detail triangle meshes that clients draw.
//!
//! Loading (OBJ, glTF 2.0), validation with typed errors, and the embedded
//! default car. A [`RenderMesh`] is always valid once constructed: finite
//! coordinates, indices in range, at least one triangle, non-degenerate.

pub mod normals;
mod render_mesh;

pub use render_mesh::RenderMesh;
