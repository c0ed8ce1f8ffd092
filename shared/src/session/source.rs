//! What a server session reads of the world: ticks, cars, their models,
//! damage and transforms. [`World`] is the real one; tests script their own
//! (dents at exact ticks) without running the physics.

use std::sync::Arc;

use crate::world::{CarId, CarModel, CarSnapshot, DamageState, World, WorldError};

/// The replicated view of a world.
pub trait ReplicaSource {
    /// Ticks stepped so far.
    fn tick(&self) -> u64;
    /// Number of cars (ids `0..car_count`).
    fn car_count(&self) -> usize;
    /// A car's model.
    fn model(&self, id: CarId) -> Result<&Arc<CarModel>, WorldError>;
    /// A car's authoritative damage state.
    fn damage(&self, id: CarId) -> Result<&DamageState, WorldError>;
    /// A car's rigid state.
    fn snapshot(&self, id: CarId) -> Result<CarSnapshot, WorldError>;
}

impl ReplicaSource for World {
    fn tick(&self) -> u64 {
        Self::tick(self)
    }

    fn car_count(&self) -> usize {
        Self::car_count(self)
    }

    fn model(&self, id: CarId) -> Result<&Arc<CarModel>, WorldError> {
        Self::model(self, id)
    }

    fn damage(&self, id: CarId) -> Result<&DamageState, WorldError> {
        Self::damage(self, id)
    }

    fn snapshot(&self, id: CarId) -> Result<CarSnapshot, WorldError> {
        Self::snapshot(self, id)
    }
}
