//! Distance constraints of a control mesh: along surface edges, from each
//! point to the core, and across shared edges (bending).

use serde::{Deserialize, Serialize};

use super::material::{Material, MaterialId, MaterialTable};
use crate::control::ControlMesh;

/// What a constraint models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ConstraintKind {
    /// A control-hull edge: the car's skin.
    Edge,
    /// A point to the rigid core: the car's structure.
    Radial,
    /// Opposite corners across a shared edge: resistance to folding.
    Bend,
}

/// One distance constraint between points `a` and `b` (`b` may be the core,
/// whose index is the number of control points).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Constraint {
    /// First point.
    pub a: u32,
    /// Second point (or the core).
    pub b: u32,
    /// What it models.
    pub kind: ConstraintKind,
    /// Current rest length (changes with plastic flow), m.
    pub rest: f32,
    /// Rest length of the undamaged car, m.
    pub original: f32,
    /// Stiffness in N/m.
    pub stiffness: f32,
    /// Elastic limit as a strain of the current rest length.
    pub yield_strain: f32,
    /// Break strain relative to `original` (infinite: never).
    pub break_strain: f32,
    /// Whether it has broken (it then exerts nothing).
    pub broken: bool,
}

/// Mixes two materials for a constraint between them (arithmetic mean).
fn mix(a: &Material, b: &Material) -> Material {
    Material {
        modulus_pa: 0.5 * (a.modulus_pa + b.modulus_pa),
        yield_strain: 0.5 * (a.yield_strain + b.yield_strain),
        break_strain: a.break_strain.min(b.break_strain),
        bend_factor: 0.5 * (a.bend_factor + b.bend_factor),
    }
}

/// Builds every constraint of a control mesh in a fixed order: edges,
/// radials, then bends (if enabled).
pub(super) fn build(
    cm: &ControlMesh,
    materials: &[MaterialId],
    table: &MaterialTable,
    bending: bool,
) -> Vec<Constraint> {
    let n = cm.len() as u32;
    // Effective cross-section per point: the car's overall stiffness is then
    // independent of the level of detail.
    let section = cm.area / n as f32;
    let pos = |i: u32| {
        if i == n {
            cm.core
        } else {
            cm.rest[i as usize]
        }
    };
    let mat = |i: u32| table.get(materials.get(i as usize).copied().unwrap_or_default());
    let make = |a: u32, b: u32, kind: ConstraintKind, m: Material| {
        let len = pos(a).distance(pos(b)).max(1e-4);
        let factor = if kind == ConstraintKind::Bend {
            m.bend_factor
        } else {
            1.0
        };
        Constraint {
            a,
            b,
            kind,
            rest: len,
            original: len,
            stiffness: m.modulus_pa * section / len * factor,
            yield_strain: m.yield_strain,
            break_strain: m.break_strain,
            broken: false,
        }
    };
    let mut out = Vec::with_capacity(cm.edges.len() + cm.len() + cm.bends.len());
    for &[a, b] in &cm.edges {
        out.push(make(a, b, ConstraintKind::Edge, mix(mat(a), mat(b))));
    }
    for i in 0..n {
        out.push(make(i, n, ConstraintKind::Radial, *mat(i)));
    }
    if bending {
        for &[a, b] in &cm.bends {
            out.push(make(a, b, ConstraintKind::Bend, mix(mat(a), mat(b))));
        }
    }
    out
}

impl Default for MaterialId {
    fn default() -> Self {
        MaterialTable::STEEL
    }
}
