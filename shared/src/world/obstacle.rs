//! Static obstacles: ground, walls, posts and boxes.

use glam::{Quat, Vec3};
use parry3d::shape::SharedShape;
use serde::{Deserialize, Serialize};

/// A static obstacle in world coordinates (+Y up; the ground is y = 0).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Obstacle {
    /// A wall: a box standing on the ground.
    Wall {
        /// Centre of its footprint on the ground.
        centre: Vec3,
        /// Half length, half height, half thickness.
        half_extents: Vec3,
        /// Rotation about +Y, radians.
        yaw: f32,
    },
    /// A round post (a cylinder) standing on the ground.
    Post {
        /// Centre of its base.
        centre: Vec3,
        /// Radius, m.
        radius: f32,
        /// Height, m.
        height: f32,
    },
    /// A box (crate, barrier block) resting on the ground.
    Box {
        /// Centre of its base.
        centre: Vec3,
        /// Half extents.
        half_extents: Vec3,
        /// Rotation about +Y, radians.
        yaw: f32,
    },
}

impl Obstacle {
    /// The collision shape and its pose (translation, rotation).
    pub fn shape(&self) -> (SharedShape, Vec3, Quat) {
        match *self {
            Self::Wall {
                centre,
                half_extents: h,
                yaw,
            }
            | Self::Box {
                centre,
                half_extents: h,
                yaw,
            } => (
                SharedShape::cuboid(h.x, h.y, h.z),
                centre + Vec3::Y * h.y,
                Quat::from_rotation_y(yaw),
            ),
            Self::Post {
                centre,
                radius,
                height,
            } => (
                SharedShape::cylinder(height * 0.5, radius),
                centre + Vec3::Y * (height * 0.5),
                Quat::IDENTITY,
            ),
        }
    }

    /// Whether every number is finite and every size positive.
    pub fn is_valid(&self) -> bool {
        let pos = |v: f32| v.is_finite() && v > 0.0;
        match *self {
            Self::Wall {
                centre,
                half_extents,
                yaw,
            }
            | Self::Box {
                centre,
                half_extents,
                yaw,
            } => {
                centre.is_finite()
                    && yaw.is_finite()
                    && pos(half_extents.x)
                    && pos(half_extents.y)
                    && pos(half_extents.z)
            }
            Self::Post {
                centre,
                radius,
                height,
            } => centre.is_finite() && pos(radius) && pos(height),
        }
    }
}
