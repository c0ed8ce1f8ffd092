//! Level of detail: choose exactly N control points on the convex hull.
//!
//! Farthest-point sampling over the hull vertices and a deterministic
//! low-discrepancy set of points on the hull's triangles (the first pick is
//! the vertex farthest from the core), so the points are evenly spread over
//! the surface: clustered hull vertices (a mirror, a spoiler edge) do not
//! all become control points.
//! Ties always go to the lower index, so the choice is reproducible bit for
//! bit.

use glam::Vec3;

/// Candidate surface samples per point requested.
const SAMPLES_PER_POINT: usize = 8;

/// Picks `n` points spread evenly over the hull's surface: farthest-point
/// sampling over the hull vertices and a dense set of surface samples,
/// starting from the vertex farthest from the core (an extreme of the car).
/// Sampling the
/// surface rather than only the vertices keeps the points' spacing, and so
/// the masses they carry, even at every level of detail.
pub(super) fn select_points(
    hull: &[Vec3],
    triangles: &[[u32; 3]],
    core: Vec3,
    n: usize,
) -> Vec<Vec3> {
    let samples = surface_samples(hull, triangles, n * SAMPLES_PER_POINT);
    let mut candidates = hull.to_vec();
    candidates.extend(samples);
    let first = argmax(hull.iter().map(|p| p.distance_squared(core)));
    farthest_point_sampling(&candidates, vec![first], n)
        .into_iter()
        .map(|i| candidates[i])
        .collect()
}

/// Index of the largest value; the lowest index wins ties.
fn argmax(values: impl Iterator<Item = f32>) -> usize {
    let mut best = (0, f32::NEG_INFINITY);
    for (i, v) in values.enumerate() {
        if v > best.1 {
            best = (i, v);
        }
    }
    best.0
}

/// Greedy farthest-point sampling starting from `chosen`, until `n` indices.
fn farthest_point_sampling(points: &[Vec3], mut chosen: Vec<usize>, n: usize) -> Vec<usize> {
    let mut nearest = vec![f32::INFINITY; points.len()];
    for &c in &chosen {
        update_nearest(points, &mut nearest, points[c]);
    }
    while chosen.len() < n.min(points.len()) {
        let next = argmax(nearest.iter().copied());
        chosen.push(next);
        update_nearest(points, &mut nearest, points[next]);
    }
    chosen
}

fn update_nearest(points: &[Vec3], nearest: &mut [f32], picked: Vec3) {
    for (d, p) in nearest.iter_mut().zip(points) {
        *d = d.min(p.distance_squared(picked));
    }
}

/// About `count` points spread over the triangles in proportion to their area,
/// placed by the R2 low-discrepancy sequence folded into each triangle.
fn surface_samples(points: &[Vec3], triangles: &[[u32; 3]], count: usize) -> Vec<Vec3> {
    let areas: Vec<f64> = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| points[i as usize].as_dvec3());
            0.5 * (b - a).cross(c - a).length()
        })
        .collect();
    let total: f64 = areas.iter().sum();
    // R2 sequence constants (plastic number).
    const G: f64 = 1.324_717_957_244_746;
    let (a1, a2) = (1.0 / G, 1.0 / (G * G));
    let mut out = Vec::with_capacity(count + triangles.len());
    for (t, area) in triangles.iter().zip(&areas) {
        let k = (area / total * count as f64).round() as usize;
        let [a, b, c] = t.map(|i| points[i as usize].as_dvec3());
        for s in 0..k {
            let mut u = (0.5 + a1 * (s + 1) as f64).fract();
            let mut v = (0.5 + a2 * (s + 1) as f64).fract();
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            out.push((a + (b - a) * u + (c - a) * v).as_vec3());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let pts: Vec<Vec3> = (0..8)
            .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
            .collect();
        parry3d::transformation::try_convex_hull(&pts).unwrap()
    }

    #[test]
    fn picks_exactly_n_distinct_points() {
        let (h, t) = cube();
        for n in [4, 8, 30, 200] {
            let p = select_points(&h, &t, Vec3::splat(0.5), n);
            assert_eq!(p.len(), n);
            for i in 0..n {
                for j in 0..i {
                    assert!(p[i].distance(p[j]) > 1e-4, "n={n}: {i} and {j} coincide");
                }
            }
        }
    }
}
