//! Mesh errors.

use std::path::PathBuf;

/// Why a mesh could not be loaded or accepted.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The mesh has no triangles.
    #[error("mesh has no triangles")]
    NoTriangles,
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex} has a NaN or infinite coordinate")]
    NonFinite {
        /// Index of the first bad vertex.
        vertex: usize,
    },
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} uses vertex {index}, but there are only {vertex_count}")]
    IndexOutOfRange {
        /// Index of the bad triangle.
        triangle: usize,
        /// The bad vertex index.
        index: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// More vertices than the configured limit.
    #[error("mesh has {count} vertices, more than the limit of {limit}")]
    TooManyVertices {
        /// Vertices offered.
        count: usize,
        /// The limit.
        limit: u32,
    },
}
