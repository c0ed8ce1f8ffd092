//! Contacts between control points and what they hit, inside one substep.
//!
//! A control point found inside a static obstacle or another car's hull is
//! moved to the nearest surface point (a hard, XPBD-style position
//! constraint): a crush of the structure in the car frame. The obstacle then
//! holds the point against the structure, so the force the structure exerts
//! on the point in this substep (`m·Δx_solve/h²`, its component into the
//! obstacle) is what the obstacle exerts on the car body, applied at the
//! point: that is how the structure's resistance decelerates the car (the
//! points carry no momentum of their own; the body has the car's mass). Where
//! the deviation clamp leaves a point inside (the structure is crushed solid),
//! a rigid impulse stops the body's approach at that point instead.

use glam::Vec3;
use parry3d::math::Pose;
use parry3d::shape::Shape;

use super::motion::Motion;
use crate::solver::Deformable;

/// A shape the control points of one car may hit in this substep.
pub(super) struct Target<'a> {
    /// The shape.
    pub(super) shape: &'a dyn Shape,
    /// Its world pose in this substep.
    pub(super) pose: Pose,
    /// World AABB of the shape (quick reject).
    pub(super) min: Vec3,
    /// World AABB of the shape (quick reject).
    pub(super) max: Vec3,
    /// The other car's index, or `None` for a static obstacle.
    pub(super) car: Option<usize>,
}

/// Depth below which a leftover penetration is ignored, m.
const SLOP_M: f32 = 0.002;

/// An impulse the contact pass owes another car.
pub(super) struct Reaction {
    pub(super) car: usize,
    pub(super) impulse: Vec3,
    pub(super) at: Vec3,
}

/// Projects every penetrating point of `deform` out of the targets and
/// applies the momentum of each correction to `motion`. Returns the number
/// of points in contact; impulses owed to other cars go to `reactions`.
pub(super) fn project_points(
    deform: &mut Deformable,
    motion: &mut Motion,
    targets: &[&Target<'_>],
    h: f32,
    reactions: &mut Vec<Reaction>,
) -> u32 {
    let mut touching = 0;
    for i in 0..deform.len() {
        let local = deform.positions()[i];
        let mut world = motion.to_world(local);
        let mut moved = false;
        for t in targets {
            if world.cmplt(t.min).any() || world.cmpgt(t.max).any() {
                continue;
            }
            let proj = t.shape.project_point(&t.pose, world, false);
            if !proj.is_inside {
                continue;
            }
            let delta = proj.point - world;
            let depth = delta.length();
            if depth > 0.0 {
                let n = delta / depth;
                let push = motion.rot * deform.structural_push(i);
                let into = -push.dot(n);
                if into > 0.0 {
                    let impulse = n * (deform.mass(i) * into / h);
                    motion.apply_impulse(impulse, world);
                    if let Some(car) = t.car {
                        reactions.push(Reaction {
                            car,
                            impulse: -impulse,
                            at: world,
                        });
                    }
                }
            }
            world = proj.point;
            moved = true;
        }
        if moved {
            deform.set_position(i, motion.to_local(world));
            touching += 1;
        }
    }
    touching
}

/// After the deviation clamp: for points still inside a target by more than
/// the slop, stop the body's approach there with a rigid impulse (and push it
/// out over the next substep).
pub(super) fn resolve_bottoming(
    deform: &Deformable,
    motion: &mut Motion,
    targets: &[&Target<'_>],
    h: f32,
    reactions: &mut Vec<Reaction>,
) {
    for i in 0..deform.len() {
        let world = motion.to_world(deform.positions()[i]);
        for t in targets {
            if world.cmplt(t.min).any() || world.cmpgt(t.max).any() {
                continue;
            }
            let proj = t.shape.project_point(&t.pose, world, false);
            let out = proj.point - world;
            let depth = out.length();
            if !proj.is_inside || depth < SLOP_M {
                continue;
            }
            let n = out / depth;
            let vn = motion.velocity_at(world).dot(n);
            // Push out at a fifth of the depth per substep.
            let target_vn = 0.2 * depth / h;
            if vn >= target_vn {
                continue;
            }
            let j = n * ((target_vn - vn) / motion.inv_effective_mass(n, world));
            motion.apply_impulse(j, world);
            if let Some(car) = t.car {
                reactions.push(Reaction {
                    car,
                    impulse: -j,
                    at: world,
                });
            }
        }
    }
}
