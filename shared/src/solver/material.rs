//! Materials: how stiff a region of the car is, where its elastic range ends
//! and whether it breaks. Presets for a steel body and a soft plastic bumper
//! zone; any table of materials may be assigned per control point.

use serde::{Deserialize, Serialize};

/// Index into a [`MaterialTable`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct MaterialId(pub u8);

/// Constants of one material.
///
/// A constraint of rest length `L` between points of this material gets the
/// stiffness `k = modulus_pa * (A / N) / L` (A: control-hull area, N: control
/// points), so that the car's overall stiffness does not depend on the level
/// of detail.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Effective modulus of the structure in Pa.
    pub modulus_pa: f32,
    /// Strain at the elastic limit; beyond it the rest length follows (plastic).
    pub yield_strain: f32,
    /// Smallest elastic change of length, m: a constraint yields only beyond
    /// both `yield_strain` and this. It keeps short constraints (fine levels
    /// of detail, short bumper edges) from yielding under a knock that a real
    /// panel shrugs off.
    pub elastic_limit_m: f32,
    /// Strain hardening: each metre of plastic change of a constraint's rest
    /// length widens its elastic range by this many metres, so the crushed
    /// structure resists more the further it is crushed (crush force rising
    /// with crush, as Campbell's linear speed-crush law implies).
    pub hardening: f32,
    /// Strain (from the original length) at which a constraint breaks;
    /// infinite for never.
    pub break_strain: f32,
    /// Bending stiffness as a fraction of the distance stiffness.
    pub bend_factor: f32,
}

impl Material {
    /// Pressed steel body panels and structure (default). Calibrated on the
    /// default car (1270 kg) against rigid-wall crash data: no permanent
    /// damage at 5 km/h, about 0.42 m of residual crush at 56 km/h, and a
    /// Campbell fit V = b0 + b1·C with b0 ≈ 10 km/h and R² ≈ 0.999 (figures:
    /// `cargo run --release -p crumple-lab -- crush`).
    pub const STEEL: Self = Self {
        modulus_pa: 0.36e6,
        yield_strain: 0.012,
        elastic_limit_m: 0.028,
        hardening: 0.35,
        break_strain: f32::INFINITY,
        bend_factor: 0.1,
    };

    /// A soft plastic bumper zone: a sixth of the stiffness, a wide elastic
    /// range (it springs back from small knocks).
    pub const PLASTIC_BUMPER: Self = Self {
        modulus_pa: 0.065e6,
        yield_strain: 0.08,
        elastic_limit_m: 0.085,
        hardening: 0.3,
        break_strain: 0.5,
        bend_factor: 0.05,
    };

    /// Whether every constant is usable.
    pub fn is_valid(&self) -> bool {
        self.modulus_pa.is_finite()
            && self.modulus_pa > 0.0
            && self.yield_strain.is_finite()
            && self.yield_strain > 0.0
            && self.elastic_limit_m.is_finite()
            && self.elastic_limit_m >= 0.0
            && self.hardening.is_finite()
            && self.hardening >= 0.0
            && self.break_strain > self.yield_strain
            && self.bend_factor.is_finite()
            && self.bend_factor >= 0.0
    }
}

/// The materials a car uses; `MaterialId(i)` is entry `i`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialTable(pub Vec<Material>);

impl MaterialTable {
    /// Id of the steel body in [`MaterialTable::default`].
    pub const STEEL: MaterialId = MaterialId(0);
    /// Id of the plastic bumper in [`MaterialTable::default`].
    pub const BUMPER: MaterialId = MaterialId(1);

    /// The material of an id (the first entry if the id is out of range).
    pub fn get(&self, id: MaterialId) -> &Material {
        self.0
            .get(id.0 as usize)
            .or_else(|| self.0.first())
            .unwrap_or(&Material::STEEL)
    }
}

impl Default for MaterialTable {
    fn default() -> Self {
        Self(vec![Material::STEEL, Material::PLASTIC_BUMPER])
    }
}
