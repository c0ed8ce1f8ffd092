//! Axis-aligned bounds of a point set, and moving a mesh's bounding-box
//! centre to the origin.

use glam::Vec3;

/// `(min, max)` of `points` on every axis (`(+inf, -inf)` for none).
pub fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

/// Moves the bounding-box centre of `positions` to the origin; non-finite
/// input is left as it is (validation reports it).
pub fn recentre(positions: &mut [Vec3]) {
    if !positions.iter().all(|p| p.is_finite()) {
        return;
    }
    let (lo, hi) = bounds(positions);
    let centre = (lo + hi) * 0.5;
    if centre.is_finite() {
        for p in positions {
            *p -= centre;
        }
    }
}
