//! Render meshes: the high-detail triangle meshes that clients draw.
//!
//! Loading (OBJ, glTF 2.0), validation with typed errors, and the embedded
//! default car. A [`RenderMesh`] is always valid once constructed: finite
//! coordinates, indices in range, at least one triangle, non-degenerate.
//!
//! - [`load_mesh`] reads `.obj`, `.gltf` and `.glb` files ([`LoadOptions`]);
//!   [`load_mesh_raw`] reads one in its source frame with the named part
//!   (object, group, material) of each vertex, for material zones;
//!   [`load_obj_bytes`] and [`load_gltf_bytes`] parse in-memory data.
//! - [`default_car`] generates the built-in car in code.
//! - [`RenderMesh::subdivided`] and [`RenderMesh::subdivided_to`] refine a
//!   mesh (for the 900,000-vertex skinning benchmark).

mod bounds;
mod default_car;
mod error;
mod load;
mod load_gltf;
mod load_obj;
pub mod normals;
mod origin;
mod render_mesh;
mod subdivide;
pub mod validate;

pub use bounds::{bounds, recentre};
pub use default_car::{default_car, DEFAULT_CAR_MASS_KG};
pub use error::{Degeneracy, MeshError};
pub use load::{load_mesh, load_mesh_raw, LoadOptions, MeshPart, MeshParts, RawMesh, UpAxis};
pub use load_gltf::load_gltf_bytes;
pub use load_obj::load_obj_bytes;
pub use origin::{to_car_origin, CENTRE_OF_MASS_HEIGHT};
pub use render_mesh::RenderMesh;

/// Limits on what a mesh may hold (configurable: a server must not load a
/// mesh that would exhaust its memory).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshLimits {
    /// Most vertices accepted.
    pub max_vertices: u32,
    /// Largest mesh file accepted, in bytes (for glTF: the file plus its
    /// external buffers). Checked before reading. Default 256 MiB.
    pub max_file_bytes: u64,
}

impl Default for MeshLimits {
    fn default() -> Self {
        Self {
            max_vertices: 4_000_000,
            max_file_bytes: 256 * 1024 * 1024,
        }
    }
}
