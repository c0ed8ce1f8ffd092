//! Mass distribution from tetrahedra (paper Fig. 6): each surface triangle
//! and the core form a tetrahedron; its share of the car's mass goes to the
//! triangle's three corners in equal parts.

use glam::Vec3;

/// Signed volume of the tetrahedron (o, a, b, c), scalar ops in fixed order.
fn tet_volume(o: Vec3, a: Vec3, b: Vec3, c: Vec3) -> f64 {
    let (a, b, c) = ((a - o).as_dvec3(), (b - o).as_dvec3(), (c - o).as_dvec3());
    let det = a.x * (b.y * c.z - b.z * c.y) - a.y * (b.x * c.z - b.z * c.x)
        + a.z * (b.x * c.y - b.y * c.x);
    det / 6.0
}

/// Volume centroid of a closed triangulated hull, or `None` for zero volume.
pub(super) fn hull_centroid(points: &[Vec3], triangles: &[[u32; 3]]) -> Option<Vec3> {
    let n = points.len() as f64;
    let mean = points
        .iter()
        .fold(glam::DVec3::ZERO, |s, p| s + p.as_dvec3())
        / n;
    let o = mean.as_vec3();
    let (mut vol, mut acc) = (0.0f64, glam::DVec3::ZERO);
    for t in triangles {
        let [a, b, c] = t.map(|i| points[i as usize]);
        let v = tet_volume(o, a, b, c);
        vol += v;
        acc += (o.as_dvec3() + a.as_dvec3() + b.as_dvec3() + c.as_dvec3()) * (v / 4.0);
    }
    (vol.abs() > 1e-9).then(|| (acc / vol).as_vec3())
}

/// Per-point masses summing to `total_kg`.
pub(super) fn point_masses(
    points: &[Vec3],
    triangles: &[[u32; 3]],
    core: Vec3,
    total_kg: f32,
) -> Vec<f32> {
    let mut share = vec![0.0f64; points.len()];
    let mut sum = 0.0f64;
    for t in triangles {
        let [a, b, c] = t.map(|i| points[i as usize]);
        let v = tet_volume(core, a, b, c).abs();
        for &i in t {
            share[i as usize] += v / 3.0;
        }
        sum += v;
    }
    // A point no triangle reaches (never for a closed triangulation) still
    // needs a finite mass: give every point a small floor.
    let floor = sum / points.len() as f64 * 0.05;
    let total: f64 = share.iter().map(|s| s.max(floor)).sum();
    share
        .iter()
        .map(|s| (s.max(floor) / total * f64::from(total_kg)) as f32)
        .collect()
}
