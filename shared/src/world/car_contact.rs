//! Contacts between two cars' control meshes, inside one substep.
//!
//! Two deforming structures meet where their control points are now, at
//! the other car's real (dented) surface: its control triangles over its
//! current points, not its collision hull (refreshed every few ticks, it
//! stands proud of the crush) nor the convex shape over its points (which
//! spans every dent). A sample that crossed one of the other car's
//! triangles inwards on its way this substep goes back to where it crossed;
//! one inside otherwise (inside already, or in where the surface folded) is
//! found with the convex shape over the other car's current points, whose
//! entry or nearest point gives the direction out and the real surface
//! along it the depth. Either way the sample goes back *together with* the
//! triangle under it: the overlap is shared by inverse mass, the sample's
//! corners by their barycentric weights and the triangle's corners by
//! theirs, as XPBD shares a contact between two dynamic particles. So each
//! structure is pushed where the other presses it: a car struck in its flat
//! side dents there although none of its own samples lies inside the
//! striker's narrow nose, and two dented fronts meet where they are, not
//! where the convex shape spanning their dents would put them (which made
//! the car-car crush grow with the level of detail: 1.17 and 1.31 times the
//! wall's at N = 250 and 1000 on the default car, against 1.09 and 1.13).
//! The pair is resolved one way (A's samples against B), then the other way
//! against A as the first pass left it, the order alternating from substep
//! to substep so neither car always goes first.
//!
//! The bodies then feel the force between the two structures once per
//! touching point: half of what each structure exerts at its touching
//! points (`m·Δx_solve/h²`, into the other car), equal and opposite on the
//! two bodies. Between two identical cars head-on the two halves are each
//! car's own push, so each car stops as it does against a rigid wall. The
//! impulse at a point is capped as against a wall (module `contact`), and
//! Coulomb friction holds back both the samples' slip and the bodies'
//! sliding along the contact.
//!
//! Not here: static obstacles and the ground (module `contact`), and points
//! crushed solid (the bottoming pass, which meets the other car as a rigid
//! shape).

use glam::Vec3;
use parry3d::shape::{ConvexPolyhedron, SharedShape};

use super::contact::{
    friction_hold, friction_impulse, mixed_inv_mass, structure_impulse, surface_point,
    ContactSample,
};
use super::motion::Motion;
use crate::solver::Deformable;

/// One car of a pair, in one substep.
pub(super) struct PairCar<'a> {
    /// Its structure (after this substep's solve).
    pub(super) deform: &'a mut Deformable,
    /// Where its contacts are tested.
    pub(super) samples: &'a [ContactSample],
    /// Its control triangles (the surface the other car's samples meet).
    pub(super) triangles: &'a [[u32; 3]],
    /// Its body's motion at the substep's start.
    pub(super) start: Motion,
    /// Its body's motion now.
    pub(super) motion: &'a mut Motion,
}

/// Buffers [`resolve_pair`] keeps from one call to the next.
#[derive(Default)]
pub(super) struct PairScratch {
    /// Per car: its points where the solve left them.
    solved: [Vec<Vec3>; 2],
    /// Per car and point: the unit direction, world frame, from the other
    /// car towards this point, if the point touches the other car.
    hit: [Vec<Option<Vec3>>; 2],
    /// The target car's triangles near the sampled car (one pass).
    near: Vec<u32>,
}

/// How far beyond the overlap of the two cars' boxes a triangle of the
/// other car is still searched for where a sample inside leaves it, m
/// (far more than a substep's overlap, which every substep resolves).
const NEAR_MARGIN_M: f32 = 0.25;

/// A car's convex shape at its current control points: the control mesh's
/// own triangles over them (its hull at rest, so no hull is computed;
/// parry's queries on it use only the points' support map, so a dented, no
/// longer convex, triangulation is still met as the points' convex hull),
/// or the points' hull if parry refuses that mesh.
pub(super) fn live_shape(deform: &Deformable, triangles: &[[u32; 3]]) -> Option<SharedShape> {
    ConvexPolyhedron::from_convex_mesh(deform.positions().to_vec(), triangles)
        .or_else(|| ConvexPolyhedron::from_convex_hull(deform.positions()))
        .map(SharedShape::new)
}

/// Resolves the contacts between two cars in one substep (see the module
/// docs); `b_first` runs B's samples against A first. Returns how many
/// points of each car touch the other.
pub(super) fn resolve_pair<'a>(
    mut a: PairCar<'a>,
    mut b: PairCar<'a>,
    h: f32,
    b_first: bool,
    scratch: &mut PairScratch,
) -> [u32; 2] {
    let PairScratch { solved, hit, near } = scratch;
    for (k, car) in [&a, &b].into_iter().enumerate() {
        solved[k].clear();
        solved[k].extend_from_slice(car.deform.positions());
        hit[k].clear();
        hit[k].resize(car.deform.len(), None);
    }
    let [hit_a, hit_b] = hit;
    if b_first {
        one_way(&mut b, &mut a, hit_b, hit_a, near);
        one_way(&mut a, &mut b, hit_a, hit_b, near);
    } else {
        one_way(&mut a, &mut b, hit_a, hit_b, near);
        one_way(&mut b, &mut a, hit_b, hit_a, near);
    }
    push_bodies(&mut a, &mut b, [&solved[0], &solved[1]], [hit_a, hit_b], h)
}

/// `src`'s samples against `dst`'s current surface: each sample inside, and
/// `dst`'s triangle under it, moved apart by the overlap (shared by inverse
/// mass) and held back by friction.
fn one_way(
    src: &mut PairCar<'_>,
    dst: &mut PairCar<'_>,
    hit_src: &mut [Option<Vec3>],
    hit_dst: &mut [Option<Vec3>],
    near: &mut Vec<u32>,
) {
    let (now, then) = (dst.motion.pose(), dst.start.pose());
    // `src`'s box in `dst`'s frame, and the triangles of `dst` near where
    // it overlaps `dst`'s own box: every sample inside lies in both, and
    // leaves `dst` within `NEAR_MARGIN_M` of their overlap.
    let (lo, hi) = crate::mesh::bounds(src.deform.positions());
    let corners = (0..8).map(|c| {
        let pick = |bit: u32, l: f32, h: f32| if c & bit == 0 { l } else { h };
        let p = Vec3::new(
            pick(1, lo.x, hi.x),
            pick(2, lo.y, hi.y),
            pick(4, lo.z, hi.z),
        );
        now.inverse_transform_point(src.motion.to_world(p))
    });
    let (slo, shi) = corners.fold((Vec3::MAX, Vec3::MIN), |(l, h), p| (l.min(p), h.max(p)));
    let (dlo, dhi) = crate::mesh::bounds(dst.deform.positions());
    let (olo, ohi) = (slo.max(dlo), shi.min(dhi));
    if olo.cmpgt(ohi).any() {
        return;
    }
    let (blo, bhi) = (olo - NEAR_MARGIN_M, ohi + NEAR_MARGIN_M);
    let pos = dst.deform.positions();
    near.clear();
    near.extend((0..dst.triangles.len() as u32).filter(|&t| {
        let [i, j, k] = dst.triangles[t as usize].map(|i| pos[i as usize]);
        let (tlo, thi) = (i.min(j).min(k), i.max(j).max(k));
        tlo.cmple(bhi).all() && thi.cmpge(blo).all()
    }));
    if near.is_empty() {
        return;
    }
    // `dst`'s convex shape, built the first time a sample needs it.
    let mut hull: Option<Option<SharedShape>> = None;
    // Out of `dst` towards `src`.
    let towards = now
        .inverse_transform_point(src.motion.pos)
        .try_normalize()
        .unwrap_or(Vec3::X);
    // `dst`'s frame to `src`'s.
    let to_src = src.motion.rot.inverse() * dst.motion.rot;
    for sample in src.samples {
        let local = sample.at(src.deform, false);
        let a1 = now.inverse_transform_point(src.motion.to_world(local));
        if a1.cmplt(olo).any() || a1.cmpgt(ohi).any() {
            continue;
        }
        let a0 = then.inverse_transform_point(src.start.to_world(sample.at(src.deform, true)));
        let Some((n, depth, tri, bary)) = (entered(dst, near, a0, a1)).or_else(|| {
            // Most samples inside the convex shape after a crush are in
            // the gap of a dent it spans: a ray towards `src` that leaves
            // by no triangle of `dst` rules them out without the shape.
            let (.., normal) = first_crossing(
                dst.deform.positions(),
                dst.triangles,
                near,
                a1,
                towards,
                f32::MAX,
            )?;
            if normal.dot(towards) <= 0.0 {
                return None;
            }
            let shape = hull.get_or_insert_with(|| live_shape(dst.deform, dst.triangles));
            inside_hull(dst, near, shape.as_ref()?, a0, a1)
        }) else {
            continue;
        };
        // The whole correction, in `dst`'s frame, moving the sample out.
        let delta = n * depth + friction_hold(a1 - a0, n, depth);
        let w_src = mixed_inv_mass(src.deform, sample.points());
        let corners = tri.map(|i| i as usize);
        let w_dst = mixed_inv_mass(dst.deform, corners.into_iter().zip(bary));
        if w_src <= 0.0 || w_dst <= 0.0 {
            continue;
        }
        let share = w_src / (w_src + w_dst);
        let away = dst.motion.rot * n;
        let d_src = to_src * (delta * share);
        for (i, b) in sample.points() {
            if b > 0.0 {
                let p = src.deform.positions()[i] + d_src * (b / src.deform.mass(i) / w_src);
                src.deform.set_position(i, p);
                hit_src[i] = Some(away);
            }
        }
        let d_dst = delta * (1.0 - share);
        for (&j, b) in corners.iter().zip(bary) {
            if b > 0.0 {
                let p = dst.deform.positions()[j] - d_dst * (b / dst.deform.mass(j) / w_dst);
                dst.deform.set_position(j, p);
                hit_dst[j] = Some(-away);
            }
        }
    }
}

/// A contact of a sample with `dst`: the outward normal there, the depth
/// along it, the triangle of `dst` under the sample and the barycentric
/// weights on it.
type Under = (Vec3, f32, [u32; 3], [f32; 3]);

/// A sample that crossed `dst`'s surface (inwards) on its way from `a0` to
/// `a1` in this substep (`dst`'s frame): where it crossed. Most contacts
/// of a crash are these (every substep puts the sample back on the surface
/// and the cars' approach takes it in again), and finding them needs only
/// the triangles near the overlap.
fn entered(dst: &PairCar<'_>, near: &[u32], a0: Vec3, a1: Vec3) -> Option<Under> {
    let path = a1 - a0;
    let len = path.length();
    let back = -path.try_normalize()?;
    let (dist, tri, bary, normal) =
        first_crossing(dst.deform.positions(), dst.triangles, near, a1, back, len)?;
    let n = normal.try_normalize()?;
    (n.dot(back) > 0.0).then(|| (n, dist * n.dot(back), tri, bary))
}

/// A sample inside `dst`'s convex `hull` at `a1` that did not just cross
/// its surface (it was inside already, or entered where the hull spans a
/// dent): the hull's entry point or nearest surface point gives the
/// normal, and `dst`'s real surface along it the depth, if the sample is
/// inside that surface (not in the gap of a dent).
fn inside_hull(
    dst: &PairCar<'_>,
    near: &[u32],
    hull: &SharedShape,
    a0: Vec3,
    a1: Vec3,
) -> Option<Under> {
    if !hull.contains_local_point(a1) {
        return None;
    }
    let (surface, n) = surface_point(hull.as_ref(), a0, a1)?;
    let hull_depth = (surface - a1).dot(n);
    if hull_depth <= 0.0 {
        return None;
    }
    let reach = hull_depth * 1.01 + 1e-4;
    let (dist, tri, bary, normal) =
        first_crossing(dst.deform.positions(), dst.triangles, near, a1, n, reach)?;
    (normal.dot(n) > 0.0).then_some((n, dist, tri, bary))
}

/// The first of `near` (triangles of `triangles` over the points `pos`)
/// that the ray from `p` along the unit `dir` crosses within `reach`
/// (Möller-Trumbore): the distance, the triangle, the crossing's
/// barycentric weights on it and its (unnormalised) outward normal.
fn first_crossing(
    pos: &[Vec3],
    triangles: &[[u32; 3]],
    near: &[u32],
    p: Vec3,
    dir: Vec3,
    reach: f32,
) -> Option<(f32, [u32; 3], [f32; 3], Vec3)> {
    let mut best: Option<(f32, [u32; 3], [f32; 3], Vec3)> = None;
    for &t in near {
        let tri = triangles[t as usize];
        let [a, b, c] = tri.map(|i| pos[i as usize]);
        let (e1, e2) = (b - a, c - a);
        let q = dir.cross(e2);
        let det = e1.dot(q);
        if det.abs() < 1e-12 {
            continue;
        }
        let inv = 1.0 / det;
        let s = p - a;
        let u = s.dot(q) * inv;
        if !(0.0..=1.0).contains(&u) {
            continue;
        }
        let r = s.cross(e1);
        let v = dir.dot(r) * inv;
        if v < 0.0 || u + v > 1.0 {
            continue;
        }
        let dist = e2.dot(r) * inv;
        if dist < 0.0 || dist > reach || best.is_some_and(|(d, ..)| d <= dist) {
            continue;
        }
        best = Some((dist, tri, [1.0 - u - v, u, v], e1.cross(e2)));
    }
    best
}

/// The bodies' share of the contact: at every touching point of either car,
/// half the push of that car's structure towards the other, capped as
/// against a wall, on both bodies (equal and opposite), then one Coulomb
/// friction impulse against their sliding. Returns the touching points per
/// car.
fn push_bodies<'a>(
    a: &mut PairCar<'a>,
    b: &mut PairCar<'a>,
    solved: [&[Vec3]; 2],
    hit: [&[Option<Vec3>]; 2],
    h: f32,
) -> [u32; 2] {
    let mut touching = [0u32; 2];
    // The normal impulse on A's body (sum, moment, magnitude).
    let (mut sum, mut moment, mut j_n) = (Vec3::ZERO, Vec3::ZERO, 0.0f32);
    for k in 0..2 {
        let (me, other) = if k == 0 {
            (&mut *a, &mut *b)
        } else {
            (&mut *b, &mut *a)
        };
        for (i, dir) in hit[k].iter().enumerate() {
            let Some(u) = *dir else {
                continue;
            };
            touching[k] += 1;
            let push = me.motion.rot * (solved[k][i] - me.deform.predicted(i));
            let into = -push.dot(u);
            if into <= 0.0 {
                continue;
            }
            let at = me.motion.to_world(me.deform.positions()[i]);
            let them = Some(*other.motion);
            let impulse = structure_impulse(me.deform, i, u, into, h, 0.5, me.motion, them, at);
            me.motion.apply_impulse(impulse, at);
            other.motion.apply_impulse(-impulse, at);
            let on_a = if k == 0 { impulse } else { -impulse };
            let j = impulse.length();
            (sum, moment, j_n) = (sum + on_a, moment + at * j, j_n + j);
        }
    }
    if j_n > 0.0 {
        let at = moment / j_n;
        let n = sum.normalize_or_zero();
        let impulse = friction_impulse(a.motion, Some(*b.motion), n, j_n, at);
        a.motion.apply_impulse(impulse, at);
        b.motion.apply_impulse(-impulse, at);
    }
    touching
}
