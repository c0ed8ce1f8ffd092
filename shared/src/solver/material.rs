//! Materials: how stiff a region of the car is per unit of its mass, where
//! its elastic range ends and how it hardens. Presets for a steel body and a
//! soft plastic bumper zone; any table of materials may be assigned per
//! control point.
//!
//! Every constant is per unit of what scales, so one table serves cars of
//! any size, mass and level of detail: stiffness is a *specific* modulus
//! (modulus over density, m²/s²), so a tetrahedron of mass `m` has the
//! compliance `1/(ê·m)` whatever its size, and the structure's stiffness
//! scales with the car's mass (Campbell's b1 = √(K/m) is then the same for
//! every mass); yield and hardening are on a dimensionless strain.

use serde::{Deserialize, Serialize};

/// Index into a [`MaterialTable`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct MaterialId(pub u8);

/// Constants of one material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Shear modulus over density, m²/s² (the square of the structure's
    /// shear wave speed). A tetrahedron of mass `m` gets the deviatoric
    /// compliance `1/(ê·m)`.
    pub specific_modulus: f32,
    /// Lamé's λ over μ: the volume stiffness as a multiple of the shear
    /// stiffness (1 is a Poisson ratio of 0.25).
    pub lame_ratio: f32,
    /// Elastic limit: the Frobenius norm of the elastic Green strain beyond
    /// which the rest shape flows (plastic).
    pub yield_strain: f32,
    /// Strain hardening: each unit of accumulated plastic strain raises the
    /// elastic limit by this much, so the crushed structure resists more the
    /// further it is crushed (crush force rising with crush, as Campbell's
    /// linear speed-crush law implies).
    pub hardening: f32,
    /// Accumulated plastic strain at which an element breaks; infinite for
    /// never.
    pub break_strain: f32,
}

impl Material {
    /// Pressed steel body panels and structure (default), one table for
    /// every car: no permanent damage at 5 km/h, 0.35-0.75 m of residual
    /// crush at 56 km/h, a Campbell fit V = b0 + b1·C with b0 in 5-12 km/h
    /// (figures per car: `cargo run --release -p crumple-lab -- crush`).
    pub const STEEL: Self = Self {
        specific_modulus: 4.0e4,
        lame_ratio: 1.0,
        yield_strain: 0.12,
        hardening: 0.18,
        break_strain: f32::INFINITY,
    };

    /// A soft plastic bumper zone: a fifth of the stiffness and a wide
    /// elastic range (it springs back from small knocks).
    pub const PLASTIC_BUMPER: Self = Self {
        specific_modulus: 0.8e4,
        lame_ratio: 1.0,
        yield_strain: 0.3,
        hardening: 0.18,
        break_strain: f32::INFINITY,
    };

    /// The fastest the structure can spring back, m/s: the particle speed of
    /// a shear wave that carries the elastic limit, `yield_strain·√ê` (an
    /// element at its limit holds the elastic energy density
    /// `½·ρ·(ε·c)²`, so releasing it all moves it at most this fast).
    /// 24 m/s for [`Material::STEEL`], 27 m/s for the bumper.
    pub fn spring_back_m_s(&self) -> f32 {
        self.yield_strain * self.specific_modulus.sqrt()
    }

    /// Whether every constant is usable.
    pub fn is_valid(&self) -> bool {
        let pos = |v: f32| v.is_finite() && v > 0.0;
        pos(self.specific_modulus)
            && pos(self.lame_ratio)
            && pos(self.yield_strain)
            && self.hardening.is_finite()
            && self.hardening >= 0.0
            && !self.break_strain.is_nan()
            && self.break_strain > 0.0
    }

    /// The mean of several materials (an element between zones).
    pub fn mean(materials: &[&Self]) -> Self {
        let n = materials.len().max(1) as f32;
        let avg = |f: fn(&Self) -> f32| materials.iter().map(|m| f(m)).sum::<f32>() / n;
        Self {
            specific_modulus: avg(|m| m.specific_modulus),
            lame_ratio: avg(|m| m.lame_ratio),
            yield_strain: avg(|m| m.yield_strain),
            hardening: avg(|m| m.hardening),
            break_strain: materials
                .iter()
                .map(|m| m.break_strain)
                .fold(f32::INFINITY, f32::min),
        }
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

impl Default for MaterialId {
    fn default() -> Self {
        MaterialTable::STEEL
    }
}
