//! The replication experiments' scene: cars in a row 6 m apart, each facing
//! its own wall 8 m ahead, and their drivers: charge the wall at full
//! throttle, reverse a set distance behind the start after each impact (the
//! distance sets the crash rate), again.

use std::sync::Arc;

use crumple_shared::world::{CarId, CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

use crate::LabError;

/// A world of `cars` cars of `model`, each before its wall.
pub(crate) fn build(model: &Arc<CarModel>, cars: u32) -> Result<World, LabError> {
    let mut world = World::new(WorldParams::default())?;
    let nose = model.bounds.1.x;
    for i in 0..cars {
        let z = i as f32 * 6.0;
        world.add_obstacle(Obstacle::Wall {
            centre: Vec3::new(nose + 8.0 + 0.5, 0.0, z),
            half_extents: Vec3::new(0.5, 1.5, 2.5),
            yaw: 0.0,
        })?;
        world.spawn_car(
            model.clone(),
            Spawn {
                position: Vec3::new(0.0, 0.0, z),
                yaw: 0.0,
                speed_m_s: 0.0,
            },
        )?;
    }
    Ok(world)
}

/// What one car does.
#[derive(Clone, Copy, PartialEq)]
enum Charge {
    Charging,
    Reversing,
}

/// The drivers of every car in the row.
pub(crate) struct Chargers {
    charge: Vec<Charge>,
    back_m: f32,
    /// Impacts so far (a charge that stopped against the wall).
    pub(crate) impacts: u64,
}

impl Chargers {
    /// Drivers for `cars` cars that back off `back_m` behind the start,
    /// first (`charge_first` false) or after their first impact.
    pub(crate) fn new(cars: u32, back_m: f32, charge_first: bool) -> Self {
        let first = if charge_first {
            Charge::Charging
        } else {
            Charge::Reversing
        };
        Self {
            charge: vec![first; cars as usize],
            back_m,
            impacts: 0,
        }
    }

    /// This tick's input of every car.
    pub(crate) fn inputs(&mut self, world: &World) -> Result<Vec<(CarId, CarInput)>, LabError> {
        let mut out = Vec::with_capacity(self.charge.len());
        for (i, c) in self.charge.iter_mut().enumerate() {
            let car = CarId(i as u32);
            let s = world.snapshot(car)?;
            match *c {
                Charge::Charging if s.position.x > 1.0 && s.linvel.x < 0.2 => {
                    *c = Charge::Reversing;
                    self.impacts += 1;
                }
                Charge::Reversing if s.position.x < -self.back_m => *c = Charge::Charging,
                _ => {}
            }
            let throttle = if *c == Charge::Charging { 1.0 } else { -1.0 };
            out.push((
                car,
                CarInput {
                    throttle,
                    ..CarInput::default()
                },
            ));
        }
        Ok(out)
    }
}
