//! Control-mesh errors.

/// Why a control mesh could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The requested number of control points is outside the supported range.
    #[error("{requested} control points requested; supported are {min}..={max}")]
    PointCount {
        /// What was asked for.
        requested: u32,
        /// Fewest allowed.
        min: u32,
        /// Most allowed.
        max: u32,
    },
    /// The input points have no 3-D convex hull (too few, flat or non-finite).
    #[error("the mesh has no 3-D convex hull: {0}")]
    Hull(String),
    /// A renumbering is not a permutation of the control points.
    #[error("a renumbering must list each of the {points} control points once")]
    Order {
        /// Control points of the mesh.
        points: usize,
    },
    /// The total mass is not a positive finite number.
    #[error("total mass {0} kg is not positive and finite")]
    Mass(f32),
}
