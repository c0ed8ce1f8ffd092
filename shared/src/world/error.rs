//! World errors.

use crate::control::ControlError;
use crate::solver::DeformError;

/// Why a world, car or obstacle could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// The control mesh could not be built.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// The deformable state could not be set up.
    #[error(transparent)]
    Deform(#[from] DeformError),
    /// An obstacle has non-finite or non-positive numbers.
    #[error("invalid obstacle: {0}")]
    Obstacle(String),
    /// A spawn position, yaw or speed, or a placement, is not finite (or a
    /// placement's rotation is not a unit quaternion).
    #[error("invalid spawn: {0}")]
    Spawn(String),
    /// The car id does not exist.
    #[error("no car with id {0}")]
    NoSuchCar(u32),
}
