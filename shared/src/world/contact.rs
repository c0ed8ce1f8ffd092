//! Contacts between control points and what they hit, inside one substep.
//!
//! A contact sample found inside a static obstacle or the ground is moved back to the surface (a hard, XPBD-style position
//! constraint): a crush of the structure in the car frame. Contacts cannot be
//! tunnelled: the sample's path over the substep, in the obstacle's frame,
//! is cast against the shape, and a sample that entered this substep goes
//! back to where it entered (never out through the far side of a thin post,
//! whatever the speed); one already inside goes to the nearest surface
//! point. Tangential motion along the surface is held back by Coulomb
//! friction (at most `μ` times the normal correction), and the body feels
//! the matching friction impulse. The obstacle then
//! holds the point against the structure, so the force the structure exerts
//! on the point in this substep (`m·Δx_solve/h²`, its component into the
//! obstacle) is what the obstacle exerts on the car body, applied at the
//! point: that is how the structure's resistance decelerates the car (the
//! points carry no momentum of their own; the body has the car's mass). That
//! impulse is capped: after it, the point of the body may leave the target
//! no faster than it approached plus the speed at which the structure's
//! elastic strain springs back (`Deformable::spring_back`, from the
//! material). A structure held far from its rest shape, as when two cars
//! overlap deeply, would otherwise correct its points faster than anything
//! moves and launch the cars. Where the deviation clamp leaves a point
//! inside (the structure is crushed solid, also against another car), a
//! rigid impulse stops the body's approach at that point instead.
//!
//! Other cars are met in module `car_contact`, which shares these impulses.

use glam::Vec3;
use parry3d::math::Pose;
use parry3d::query::Ray;
use parry3d::shape::Shape;

use super::motion::Motion;
use crate::solver::Deformable;

/// A shape the control points of one car may hit in this substep.
pub(super) struct Target<'a> {
    /// The shape.
    pub(super) shape: &'a dyn Shape,
    /// Its world pose at the end of this substep.
    pub(super) pose: Pose,
    /// Its world pose at the start of this substep.
    pub(super) prev_pose: Pose,
    /// World AABB of the shape (quick reject).
    pub(super) min: Vec3,
    /// World AABB of the shape (quick reject).
    pub(super) max: Vec3,
    /// The other car's index in the island and its motion in this substep,
    /// or `None` for a static obstacle.
    pub(super) car: Option<(usize, Motion)>,
    /// The ground: it deforms the points but does not push the body (rapier
    /// carries the body on its wheels and its collision hull), so a dent
    /// bulging downwards cannot lift the car.
    pub(super) ground: bool,
}

/// Depth below which a leftover penetration is ignored, m.
const SLOP_M: f32 = 0.002;

/// Coulomb friction coefficient between a car and what it hits (steel on
/// concrete or steel).
pub(super) const FRICTION: f32 = 0.5;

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

impl ContactSample {
    /// Its points and their barycentric weights.
    pub(super) fn points(&self) -> impl Iterator<Item = (usize, f32)> + '_ {
        self.0.iter().map(|&(i, b)| (i as usize, b))
    }

    /// Where the sample is now, or was at the substep's start (`prev`), in
    /// the car frame.
    pub(super) fn at(&self, deform: &Deformable, prev: bool) -> Vec3 {
        self.0.iter().fold(Vec3::ZERO, |acc, &(i, b)| {
            let i = i as usize;
            acc + if prev {
                deform.previous(i)
            } else {
                deform.positions()[i]
            } * b
        })
    }
}

/// Friction's share of a contact correction: the slip of a sample that
/// moved `path` (in the target's frame) along the surface of outward normal
/// `n`, taken back as far as μ times the normal correction `depth` allows.
pub(super) fn friction_hold(path: Vec3, n: Vec3, depth: f32) -> Vec3 {
    let slip = path - n * path.dot(n);
    let slip_len = slip.length();
    if slip_len > 0.0 {
        -slip * ((FRICTION * depth).min(slip_len) / slip_len)
    } else {
        Vec3::ZERO
    }
}

/// The inverse mass of a point mixed from `deform`'s points with
/// barycentric weights (`Σ b²/m`), by which XPBD shares a correction of the
/// mix among them.
pub(super) fn mixed_inv_mass(deform: &Deformable, mix: impl Iterator<Item = (usize, f32)>) -> f32 {
    mix.map(|(i, b)| b * b / deform.mass(i)).sum()
}

/// A target's pose in the car's frame.
fn in_car_frame(motion: &Motion, pose: &Pose) -> Pose {
    let inv_rot = motion.rot.inverse();
    Pose::from_parts(
        inv_rot * (pose.translation - motion.pos),
        (inv_rot * pose.rotation).normalize(),
    )
}

/// Where a sample that moved from `a0` to `a1` (the target's own frame,
/// `a1` inside) belongs, and the surface normal there: the entry point of
/// its path if it entered during the substep, else the nearest surface
/// point.
pub(super) fn surface_point(shape: &dyn Shape, a0: Vec3, a1: Vec3) -> Option<(Vec3, Vec3)> {
    let path = a1 - a0;
    if path.length_squared() > 1e-12 && !shape.contains_local_point(a0) {
        let ray = Ray::new(a0, path);
        if let Some(hit) = shape.cast_local_ray_and_get_normal(&ray, 1.0, true) {
            let n = hit.normal.normalize_or_zero();
            if n != Vec3::ZERO {
                return Some((a0 + path * hit.time_of_impact, n));
            }
        }
    }
    let proj = shape.project_local_point(a1, false);
    if !proj.is_inside {
        return None;
    }
    let n = (proj.point - a1).normalize_or_zero();
    (n != Vec3::ZERO).then_some((proj.point, n))
}

/// A target seen from the car frame in one substep.
struct LocalTarget {
    /// Its pose in the car frame at the substep's end.
    now: Pose,
    /// Its pose in the car frame at the substep's start.
    then: Pose,
    /// Its box in the car frame.
    min: Vec3,
    /// Its box in the car frame.
    max: Vec3,
    /// The ground only: its plane in the car frame, `(n, c)` with the
    /// height of a point `x` above it `n·x - c`. A sample higher than
    /// [`PLANE_REJECT_M`] is rejected with one dot product (the ground's
    /// box is unbounded, so every sample would otherwise be transformed
    /// and tested through the shape).
    plane: Option<(Vec3, f32)>,
    /// Whether no sample can pass the box or plane test while no point has
    /// moved in this pass: every control point is outside the box, or above
    /// the plane, by more than [`WHOLE_CAR_MARGIN_M`] (a sample is a convex
    /// mix of points).
    out_of_reach: bool,
}

/// How high above the ground's plane a sample is rejected before the exact
/// test: far more than the rounding of the two ways of computing the
/// height, so that no decision of the exact test changes.
const PLANE_REJECT_M: f32 = 1e-3;

/// How much farther than the per-sample tests need all of a car's points
/// must be for a target to be skipped for the whole car: far more than a
/// sample's rounding off the convex mix of its points, so that no sample's
/// decision changes.
const WHOLE_CAR_MARGIN_M: f32 = 1e-4;

/// Buffers [`project_points`] keeps from one call to the next (one set per
/// island solve), so the contact pass allocates nothing per car per substep.
#[derive(Default)]
pub(super) struct ContactScratch {
    /// Per target: where it is in the car frame.
    local_targets: Vec<LocalTarget>,
    /// Per point: its position before the contacts moved it.
    before: Vec<Vec3>,
    /// Per point: the target it touched and the contact normal (car frame).
    hit: Vec<Option<(usize, Vec3)>>,
    /// Per target: the normal impulse it gave, its moment and its sum.
    friction: Vec<(f32, Vec3, Vec3)>,
    /// Impulses owed to other cars, for the caller to apply.
    pub(super) reactions: Vec<Reaction>,
}

/// Projects every penetrating contact sample of `deform` (whose car moved
/// from `start` to `motion` over the substep) out of the targets
/// (the correction shared by the sample's corners by inverse mass and
/// barycentric weight, as XPBD does; tangential slip limited by Coulomb
/// friction), then applies to the body, at every corrected point, the force
/// that the structure exerted on it towards the obstacle and the friction
/// that opposes its sliding. Returns the number of points corrected. The
/// targets are static (obstacles, the ground); other cars are met in
/// module `car_contact`.
pub(super) fn project_points(
    deform: &mut Deformable,
    samples: &[ContactSample],
    start: &Motion,
    motion: &mut Motion,
    targets: &[&Target<'_>],
    h: f32,
    scratch: &mut ContactScratch,
) -> u32 {
    let ContactScratch {
        local_targets,
        before,
        hit,
        friction,
        ..
    } = scratch;
    // Every target in the car frame at both ends of the substep, with its
    // box there: samples are then rejected without a transform each.
    let (lo, hi) = crate::mesh::bounds(deform.positions());
    let (lo, hi) = (lo - WHOLE_CAR_MARGIN_M, hi + WHOLE_CAR_MARGIN_M);
    local_targets.clear();
    local_targets.extend(targets.iter().map(|t| {
        let now = in_car_frame(motion, &t.pose);
        let then = in_car_frame(start, &t.prev_pose);
        let aabb = t.shape.compute_aabb(&now);
        // The ground is the half-space y <= 0 of its own frame.
        let plane = t.ground.then(|| {
            let n = now.rotation * Vec3::Y;
            (n, n.dot(now.translation))
        });
        let above = |(n, c): (Vec3, f32)| {
            let lowest =
                (deform.positions().iter()).fold(f32::INFINITY, |m, p| m.min(n.dot(*p) - c));
            lowest > PLANE_REJECT_M + WHOLE_CAR_MARGIN_M
        };
        let out_of_reach =
            aabb.mins.cmpgt(hi).any() || aabb.maxs.cmplt(lo).any() || plane.is_some_and(above);
        LocalTarget {
            now,
            then,
            min: aabb.mins,
            max: aabb.maxs,
            plane,
            out_of_reach,
        }
    }));
    if local_targets.iter().all(|t| t.out_of_reach) {
        return 0;
    }
    before.clear();
    before.extend_from_slice(deform.positions());
    hit.clear();
    hit.resize(before.len(), None);
    // Once a correction moved points, the samples are no longer mixes of
    // the points the reach was judged on.
    let mut moved = false;
    for sample in samples {
        let mut local = sample.at(deform, false);
        for (k, (t, lt)) in targets.iter().zip(&*local_targets).enumerate() {
            if (lt.out_of_reach && !moved) || local.cmplt(lt.min).any() || local.cmpgt(lt.max).any()
            {
                continue;
            }
            if let Some((n, c)) = lt.plane {
                if n.dot(local) - c > PLANE_REJECT_M {
                    continue;
                }
            }
            let (now, then) = (&lt.now, &lt.then);
            let a1 = now.inverse_transform_point(local);
            if !t.shape.contains_local_point(a1) {
                continue;
            }
            let a0 = then.inverse_transform_point(sample.at(deform, true));
            let Some((surface, n)) = surface_point(t.shape, a0, a1) else {
                continue;
            };
            let depth = (surface - a1).dot(n).max(0.0);
            let hold = friction_hold(a1 - a0, n, depth);
            let delta = now.rotation * (n * depth + hold);
            let denom = mixed_inv_mass(deform, sample.points());
            if denom <= 0.0 {
                continue;
            }
            let normal = now.rotation * n;
            for (i, b) in sample.points() {
                if b == 0.0 {
                    continue;
                }
                let share = b / deform.mass(i) / denom;
                let p = deform.positions()[i] + delta * share;
                deform.set_position(i, p);
                hit[i] = Some((k, normal));
            }
            moved = true;
            local += delta;
        }
    }
    // Per target: the normal impulse it gave and where, for one friction
    // impulse (per-point friction impulses, each stopping the sliding on
    // its own, would add up to many times too much).
    friction.clear();
    friction.resize(targets.len(), (0.0, Vec3::ZERO, Vec3::ZERO));
    let mut touching = 0;
    for (i, target) in hit.iter().enumerate() {
        let Some((k, normal)) = *target else {
            continue;
        };
        touching += 1;
        let t = targets[k];
        if t.ground {
            continue;
        }
        let n = motion.rot * normal;
        let push = motion.rot * (before[i] - deform.predicted(i));
        let into = -push.dot(n);
        if into <= 0.0 {
            continue;
        }
        let at = motion.to_world(deform.positions()[i]);
        let impulse = structure_impulse(deform, i, n, into, h, 1.0, motion, None, at);
        motion.apply_impulse(impulse, at);
        let f = &mut friction[k];
        let j = impulse.length();
        *f = (f.0 + j, f.1 + at * j, f.2 + impulse);
    }
    // Coulomb friction against each target, at the contact's centre.
    for &(j_n, moment, sum) in friction.iter() {
        if j_n > 0.0 {
            let at = moment / j_n;
            let impulse = friction_impulse(motion, None, sum.normalize_or_zero(), j_n, at);
            motion.apply_impulse(impulse, at);
        }
    }
    touching
}

/// The impulse with which the structure's push at point `i` (`into`, how
/// far the solve moved the point into what it touches along the outward
/// normal `n`, this substep) drives the body at the world point `at`: the
/// force `m·into/h²` over the substep, times `share`, but never more than
/// sends this point of the body away (from `other`, the other car, or from
/// a static target) as fast as it came in plus what the structure's
/// elastic strain can give back.
#[allow(clippy::too_many_arguments)]
pub(super) fn structure_impulse(
    deform: &Deformable,
    i: usize,
    n: Vec3,
    into: f32,
    h: f32,
    share: f32,
    motion: &Motion,
    other: Option<Motion>,
    at: Vec3,
) -> Vec3 {
    let approach = -relative_velocity(motion, other, at).dot(n);
    let leave = approach.max(0.0) + deform.spring_back(i);
    let most = (approach + leave).max(0.0) / pair_inv_mass(motion, other, n, at);
    n * (share * deform.mass(i) * into / h).min(most)
}

/// Coulomb friction on the body against its sliding at the world point
/// `at` (relative to `other`, the other car, or to a static target) along
/// a contact of normal `n` that gave the normal impulse `j_n`: never more
/// than `μ·j_n`, never beyond stopping the sliding. Without it between
/// cars, two braked cars left leaning on each other slid apart along the
/// contact for seconds.
pub(super) fn friction_impulse(
    motion: &Motion,
    other: Option<Motion>,
    n: Vec3,
    j_n: f32,
    at: Vec3,
) -> Vec3 {
    let v = relative_velocity(motion, other, at);
    let vt = v - n * v.dot(n);
    let speed = vt.length();
    if speed <= 1e-6 {
        return Vec3::ZERO;
    }
    let dir = vt / speed;
    -dir * (speed / pair_inv_mass(motion, other, dir, at)).min(FRICTION * j_n)
}

/// Velocity of the world point `at` on the body relative to `other` (the
/// other car; `None` for a static target).
fn relative_velocity(motion: &Motion, other: Option<Motion>, at: Vec3) -> Vec3 {
    motion.velocity_at(at) - other.map_or(Vec3::ZERO, |m| m.velocity_at(at))
}

/// Inverse effective mass of the body and `other` together along `dir` at
/// the world point `at`.
fn pair_inv_mass(motion: &Motion, other: Option<Motion>, dir: Vec3, at: Vec3) -> f32 {
    motion.inv_effective_mass(dir, at) + other.map_or(0.0, |m| m.inv_effective_mass(dir, at))
}

/// Gauss-Seidel passes over the bottomed points of a substep. One pass let
/// the first point take the whole stop and turn the body about it: at
/// 160 km/h, four bottomed points three of which lie on one side rolled the
/// Fox WRC past 90°.
const BOTTOMING_PASSES: usize = 8;

/// After the deviation clamp: a point held at its largest deviation and
/// still inside a target by more than the slop is crushed solid, so the
/// body itself must stop there (a point inside that is not at its limit is
/// the structure's business: inside another car's convex shape, which spans
/// that car's chin and dents, many are, and stopping them rigidly threw
/// cars over). The body is moved out by the depths (a position correction,
/// which adds no velocity: a deep penetration cannot launch the car) and its
/// approach velocity at the points is removed with rigid impulses, each
/// point's accumulated impulse never pulling, both over
/// [`BOTTOMING_PASSES`] passes so the points share the stop. Against
/// another car both bodies give way: the stop is of their relative approach,
/// shared by their inverse masses (what the other car owes goes to
/// `reactions`).
pub(super) fn resolve_bottoming(
    deform: &Deformable,
    motion: &mut Motion,
    targets: &[&Target<'_>],
    reactions: &mut Vec<Reaction>,
) {
    // (point, target, the target's outward normal there) of every point
    // crushed solid.
    let mut hits: Vec<(usize, usize, Vec3)> = Vec::new();
    for i in 0..deform.len() {
        if !deform.at_clamp(i) {
            continue;
        }
        let world = motion.to_world(deform.positions()[i]);
        for (k, t) in targets.iter().enumerate() {
            if let Some((n, _)) = bottomed(t, world) {
                hits.push((i, k, n));
            }
        }
    }
    if hits.is_empty() {
        return;
    }
    // Another car gives way too: its motion (a copy; what it owes goes to
    // `reactions`) takes its share of every correction, so the stop is of
    // the two cars' approach, not of this car's own velocity against a
    // car held still (which, at 150 km/h each, threw a car 10 m/s
    // upwards off one point crushed solid on a sloping edge).
    let mut others: Vec<Option<Motion>> = targets.iter().map(|t| t.car.map(|(_, m)| m)).collect();
    for _ in 0..BOTTOMING_PASSES {
        for &(i, k, _) in &hits {
            let world = motion.to_world(deform.positions()[i]);
            if let Some((n, depth)) = bottomed(targets[k], world) {
                let w = pair_inv_mass(motion, others[k], n, world);
                motion.apply_displacement(n * ((depth - SLOP_M) / w), world);
            }
        }
    }
    let mut total = vec![0.0f32; hits.len()];
    for _ in 0..BOTTOMING_PASSES {
        for (&(i, k, n), acc) in hits.iter().zip(total.iter_mut()) {
            let world = motion.to_world(deform.positions()[i]);
            let vn = relative_velocity(motion, others[k], world).dot(n);
            let w = pair_inv_mass(motion, others[k], n, world);
            let next = (*acc - vn / w).max(0.0);
            let dj = next - *acc;
            *acc = next;
            if dj != 0.0 {
                motion.apply_impulse(n * dj, world);
                if let Some(o) = &mut others[k] {
                    o.apply_impulse(-n * dj, world);
                }
            }
        }
    }
    for (&(i, k, n), &acc) in hits.iter().zip(&total) {
        if let (Some((car, _)), true) = (targets[k].car, acc > 0.0) {
            reactions.push(Reaction {
                car,
                impulse: -n * acc,
                at: motion.to_world(deform.positions()[i]),
            });
        }
    }
}

/// The outward normal and depth of a world point inside `t` by more than
/// the slop.
fn bottomed(t: &Target<'_>, world: Vec3) -> Option<(Vec3, f32)> {
    if world.cmplt(t.min).any() || world.cmpgt(t.max).any() {
        return None;
    }
    let proj = t.shape.project_point(&t.pose, world, false);
    let out = proj.point - world;
    let depth = out.length();
    (proj.is_inside && depth >= SLOP_M).then(|| (out / depth, depth))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests unwrap what they set up
    use super::*;
    use crate::mesh::default_car;
    use crate::scenario::{crash_model, CrashConfig};
    use glam::Quat;
    use parry3d::shape::HalfSpace;

    /// The default car's front pressed 15 cm into a rigid wall at 20 m/s
    /// (every point crushed solid there): the bottoming stops the car at
    /// its four points in the wall at once, neither bouncing nor spinning
    /// (8 passes: the body keeps 0.18 m/s backwards, 1.1 rad/s, every point
    /// within 0.6 m/s of rest along the wall's normal). One pass, the first
    /// point taking the stop and the next ones turning the body about it,
    /// threw the car back at 1.9 m/s, yawing at 6.0 rad/s, one point leaving
    /// the wall at 6.7 m/s.
    #[test]
    fn bottomed_points_share_the_stop() {
        const DEPTH: f32 = 0.15;
        let cfg = CrashConfig::default();
        let model = crash_model(&default_car(), &cfg).unwrap();
        let mut deform =
            Deformable::new(&model.control, &model.materials, &model.table, &cfg.sim).unwrap();
        let front = deform.positions()[..deform.len()]
            .iter()
            .fold(f32::NEG_INFINITY, |m, p| m.max(p.x));
        let mut motion = Motion {
            pos: Vec3::ZERO,
            rot: Quat::IDENTITY,
            lin: Vec3::new(20.0, 0.0, 0.0),
            ang: Vec3::ZERO,
            inv_mass: 1.0 / model.mass_kg,
            inv_inertia: model.principal_inertia().recip(),
        };
        let wall = HalfSpace::new(-Vec3::X);
        let pose = Pose::from_translation(Vec3::new(front - DEPTH, 0.0, 0.0));
        let target = Target {
            shape: &wall,
            pose,
            prev_pose: pose,
            min: Vec3::new(front - DEPTH, f32::MIN, f32::MIN),
            max: Vec3::MAX,
            car: None,
            ground: false,
        };
        let inside: Vec<usize> = (0..deform.len())
            .filter(|&i| deform.positions()[i].x > front - DEPTH + SLOP_M)
            .collect();
        assert!(inside.len() >= 3, "{} points in the wall", inside.len());
        // Crushed solid: held at their (here zero) largest deviation.
        for &i in &inside {
            deform.set_max_deviation(i, 0.0);
        }
        resolve_bottoming(&deform, &mut motion, &[&target], &mut Vec::new());
        for &i in &inside {
            let v = motion.velocity_at(motion.to_world(deform.positions()[i])).x;
            assert!(
                v.abs() < 1.0,
                "point {i} moves at {v:.2} m/s along the wall's normal"
            );
        }
        assert!(
            motion.lin.x.abs() < 0.5 && motion.ang.length() < 2.0,
            "the body leaves at {:.2} m/s, spinning at {:.2} rad/s",
            motion.lin.x,
            motion.ang.length()
        );
    }
}
