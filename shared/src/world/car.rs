//! One car in the world: its rigid body, wheels, deformable control mesh and
//! damage state.

use std::sync::Arc;

use glam::Vec3;
use parry3d::math::Pose;
use rapier3d::control::DynamicRayCastVehicleController;
use rapier3d::prelude::{ColliderHandle, RigidBodyHandle};

use super::car_model::CarModel;
use super::damage::DamageState;
use super::input::CarInput;
use super::sim_world::ContactImpulse;
use crate::solver::Deformable;

/// Runtime state of one car.
pub(super) struct Car {
    pub(super) model: Arc<CarModel>,
    pub(super) body: RigidBodyHandle,
    pub(super) collider: ColliderHandle,
    pub(super) vehicle: DynamicRayCastVehicleController,
    pub(super) deform: Deformable,
    pub(super) input: CarInput,
    /// Ticks since the settling window began (see phase 8 of the step).
    pub(super) settled_ticks: u32,
    /// Where the body and the points were when the settling window began.
    pub(super) settle_anchor: Option<(Pose, Vec<Vec3>)>,
    /// The deformation sleeps: no substeps until something comes near.
    pub(super) asleep: bool,
    /// Control points when the collision hull was last rebuilt.
    pub(super) hull_points: Vec<Vec3>,
    /// Ticks since the collision hull was last rebuilt.
    pub(super) hull_age: u32,
    pub(super) damage: DamageState,
    /// Points in contact during the last tick.
    pub(super) contacts: u32,
    /// Where this tick's substeps left the body (set by the deformation
    /// phase, taken by the rigid-body phase).
    pub(super) handed_back: Option<Pose>,
    /// What the contacts gave the body in the last tick.
    pub(super) impulse: ContactImpulse,
}
