//! Geometric validation: zero-area triangles and degenerate (volume-less)
//! meshes.
//!
//! Policy for zero-area triangles: a triangle that repeats a vertex index,
//! or whose (doubled) area `|(b - a) x (c - a)|` is at most
//! [`ZERO_AREA_EPS`] (or not finite), is **dropped** silently, keeping the
//! order of the others. Such triangles are common in exported meshes
//! (welded seams, collapsed strips) and carry no surface, so refusing the
//! whole file would be unhelpful; they also contribute nothing to normals.
//! Vertices are never dropped (skinning deforms every vertex), so vertex
//! indices stay stable. A mesh left with no triangles is refused as
//! [`Degeneracy::ZeroAreaTriangles`].
//!
//! A mesh is degenerate when all its vertices lie within
//! [`FLAT_TOLERANCE_M`] of a point, a line or a plane, when parry3d cannot
//! build its convex hull, or when that hull has almost no volume.

use glam::{DVec3, Vec3};

use super::error::Degeneracy;
use super::normals::face_normal;

/// Vertices within this distance (metres) of a common plane make a flat mesh.
pub const FLAT_TOLERANCE_M: f32 = 1e-4;

/// Largest doubled triangle area (square metres) still counted as zero.
pub const ZERO_AREA_EPS: f32 = 1e-12;

/// Triangles without a repeated index and with non-zero, finite area, in
/// their original order. Indices must already be in range.
pub(super) fn drop_zero_area(positions: &[Vec3], triangles: Vec<[u32; 3]>) -> Vec<[u32; 3]> {
    let keep = |t: &[u32; 3]| {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return false;
        }
        let n = face_normal(positions, *t);
        let len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
        len2.is_finite() && len2 > ZERO_AREA_EPS * ZERO_AREA_EPS
    };
    if triangles.iter().all(keep) {
        return triangles;
    }
    triangles.into_iter().filter(keep).collect()
}

/// Checks that the (finite) positions span a volume. `positions` must not
/// be empty.
pub(super) fn check_volume(positions: &[Vec3]) -> Result<(), Degeneracy> {
    let eps = f64::from(FLAT_TOLERANCE_M);
    let p: Vec<DVec3> = positions.iter().map(|v| v.as_dvec3()).collect();
    let Some(&p0) = p.first() else {
        return Err(Degeneracy::Point { extent: 0.0 });
    };
    // Farthest vertex from p0.
    let (p1, extent) = farthest(&p, |q| (q - p0).length());
    if extent < eps {
        return Err(Degeneracy::Point {
            extent: extent as f32,
        });
    }
    // Farthest vertex from the line p0-p1.
    let axis = (p1 - p0) / extent;
    let (p2, distance) = farthest(&p, |q| {
        let d = q - p0;
        (d - axis * d.dot(axis)).length()
    });
    if distance < eps {
        return Err(Degeneracy::Collinear {
            distance: distance as f32,
        });
    }
    // Thickness along the normal of the plane p0, p1, p2.
    let normal = (p1 - p0).cross(p2 - p0).normalize_or_zero();
    let (lo, hi) = p
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            let h = (*q - p0).dot(normal);
            (lo.min(h), hi.max(h))
        });
    let thickness = hi - lo;
    if thickness.is_nan() || thickness < eps {
        return Err(Degeneracy::Flat {
            thickness: thickness as f32,
        });
    }
    // Convex hull (parry3d); its failure means degenerate input for it.
    let (hull_points, hull_triangles) = parry3d::transformation::try_convex_hull(positions)
        .map_err(|e| Degeneracy::HullFailed(e.to_string()))?;
    let volume = hull_volume(&hull_points, &hull_triangles);
    // A solid of extent L that is nowhere thicker than the tolerance holds
    // at most about eps * L^2 of volume; require more than a sixth of that.
    let min_volume = eps * extent * extent / 6.0;
    if volume.is_nan() || volume <= min_volume {
        return Err(Degeneracy::ZeroVolume {
            volume: volume as f32,
        });
    }
    Ok(())
}

/// The point maximising `f` (the first one on ties) and that maximum.
fn farthest(p: &[DVec3], f: impl Fn(DVec3) -> f64) -> (DVec3, f64) {
    let mut best = (p.first().copied().unwrap_or(DVec3::ZERO), 0.0);
    for &q in p {
        let d = f(q);
        if d > best.1 {
            best = (q, d);
        }
    }
    best
}

/// Volume enclosed by a closed triangle mesh (absolute value), in f64.
fn hull_volume(points: &[Vec3], triangles: &[[u32; 3]]) -> f64 {
    let Some(origin) = points.first().map(|v| v.as_dvec3()) else {
        return 0.0;
    };
    let get = |i: u32| points.get(i as usize).map_or(origin, |v| v.as_dvec3()) - origin;
    let six_v: f64 = triangles
        .iter()
        .map(|t| get(t[0]).dot(get(t[1]).cross(get(t[2]))))
        .sum();
    (six_v / 6.0).abs()
}
