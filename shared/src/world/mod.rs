//! The world: cars (a rigid body with wheels plus a deformable control mesh)
//! and static obstacles, stepped at a fixed tick.
//!
//! rapier3d moves the rigid bodies (gravity, ray-cast wheels, car-to-ground
//! contact); the deformation lives in each car's local frame and never changes
//! its mass or inertia, while its collision hull follows the deformed control
//! points. Contacts with walls, posts, boxes and other cars are resolved by
//! the control points themselves (module `contact`), which both dents the car where
//! it hit and decelerates it.
//!
//! Only what the scene needs is simulated: a car whose points have settled and
//! that touches nothing sleeps (no substeps, no contact queries); contact
//! queries run only for obstacles and cars that the broad phase finds.
//!
//! Deterministic within one build: fixed tick, fixed iteration order, no
//! clock or randomness. The authoritative output is each car's quantised
//! [`DamageState`].

mod car;
mod car_contact;
mod car_model;
mod contact;
mod damage;
mod error;
mod input;
mod motion;
mod obstacle;
mod par_map;
mod sim_world;
mod step;

pub use car_model::{asset_name_of, default_car_digest, CarModel, DEFAULT_ASSET, WHEEL_RADIUS_M};
pub use contact::ContactSample;
pub use damage::{digest_points, DamageState};
pub use error::WorldError;
pub use input::CarInput;
pub use obstacle::Obstacle;
pub use sim_world::{CarId, CarSnapshot, ContactImpulse, Spawn, World, WorldParams};
pub use step::TickStats;
