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
    /// The mesh has no volume (flat, a line, a point), so it has no usable
    /// convex hull and cannot be a car.
    #[error("mesh is degenerate: {reason}")]
    Degenerate {
        /// What is degenerate about it.
        reason: Degeneracy,
    },
    /// The file is larger than [`super::MeshLimits::max_file_bytes`]; it was
    /// not read.
    #[error("{path} is {size} bytes, more than the limit of {limit}")]
    FileTooLarge {
        /// The file.
        path: PathBuf,
        /// Its size in bytes (or the running total, for a glTF file and its
        /// external buffers).
        size: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// The file name's extension is not one of `.obj`, `.gltf`, `.glb`.
    #[error("{path}: unknown mesh format (expected .obj, .gltf or .glb)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The Wavefront OBJ parser rejected the data.
    #[error("{path}: invalid OBJ: {source}")]
    Obj {
        /// The file (`<memory>` for in-memory data).
        path: PathBuf,
        /// The parser's error.
        source: tobj::LoadError,
    },
    /// The glTF parser rejected the data (bad JSON, bad GLB container,
    /// unreadable buffer, failed validation).
    #[error("{path}: invalid glTF: {source}")]
    Gltf {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: gltf::Error,
    },
    /// The glTF document parsed but uses something this loader refuses
    /// (an accessor that runs past its buffer, a wrong component type, a
    /// sparse accessor, a cyclic or too deep node tree, no scene).
    #[error("{path}: unsupported glTF content: {reason}")]
    GltfUnsupported {
        /// The file.
        path: PathBuf,
        /// What was refused.
        reason: String,
    },
    /// A third-party parser panicked on this input; the panic was caught and
    /// the input refused.
    #[error("{path}: the {format} parser failed on this input")]
    ParserPanicked {
        /// The file (`<memory>` for in-memory data).
        path: PathBuf,
        /// `"OBJ"` or `"glTF"`.
        format: &'static str,
    },
}

/// How a mesh is degenerate (see [`MeshError::Degenerate`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Degeneracy {
    /// Every triangle has zero area (or repeats a vertex), so none is left
    /// after dropping those.
    #[error("every triangle has zero area")]
    ZeroAreaTriangles,
    /// All vertices are (within the tolerance) at one point.
    #[error("all vertices lie within {extent} m of one point")]
    Point {
        /// Largest distance from the first vertex, metres.
        extent: f32,
    },
    /// All vertices lie (within the tolerance) on one line.
    #[error("all vertices lie within {distance} m of a line")]
    Collinear {
        /// Largest distance from the line, metres.
        distance: f32,
    },
    /// All vertices lie (within the tolerance) on one plane.
    #[error("all vertices lie within a slab {thickness} m thick (a flat mesh)")]
    Flat {
        /// Thickness of the slab holding every vertex, metres.
        thickness: f32,
    },
    /// The convex hull has (almost) no volume.
    #[error("convex hull volume {volume} m^3 is too small")]
    ZeroVolume {
        /// Volume of the convex hull, cubic metres.
        volume: f32,
    },
    /// The convex hull could not be computed (parry3d refused the points).
    #[error("convex hull failed: {0}")]
    HullFailed(String),
}
