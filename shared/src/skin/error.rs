//! Skinning errors.

/// Why skin weights could not be computed or a skinned mesh could not be
/// rebuilt. On error, nothing is modified.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SkinError {
    /// The falloff power `alpha` is NaN, infinite, not positive or above 16.
    #[error("skin alpha {alpha} must be finite and in (0, 16]")]
    InvalidAlpha {
        /// The rejected value.
        alpha: f32,
    },
    /// No control points were given.
    #[error("skinning needs at least one control point")]
    NoControlPoints,
    /// More control points than a `u16` index can name.
    #[error("{count} control points, more than the limit of 65535")]
    TooManyControlPoints {
        /// Control points offered.
        count: usize,
    },
    /// More vertices than a `u32` index can name.
    #[error("{count} vertices, more than the limit of {}", u32::MAX)]
    TooManyVertices {
        /// Vertices offered.
        count: usize,
    },
    /// The weight table would hold more than `u32::MAX` influences
    /// (vertices × influences per vertex); use a smaller `k`.
    #[error("{vertices} vertices x {per_vertex} influences exceeds u32::MAX entries")]
    TooManyInfluences {
        /// Vertices.
        vertices: usize,
        /// Influences per vertex.
        per_vertex: usize,
    },
    /// A rest control point has a NaN or infinite coordinate.
    #[error("control point {index} has a NaN or infinite coordinate")]
    NonFiniteControlPoint {
        /// Index of the first bad control point.
        index: usize,
    },
    /// A mesh vertex has a NaN or infinite coordinate.
    #[error("vertex {index} has a NaN or infinite coordinate")]
    NonFiniteVertex {
        /// Index of the first bad vertex.
        index: usize,
    },
    /// The weights were computed for a mesh with a different vertex count.
    #[error("weights are for {weights} vertices but the mesh has {mesh}")]
    VertexCountMismatch {
        /// Vertices the weights cover.
        weights: usize,
        /// Vertices in the mesh.
        mesh: usize,
    },
    /// A displacement slice does not have one entry per control point.
    #[error("expected {expected} displacements (one per control point), got {got}")]
    DisplacementCount {
        /// Number of control points.
        expected: usize,
        /// Length of the slice offered.
        got: usize,
    },
    /// A displacement component exceeds ±`DISP_LIMIT_Q`.
    #[error("displacement of control point {index} is out of range")]
    DisplacementOutOfRange {
        /// Index of the first bad control point.
        index: usize,
    },
}
