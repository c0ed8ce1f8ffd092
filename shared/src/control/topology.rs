//! Surface triangulation and constraint topology of the control points.
//!
//! The chosen points lie on a convex surface around the core, so seen from
//! the core each has its own direction. The convex hull of those unit
//! directions triangulates *all* points (points on a sphere are all extreme),
//! where the hull of the points themselves would drop coplanar ones. The
//! radial map keeps the winding outward.

use std::collections::BTreeMap;

use glam::Vec3;

use super::error::ControlError;

/// Triangulates the points as seen from `core`. Points the triangulation
/// misses (directions closer than float precision) are reported by
/// [`edges`], which ties them to their neighbours.
pub(super) fn triangulate(points: &[Vec3], core: Vec3) -> Result<Vec<[u32; 3]>, ControlError> {
    let dirs: Vec<Vec3> = points
        .iter()
        .map(|p| (*p - core).normalize_or_zero())
        .collect();
    let (hull, tris) = parry3d::transformation::try_convex_hull(&dirs)
        .map_err(|e| ControlError::Hull(format!("control triangulation: {e:?}")))?;
    let index: BTreeMap<[u32; 3], u32> = dirs
        .iter()
        .enumerate()
        .map(|(i, d)| (d.to_array().map(f32::to_bits), i as u32))
        .collect();
    let map = |v: u32| {
        index
            .get(&hull[v as usize].to_array().map(f32::to_bits))
            .copied()
    };
    tris.iter()
        .map(|t| match (map(t[0]), map(t[1]), map(t[2])) {
            (Some(a), Some(b), Some(c)) => Ok([a, b, c]),
            _ => Err(ControlError::Hull("triangulation invented a point".into())),
        })
        .collect()
}

/// Unique edges of the triangles, plus edges from any point that no triangle
/// uses to its three nearest triangulated points; `(a, b)` with `a < b`,
/// ascending.
pub(super) fn edges(triangles: &[[u32; 3]], points: &[Vec3]) -> Vec<[u32; 2]> {
    let mut set = std::collections::BTreeSet::new();
    let mut used = vec![false; points.len()];
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            set.insert([a.min(b), a.max(b)]);
            used[a as usize] = true;
        }
    }
    for (i, p) in points.iter().enumerate() {
        if used[i] {
            continue;
        }
        let mut near: Vec<(f32, u32)> = (0..points.len())
            .filter(|&j| used[j])
            .map(|j| (p.distance_squared(points[j]), j as u32))
            .collect();
        near.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        for &(_, j) in near.iter().take(3) {
            let i = i as u32;
            set.insert([i.min(j), i.max(j)]);
        }
    }
    set.into_iter().collect()
}
