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

/// Fastest the bottoming impulse pushes a body out of an obstacle, m/s.
const MAX_PUSH_OUT_M_S: f32 = 1.0;

/// Depth below which a leftover penetration is ignored, m.
const SLOP_M: f32 = 0.002;

/// An impulse the contact pass owes another car.
pub(super) struct Reaction {
    pub(super) car: usize,
    pub(super) impulse: Vec3,
    pub(super) at: Vec3,
}

/// Where contacts are tested on a car's control hull: each control point,
/// each edge midpoint and each triangle centroid, as up to three
/// `(point, barycentric weight)` pairs. Testing faces as well as corners
/// keeps a narrow post from slipping between control points into the hull.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSample(pub [(u32, f32); 3]);

impl ContactSample {
    /// Samples of a control mesh: points, then edges, then triangles.
    pub(super) fn of(control: &crate::control::ControlMesh) -> Vec<Self> {
        let mut out: Vec<Self> = (0..control.len() as u32)
            .map(|i| Self([(i, 1.0), (i, 0.0), (i, 0.0)]))
            .collect();
        out.extend(
            control
                .edges
                .iter()
                .map(|&[a, b]| Self([(a, 0.5), (b, 0.5), (a, 0.0)])),
        );
        let third = 1.0 / 3.0;
        out.extend(
            control
                .triangles
                .iter()
                .map(|&[a, b, c]| Self([(a, third), (b, third), (c, third)])),
        );
        out
    }
}

/// Projects every penetrating contact sample of `deform` out of the targets
/// (the correction shared by the sample's corners by inverse mass and
/// barycentric weight, as XPBD does), then applies to `motion`, at every
/// corrected point, the force that the structure exerted on it towards the
/// obstacle. Returns the number of points corrected; impulses owed to other
/// cars go to `reactions`.
pub(super) fn project_points(
    deform: &mut Deformable,
    samples: &[ContactSample],
    motion: &mut Motion,
    targets: &[&Target<'_>],
    h: f32,
    reactions: &mut Vec<Reaction>,
) -> u32 {
    let before: Vec<Vec3> = deform.positions().to_vec();
    let mut hit: Vec<Option<Option<usize>>> = vec![None; before.len()];
    let inv_rot = motion.rot.inverse();
    // Every target in the car frame, with its box there: samples are then
    // rejected without a transform each.
    let local_targets: Vec<(Pose, Vec3, Vec3)> = targets
        .iter()
        .map(|t| {
            let pose = Pose::from_parts(
                inv_rot * (t.pose.translation - motion.pos),
                (inv_rot * t.pose.rotation).normalize(),
            );
            let aabb = t.shape.compute_aabb(&pose);
            (pose, aabb.mins, aabb.maxs)
        })
        .collect();
    let (lo, hi) = deform.positions().iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    if local_targets
        .iter()
        .all(|(_, min, max)| min.cmpgt(hi).any() || max.cmplt(lo).any())
    {
        return 0;
    }
    for sample in samples {
        let mut local = sample.0.iter().fold(Vec3::ZERO, |acc, &(i, b)| {
            acc + deform.positions()[i as usize] * b
        });
        for (t, (pose, min, max)) in targets.iter().zip(&local_targets) {
            if local.cmplt(*min).any() || local.cmpgt(*max).any() {
                continue;
            }
            // The cheap inside test first: most samples near an obstacle are
            // outside it.
            if !t.shape.contains_point(pose, local) {
                continue;
            }
            let proj = t.shape.project_point(pose, local, false);
            if !proj.is_inside {
                continue;
            }
            let delta = proj.point - local;
            let denom: f32 = sample
                .0
                .iter()
                .map(|&(i, b)| b * b / deform.mass(i as usize))
                .sum();
            if denom <= 0.0 {
                continue;
            }
            for &(i, b) in &sample.0 {
                if b == 0.0 {
                    continue;
                }
                let i = i as usize;
                let share = b / deform.mass(i) / denom;
                let p = deform.positions()[i] + delta * share;
                deform.set_position(i, p);
                hit[i] = Some(t.car);
            }
            local = proj.point;
        }
    }
    let mut touching = 0;
    for (i, target) in hit.iter().enumerate() {
        let Some(car) = *target else { continue };
        touching += 1;
        let correction = motion.rot * (deform.positions()[i] - before[i]);
        let len = correction.length();
        if len <= 0.0 {
            continue;
        }
        let n = correction / len;
        let push = motion.rot * (before[i] - deform.predicted(i));
        let into = -push.dot(n);
        if into <= 0.0 {
            continue;
        }
        let at = motion.to_world(deform.positions()[i]);
        let impulse = n * (deform.mass(i) * into / h);
        motion.apply_impulse(impulse, at);
        if let Some(car) = car {
            reactions.push(Reaction {
                car,
                impulse: -impulse,
                at,
            });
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
            // Push out at a fifth of the depth per substep, but never faster
            // than MAX_PUSH_OUT_M_S: a deep penetration must not launch the car.
            let target_vn = (0.2 * depth / h).min(MAX_PUSH_OUT_M_S);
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
