//! A car's rigid motion advanced within the substeps of one tick, so that the
//! control points see the obstacles where they will be and contact impulses
//! decelerate the car as its structure crushes.

use glam::{Quat, Vec3};
use parry3d::math::Pose;

/// Rigid state of one car during a tick's substeps (centre of mass at the
/// body origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Motion {
    pub(super) pos: Vec3,
    pub(super) rot: Quat,
    pub(super) lin: Vec3,
    pub(super) ang: Vec3,
    pub(super) inv_mass: f32,
    /// Inverse principal inertia in the car frame.
    pub(super) inv_inertia: Vec3,
}

impl Motion {
    /// Advances the pose by the current velocities over `h` seconds.
    pub(super) fn advance(&mut self, h: f32) {
        self.pos += self.lin * h;
        self.rot = (Quat::from_scaled_axis(self.ang * h) * self.rot).normalize();
    }

    /// The body's world pose.
    pub(super) fn pose(self) -> Pose {
        Pose::from_parts(self.pos, self.rot)
    }

    /// A car-frame point in world coordinates.
    pub(super) fn to_world(self, local: Vec3) -> Vec3 {
        self.pos + self.rot * local
    }

    /// World-frame inverse inertia applied to a vector.
    fn inv_inertia_mul(&self, v: Vec3) -> Vec3 {
        self.rot * ((self.rot.inverse() * v) * self.inv_inertia)
    }

    /// Applies an impulse (N·s) at a world point.
    pub(super) fn apply_impulse(&mut self, impulse: Vec3, at: Vec3) {
        self.lin += impulse * self.inv_mass;
        self.ang += self.inv_inertia_mul((at - self.pos).cross(impulse));
    }

    /// Moves the body as a positional impulse `p` (kg·m) at the world point
    /// `at` would (XPBD's rigid-body position correction): the pose changes,
    /// the velocities do not, so a correction never launches the body.
    pub(super) fn apply_displacement(&mut self, p: Vec3, at: Vec3) {
        let turn = self.inv_inertia_mul((at - self.pos).cross(p));
        self.pos += p * self.inv_mass;
        let dq = Quat::from_xyzw(turn.x, turn.y, turn.z, 0.0) * self.rot;
        self.rot = (self.rot + dq * 0.5).normalize();
    }

    /// Linear momentum, N·s (world frame).
    pub(super) fn momentum(&self) -> Vec3 {
        self.lin / self.inv_mass
    }

    /// Angular momentum about the centre of mass, N·m·s (world frame).
    pub(super) fn angular_momentum(&self) -> Vec3 {
        self.rot * ((self.rot.inverse() * self.ang) / self.inv_inertia)
    }

    /// Velocity of the world point `at` as part of the rigid body.
    pub(super) fn velocity_at(&self, at: Vec3) -> Vec3 {
        self.lin + self.ang.cross(at - self.pos)
    }

    /// Inverse effective mass of the body along `n` at the world point `at`.
    pub(super) fn inv_effective_mass(&self, n: Vec3, at: Vec3) -> f32 {
        let r = at - self.pos;
        let rn = r.cross(n);
        self.inv_mass + rn.dot(self.inv_inertia_mul(rn))
    }

    /// Fastest speed of any point within `radius` of the centre, m/s.
    pub(super) fn max_point_speed(&self, radius: f32) -> f32 {
        self.lin.length() + self.ang.length() * radius
    }
}
