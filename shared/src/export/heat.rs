//! The heat-map colour scale: a displacement from rest as a colour, after
//! Kenwright (2015) Fig. 7, which colours each vertex of the deformed car by
//! how far it moved.
//!
//! The scale is piecewise linear in RGB through four stops, evenly spaced
//! over `t` in `[0, 1]` ([`HEAT_STOPS`]):
//!
//! | `t` | colour | RGB |
//! |---:|---|---|
//! | 0 | blue (at rest) | (0, 0, 1) |
//! | 1/3 | green | (0, 1, 0) |
//! | 2/3 | yellow | (1, 1, 0) |
//! | 1 | red (largest displacement) | (1, 0, 0) |
//!
//! so, with `s = 3t`:
//!
//! - `0 ≤ s < 1`: `(0, s, 1 − s)`
//! - `1 ≤ s < 2`: `(s − 1, 1, 0)`
//! - `2 ≤ s ≤ 3`: `(1, 3 − s, 0)`
//!
//! `t` is clamped to `[0, 1]` (NaN counts as 0). The values are written to
//! glTF's `COLOR_0` as they are, and glTF defines vertex colours as
//! *linear*; a shader that replicates [`heat_color`] should treat its output
//! as linear too (the four stops are the same in linear and sRGB; the blends
//! between them are not). In GLSL:
//!
//! ```glsl
//! vec3 heat(float t) {
//!     float s = 3.0 * clamp(t, 0.0, 1.0);
//!     if (s < 1.0) return vec3(0.0, s, 1.0 - s);
//!     if (s < 2.0) return vec3(s - 1.0, 1.0, 0.0);
//!     return vec3(1.0, 3.0 - s, 0.0);
//! }
//! ```
//!
//! `t` is a vertex's displacement divided by the top of the range
//! ([`HeatRange`]): the car's own largest displacement by default, or a
//! fixed distance chosen by the caller (so that several cars or frames share
//! one scale). Only IEEE basic operations are used, so the colours are the
//! same bits on every machine.

use glam::Vec3;

use super::ExportError;

/// The four stops of the scale: `(t, [r, g, b])`, linear RGB in `[0, 1]`.
pub const HEAT_STOPS: [(f32, [f32; 3]); 4] = [
    (0.0, [0.0, 0.0, 1.0]),
    (1.0 / 3.0, [0.0, 1.0, 0.0]),
    (2.0 / 3.0, [1.0, 1.0, 0.0]),
    (1.0, [1.0, 0.0, 0.0]),
];

/// The colour of `t` in `[0, 1]` (clamped; NaN is 0): blue at 0, green at
/// 1/3, yellow at 2/3, red at 1, linear in RGB between (see the module
/// docs for the formula and a GLSL copy).
///
/// ```
/// use crumple_shared::export::heat_color;
/// assert_eq!(heat_color(0.0), [0.0, 0.0, 1.0]); // at rest: blue
/// assert_eq!(heat_color(0.5), [0.5, 1.0, 0.0]); // half way: green-yellow
/// assert_eq!(heat_color(1.0), [1.0, 0.0, 0.0]); // the largest: red
/// assert_eq!(heat_color(7.0), [1.0, 0.0, 0.0]); // clamped
/// ```
pub fn heat_color(t: f32) -> [f32; 3] {
    // `clamp` keeps NaN, so NaN is mapped to 0 first.
    let t = if t.is_nan() { 0.0 } else { t };
    let s = 3.0 * t.clamp(0.0, 1.0);
    if s < 1.0 {
        [0.0, s, 1.0 - s]
    } else if s < 2.0 {
        [s - 1.0, 1.0, 0.0]
    } else {
        [1.0, 3.0 - s, 0.0]
    }
}

/// Which displacement is the top of the scale (red).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum HeatRange {
    /// The largest displacement of the mesh being coloured (a mesh at rest
    /// is all blue).
    #[default]
    Largest,
    /// A fixed distance, m (finite, positive); displacements beyond it are
    /// red.
    Fixed(f32),
}

impl HeatRange {
    /// The top of the scale, m, for displacements whose largest is
    /// `largest_m` (0 when nothing moved and the range is
    /// [`HeatRange::Largest`]).
    ///
    /// # Errors
    /// [`ExportError::BadHeatRange`] for a fixed range that is not finite
    /// and positive.
    pub fn top_m(self, largest_m: f32) -> Result<f32, ExportError> {
        match self {
            Self::Largest => Ok(largest_m),
            Self::Fixed(m) if m.is_finite() && m > 0.0 => Ok(m),
            Self::Fixed(m) => Err(ExportError::BadHeatRange { max_m: m }),
        }
    }
}

/// Each vertex's distance from its rest position, m (`|deformed − rest|`
/// per vertex, in `f32`).
///
/// # Errors
/// [`ExportError::LengthMismatch`] if the slices differ in length.
pub fn displacements(rest: &[Vec3], deformed: &[Vec3]) -> Result<Vec<f32>, ExportError> {
    if rest.len() != deformed.len() {
        return Err(ExportError::LengthMismatch {
            what: "deformed positions",
            expected: rest.len(),
            found: deformed.len(),
        });
    }
    Ok(rest
        .iter()
        .zip(deformed)
        .map(|(r, d)| {
            let (x, y, z) = (d.x - r.x, d.y - r.y, d.z - r.z);
            (x * x + y * y + z * z).sqrt()
        })
        .collect())
}

/// The colours of displacements `disp_m` on a scale topped at `top_m`
/// (0 or less: every colour is blue), and nothing else: `t = d / top`.
pub fn heat_colors(disp_m: &[f32], top_m: f32) -> Vec<[f32; 3]> {
    disp_m
        .iter()
        .map(|&d| heat_color(if top_m > 0.0 { d / top_m } else { 0.0 }))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stops_are_exact_and_the_scale_is_continuous() {
        for (t, rgb) in HEAT_STOPS {
            assert_eq!(heat_color(t), rgb, "stop at {t}");
        }
        let mut prev = heat_color(0.0);
        for i in 1..=3000 {
            let c = heat_color(i as f32 / 3000.0);
            for k in 0..3 {
                assert!(
                    (c[k] - prev[k]).abs() <= 1.01e-3,
                    "jump at {i}: {prev:?} -> {c:?}"
                );
                assert!((0.0..=1.0).contains(&c[k]));
            }
            prev = c;
        }
    }

    #[test]
    fn out_of_range_and_nan_clamp() {
        assert_eq!(heat_color(-1.0), [0.0, 0.0, 1.0]);
        assert_eq!(heat_color(f32::NAN), [0.0, 0.0, 1.0]);
        assert_eq!(heat_color(f32::INFINITY), [1.0, 0.0, 0.0]);
        assert_eq!(heat_color(1.0 / 6.0), [0.0, 0.5, 0.5]);
        assert_eq!(heat_color(5.0 / 6.0), [1.0, 0.5, 0.0]);
    }

    #[test]
    fn ranges() {
        assert_eq!(HeatRange::Largest.top_m(0.25).ok(), Some(0.25));
        assert_eq!(HeatRange::Fixed(0.5).top_m(0.25).ok(), Some(0.5));
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert!(matches!(
                HeatRange::Fixed(bad).top_m(0.25),
                Err(ExportError::BadHeatRange { .. })
            ));
        }
        let d = displacements(
            &[Vec3::ZERO, Vec3::ONE],
            &[Vec3::new(3.0, 4.0, 0.0), Vec3::ONE],
        )
        .unwrap_or_default();
        assert_eq!(d, vec![5.0, 0.0]);
        assert_eq!(heat_colors(&d, 5.0), vec![[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(heat_colors(&[0.0], 0.0), vec![[0.0, 0.0, 1.0]]);
    }
}
