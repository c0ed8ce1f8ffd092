//! The volume elements of a control mesh: every surface triangle and its
//! copy on the rigid inner layer bound a prism, split into three
//! tetrahedra. Surface point `i` has index `i`, its inner copy `n + i`.
//!
//! The split follows the vertex order (each quad side is cut from its
//! lower-index surface corner to its higher-index inner corner), so
//! neighbouring prisms share their cuts: the tetrahedra fill the shell
//! between the surface and the inner layer with no gap or overlap. Each
//! tetrahedron is ordered to have a positive volume.

use glam::Vec3;

/// Where the rigid inner layer lies, as a fraction of each surface point's
/// distance from the core. The shell between it and the surface is the
/// deformable structure (deepest at the car's ends, thinnest at its sides
/// and roof, as crumple zones and the passenger cell are).
pub const INNER_LAYER_SCALE: f32 = 0.3;

/// The inner layer: each surface point moved towards the core.
pub(super) fn inner_layer(rest: &[Vec3], core: Vec3) -> Vec<Vec3> {
    rest.iter()
        .map(|p| core + (*p - core) * INNER_LAYER_SCALE)
        .collect()
}

/// Signed volume of the tetrahedron (a, b, c, d), in f64.
pub(super) fn signed_volume(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> f64 {
    let (u, v, w) = ((b - a).as_dvec3(), (c - a).as_dvec3(), (d - a).as_dvec3());
    u.dot(v.cross(w)) / 6.0
}

/// The shell's tetrahedra over `triangles` of `n` surface points, with the
/// positions of all `2n` nodes (surface, then inner) in `nodes`, and the
/// prism (triangle index) each one splits.
pub(super) fn tetrahedra(
    triangles: &[[u32; 3]],
    n: u32,
    nodes: &[Vec3],
) -> (Vec<[u32; 4]>, Vec<u32>) {
    let mut out = Vec::with_capacity(triangles.len() * 3);
    let mut prism = Vec::with_capacity(triangles.len() * 3);
    for (k, t) in triangles.iter().enumerate() {
        let mut s = *t;
        s.sort_unstable();
        let [a, b, c] = s;
        let (a2, b2, c2) = (a + n, b + n, c + n);
        for tet in [[a, b, c, c2], [a, b, b2, c2], [a, a2, b2, c2]] {
            let [p, q, r, w] = tet.map(|i| nodes[i as usize]);
            let v = signed_volume(p, q, r, w);
            if v.abs() < 1e-12 {
                continue;
            }
            out.push(if v > 0.0 {
                tet
            } else {
                [tet[0], tet[2], tet[1], tet[3]]
            });
            prism.push(k as u32);
        }
    }
    (out, prism)
}

/// Mass of every surface point: the shell's density (`total_kg` over its
/// volume) times each tetrahedron's volume, shared equally by the three
/// surface corners of its prism (the inner layer is rigid and carries
/// none). Sharing it by the prism, not by the tetrahedron's own surface
/// corners, keeps the masses independent of how the prism is split (the
/// split gives one corner a tetrahedron with no other surface node): at
/// N = 1000 the heaviest point is 12-16× the lightest on every car, not
/// 16-24×, and the stiffest element, a heavy one on a light point, is
/// 9-14 % slower (fewer substeps). Returns the point masses and each
/// tetrahedron's mass.
pub(super) fn masses(
    tets: &[[u32; 4]],
    prism: &[u32],
    triangles: &[[u32; 3]],
    nodes: &[Vec3],
    total_kg: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = nodes.len() / 2;
    let vols: Vec<f64> = tets
        .iter()
        .map(|t| {
            let [a, b, c, d] = t.map(|i| nodes[i as usize]);
            signed_volume(a, b, c, d).abs()
        })
        .collect();
    let total_vol: f64 = vols.iter().sum();
    let rho = f64::from(total_kg) / total_vol.max(1e-12);
    let mut point = vec![0.0f64; n];
    for (&k, v) in prism.iter().zip(&vols) {
        for &i in &triangles[k as usize] {
            point[i as usize] += rho * v / 3.0;
        }
    }
    // A point that no element reaches still needs a finite mass.
    let floor = f64::from(total_kg) / n as f64 * 0.02;
    let sum: f64 = point.iter().map(|m| m.max(floor)).sum();
    let scale = f64::from(total_kg) / sum;
    (
        point
            .iter()
            .map(|m| (m.max(floor) * scale) as f32)
            .collect(),
        vols.iter().map(|v| (rho * v * scale) as f32).collect(),
    )
}
