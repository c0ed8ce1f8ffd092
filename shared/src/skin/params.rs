//! Skinning parameters.

use super::SkinError;

/// Parameters of the inverse-distance weights (paper Eq. 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkinParams {
    /// Falloff power: `phi_ij = 1 / |c_i - v_j|^alpha`. Must be finite and in
    /// `(0, 16]`. Integer values use exact integer powers; others use
    /// `libm::pow`. Default 4.
    pub alpha: f32,
    /// Influences kept per vertex (the `k` largest weights, ties broken by
    /// the lower control-point index). `0` keeps all control points (dense).
    /// Values above the number of control points are clamped. Default 8.
    pub k: u16,
}

impl Default for SkinParams {
    fn default() -> Self {
        Self { alpha: 4.0, k: 8 }
    }
}

impl SkinParams {
    /// Parameters after validation.
    pub fn new(alpha: f32, k: u16) -> Result<Self, SkinError> {
        let p = Self { alpha, k };
        p.validate()?;
        Ok(p)
    }

    /// Checks that `alpha` is finite and in `(0, 16]`.
    pub fn validate(&self) -> Result<(), SkinError> {
        if self.alpha.is_finite() && self.alpha > 0.0 && self.alpha <= 16.0 {
            Ok(())
        } else {
            Err(SkinError::InvalidAlpha { alpha: self.alpha })
        }
    }

    /// Influences actually stored per vertex for `control_count` control
    /// points: `k` clamped to `control_count`, or all of them when `k == 0`.
    pub fn influences_per_vertex(&self, control_count: usize) -> usize {
        if self.k == 0 {
            control_count
        } else {
            (self.k as usize).min(control_count)
        }
    }
}
