//! Where a car mesh's origin goes: the car's assumed centre of mass, which
//! is also the rigid body's. A car's mass sits low (engine, floor, axles):
//! the origin is the bounding box's centre in length and width, and
//! [`CENTRE_OF_MASS_HEIGHT`] of the height above its bottom (about 0.45 m in
//! a 1.45 m tall body). With the geometric centre instead, the wall's force
//! on a bumper far below it pitched cars over their noses. A car file that
//! gives its centre of mass (a description's `centre_of_mass`, a Trigger
//! Rally body part's `pos`) is placed by that instead: Trigger Rally's sit
//! at 9-16 % of the body's height, and with 30 % the Evo and Fox pitched
//! over after head-on impacts above 100 km/h (the wall's push 6-16 cm
//! below the assumed centre).

use glam::Vec3;

/// Height of the centre of mass above the body's lowest point, as a
/// fraction of its height.
pub const CENTRE_OF_MASS_HEIGHT: f32 = 0.3;

/// Moves `positions` so that the origin is the assumed centre of mass.
/// Non-finite input is left as it is (validation reports it).
pub fn to_car_origin(positions: &mut [Vec3]) {
    super::bounds::move_origin(positions, |lo, hi| {
        let mut origin = (lo + hi) * 0.5;
        origin.y = lo.y + (hi.y - lo.y) * CENTRE_OF_MASS_HEIGHT;
        origin
    });
}
