//! Driver input for one car, and its sanitising.

use serde::{Deserialize, Serialize};

/// What a driver (a player, a bot or the built-in AI) asks of a car for one
/// tick. Values outside their ranges are clamped; NaN counts as zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CarInput {
    /// -1 (full reverse) ..= 1 (full throttle).
    pub throttle: f32,
    /// 0 ..= 1.
    pub brake: f32,
    /// -1 (full right) ..= 1 (full left).
    pub steer: f32,
}

impl CarInput {
    /// Full brake, no throttle, wheels straight: how a driver stops and
    /// holds a car.
    pub const BRAKE: Self = Self {
        throttle: 0.0,
        brake: 1.0,
        steer: 0.0,
    };

    /// The same input with every field finite and in range.
    pub fn sanitised(self) -> Self {
        let clamp = |v: f32, lo: f32, hi: f32| if v.is_nan() { 0.0 } else { v.clamp(lo, hi) };
        Self {
            throttle: clamp(self.throttle, -1.0, 1.0),
            brake: clamp(self.brake, 0.0, 1.0),
            steer: clamp(self.steer, -1.0, 1.0),
        }
    }

    /// Whether the input asks for nothing (a parked car may sleep).
    pub fn is_idle(&self) -> bool {
        self.throttle == 0.0 && self.steer == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamps_and_zeroes_nan() {
        let i = CarInput {
            throttle: f32::NAN,
            brake: 7.0,
            steer: -f32::INFINITY,
        }
        .sanitised();
        assert_eq!(
            i,
            CarInput {
                throttle: 0.0,
                brake: 1.0,
                steer: -1.0
            }
        );
    }
}
