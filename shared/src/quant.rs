//! Quantisation of control-point displacements: the authoritative damage
//! state (DESIGN rule 3).
//!
//! A displacement is stored as three `i32` in units of [`DISP_QUANTUM_M`]
//! (2^-10 m, just under 1 mm) and clamped to ±[`DISP_LIMIT_Q`] units (4 m). The
//! server quantises after every tick and rebuilds its reference mesh from
//! exactly these integers, so a client that holds the same integers holds the
//! same mesh, bit for bit.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Size of one displacement unit in metres (a power of two, so conversion to
/// and from `f32` is exact within range).
pub const DISP_QUANTUM_M: f32 = 1.0 / 1024.0;

/// Largest magnitude of one quantised displacement component (2^12 units =
/// 4 m; the skinning kernel's exact integer sums need at most 2^15).
pub const DISP_LIMIT_Q: i32 = 1 << 12;

/// One control point's quantised displacement from its rest position, in
/// units of [`DISP_QUANTUM_M`], in the car's local frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct QDisp(pub [i32; 3]);

impl QDisp {
    /// No displacement.
    pub const ZERO: Self = Self([0; 3]);

    /// Quantises a displacement in metres: round to nearest, clamp to the
    /// limit; NaN becomes 0.
    pub fn from_metres(v: Vec3) -> Self {
        Self([quantise_axis(v.x), quantise_axis(v.y), quantise_axis(v.z)])
    }

    /// The displacement in metres (exact: every quantised value is an `f32`).
    pub fn to_metres(self) -> Vec3 {
        let [x, y, z] = self.0;
        Vec3::new(
            x as f32 * DISP_QUANTUM_M,
            y as f32 * DISP_QUANTUM_M,
            z as f32 * DISP_QUANTUM_M,
        )
    }

    /// Whether every component lies within ±[`DISP_LIMIT_Q`] (what a decoder
    /// must check before trusting a value from the network).
    pub fn is_in_range(self) -> bool {
        // Not `abs()`: `i32::MIN.abs()` overflows (a panic in debug builds,
        // `i32::MIN` itself, so "in range", in release ones).
        self.0
            .iter()
            .all(|c| (-DISP_LIMIT_Q..=DISP_LIMIT_Q).contains(c))
    }
}

fn quantise_axis(metres: f32) -> i32 {
    if metres.is_nan() {
        return 0;
    }
    let units = (metres / DISP_QUANTUM_M).round();
    // `as` saturates; clamp to the documented limit.
    (units as i32).clamp(-DISP_LIMIT_Q, DISP_LIMIT_Q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_within_half_a_quantum() {
        for &m in &[0.0f32, 1e-5, -0.3141, 0.5, 2.0, -3.99] {
            let q = QDisp::from_metres(Vec3::splat(m));
            let back = q.to_metres();
            assert!(
                (back.x - m).abs() <= DISP_QUANTUM_M * 0.5 + 1e-7,
                "{m} -> {back}"
            );
        }
    }

    #[test]
    fn clamps_and_rejects_nan() {
        let q = QDisp::from_metres(Vec3::new(100.0, -100.0, f32::NAN));
        assert_eq!(q.0, [DISP_LIMIT_Q, -DISP_LIMIT_Q, 0]);
        assert!(q.is_in_range());
        assert!(!QDisp([DISP_LIMIT_Q + 1, 0, 0]).is_in_range());
    }
}
