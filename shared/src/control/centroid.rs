//! The hull's volume centroid (the rigid core).

use glam::Vec3;

use super::tetra::signed_volume;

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
        let v = signed_volume(o, a, b, c);
        vol += v;
        acc += (o.as_dvec3() + a.as_dvec3() + b.as_dvec3() + c.as_dvec3()) * (v / 4.0);
    }
    (vol.abs() > 1e-9).then(|| (acc / vol).as_vec3())
}
