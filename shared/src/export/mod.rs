//! Export of deformed cars for other tools: glTF 2.0 binary (`.glb`) with a
//! heat map of each vertex's displacement from rest (Kenwright 2015, Fig. 7).
//!
//! - [`heat`]: the colour scale, [`heat_color`] (blue at rest, green, yellow,
//!   red at the top of the range), and the range ([`HeatRange`]: the car's
//!   largest displacement or a fixed distance).
//! - [`gltf`]: [`write_glb`] writes a [`DeformedMesh`] (positions with their
//!   bounds, normals, `COLOR_0` heat map, indices) and optionally the
//!   [`ControlPoints`] as a second node (a `POINTS` primitive).
//!
//! Pure: bytes out, no files; the binaries write them. What it does not do:
//! textures, materials of the source mesh, animation.
//!
//! ```
//! use crumple_shared::export::{write_glb, DeformedMesh, GlbOptions};
//! use crumple_shared::mesh::default_car;
//!
//! let car = default_car();
//! let glb = write_glb(&DeformedMesh::at_rest(&car), None, &GlbOptions::default())?;
//! assert_eq!(&glb.bytes[..4], b"glTF");
//! assert_eq!(glb.vertices as usize, car.positions.len());
//! assert_eq!(glb.largest_displacement_m, 0.0); // at rest: all blue
//! # Ok::<(), crumple_shared::export::ExportError>(())
//! ```

pub mod file_stem;
pub mod gltf;
pub mod heat;

pub use file_stem::file_stem;
pub use gltf::{write_glb, ControlPoints, DeformedMesh, Glb, GlbOptions};
pub use heat::{heat_color, HeatRange, HEAT_STOPS};

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Two inputs that must have one entry per vertex (or point) differ in length.
    #[error("{what}: {found} entries, expected {expected}")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Entries expected (the rest positions').
        expected: usize,
        /// Entries given.
        found: usize,
    },
    /// The mesh has no triangles.
    #[error("the mesh has no triangles")]
    NoTriangles,
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} names vertex {index} of {vertex_count}")]
    IndexOutOfRange {
        /// The triangle.
        triangle: usize,
        /// The index it holds.
        index: u32,
        /// Vertices in the mesh.
        vertex_count: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("{what}: entry {index} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The entry.
        index: usize,
    },
    /// A fixed heat range must be finite and positive.
    #[error("heat range {max_m} m: must be finite and positive")]
    BadHeatRange {
        /// The range given, m.
        max_m: f32,
    },
    /// The file would exceed GLB's 4 GiB limit.
    #[error("{bytes} bytes: more than a GLB file can hold (4 GiB)")]
    TooLarge {
        /// The size it would have.
        bytes: usize,
    },
    /// The JSON chunk could not be serialised.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}
