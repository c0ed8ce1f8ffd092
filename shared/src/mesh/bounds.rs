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
    move_origin(positions, |lo, hi| (lo + hi) * 0.5);
}

/// Translates `positions` so that `origin(min, max)` of their bounds becomes
/// the origin; non-finite input is left as it is (validation reports it).
pub(super) fn move_origin(positions: &mut [Vec3], origin: impl Fn(Vec3, Vec3) -> Vec3) {
    if !positions.iter().all(|p| p.is_finite()) {
        return;
    }
    let (lo, hi) = bounds(positions);
    let o = origin(lo, hi);
    if o.is_finite() {
        for p in positions {
            *p -= o;
        }
    }
}
