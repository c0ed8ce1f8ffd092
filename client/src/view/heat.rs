//! The viewer's heat-map colour scale: displacement from rest, `0..max`
//! metres, to blue → green → yellow → red (Kenwright 2015, Fig. 7 style):
//! the shared scale [`crumple_shared::export::heat_color`] (the glTF
//! export's too) at `t = d / max`.
//!
//! | share of `max` | colour |
//! |---:|---|
//! | 0 | blue (0, 0, 255) |
//! | 1/3 | green (0, 255, 0) |
//! | 2/3 | yellow (255, 255, 0) |
//! | 1 and above | red (255, 0, 0) |
//!
//! Linear in between; a negative, NaN or zero-`max` input is blue. The page's
//! fragment shader (`page/view.js`, `heat()`) computes the same function on
//! the GPU from the per-vertex displacement the scene sends (the GLSL copy
//! in `crumple_shared::export::heat`'s docs); [`heat_rgb`] is the reference
//! the tests hold it against. The page writes the colours to the canvas as
//! they are (the glTF export's are linear vertex colours, which a glTF
//! viewer converts to sRGB: the four stops look the same, the blends
//! between them lighter there).

pub use crumple_shared::export::HEAT_STOPS;

/// The automatic top of the scale is the scene's largest displacement
/// rounded up to a multiple of this, m (the page's `?max=M` fixes it).
pub const AUTO_MAX_STEP_M: f32 = 0.05;

/// The automatic top of the scale for a scene whose largest vertex
/// displacement is `largest` m: at least [`AUTO_MAX_STEP_M`].
pub fn auto_max(largest: f32) -> f32 {
    let steps = if largest.is_finite() && largest > 0.0 {
        (largest / AUTO_MAX_STEP_M).ceil().max(1.0)
    } else {
        1.0
    };
    steps * AUTO_MAX_STEP_M
}

/// The colour of displacement `d` on the scale `0..max` (m), as 0..1 RGB.
pub fn heat(d: f32, max: f32) -> [f32; 3] {
    let t = if max > 0.0 && d > 0.0 { d / max } else { 0.0 };
    crumple_shared::export::heat_color(t)
}

/// [`heat`] as 8-bit RGB.
pub fn heat_rgb(d: f32, max: f32) -> [u8; 3] {
    heat(d, max).map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_runs_blue_green_yellow_red() {
        assert_eq!(heat_rgb(0.0, 0.3), [0, 0, 255]);
        assert_eq!(heat_rgb(0.1, 0.3), [0, 255, 0]);
        assert_eq!(heat_rgb(0.2, 0.3), [255, 255, 0]);
        assert_eq!(heat_rgb(0.3, 0.3), [255, 0, 0]);
        assert_eq!(heat_rgb(1.0, 0.3), [255, 0, 0]);
        // Half way from blue to green.
        let mid = heat_rgb(0.05, 0.3);
        assert!(mid[0] == 0 && mid[1].abs_diff(128) <= 1 && mid[2].abs_diff(128) <= 1);
        assert_eq!(auto_max(0.0), 0.05);
        assert_eq!(auto_max(f32::NAN), 0.05);
        assert!((auto_max(0.536) - 0.55).abs() < 1e-6);
        // The page's shader has the same stops.
        let js = crate::view::http::VIEW_JS;
        for stop in [
            "vec3(0.0, 0.0, 1.0), vec3(0.0, 1.0, 0.0), t * 3.0",
            "vec3(0.0, 1.0, 0.0), vec3(1.0, 1.0, 0.0), t * 3.0 - 1.0",
            "vec3(1.0, 1.0, 0.0), vec3(1.0, 0.0, 0.0), t * 3.0 - 2.0",
        ] {
            assert!(js.contains(stop), "{stop}");
        }
        assert_eq!(HEAT_STOPS[1], (1.0 / 3.0, [0.0, 1.0, 0.0]));
        // Bad inputs are blue, never a panic.
        for (d, m) in [(-1.0, 0.3), (f32::NAN, 0.3), (0.1, 0.0), (0.1, f32::NAN)] {
            assert_eq!(heat_rgb(d, m), [0, 0, 255], "{d} {m}");
        }
    }
}
