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

/// One distance constraint between points `a` and `b` (`b` may be one of the
/// core's anchors, whose indices follow the control points).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Constraint {
    /// First point.
    pub a: u32,
    /// Second point (or a core anchor).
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
    /// Elastic limit as a length change, m (the larger limit applies).
    pub elastic_limit_m: f32,
    /// Widening of the elastic range per metre of plastic change.
    pub hardening: f32,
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
        elastic_limit_m: 0.5 * (a.elastic_limit_m + b.elastic_limit_m),
        hardening: 0.5 * (a.hardening + b.hardening),
        break_strain: a.break_strain.min(b.break_strain),
        bend_factor: 0.5 * (a.bend_factor + b.bend_factor),
    }
}

/// Number of anchor points of the rigid core.
pub const ANCHORS: usize = 7;

/// The rigid core's anchor points: its centre and one point on each side of
/// it along every axis, at a quarter of the control points' extent. Tying
/// points to a rigid frame rather than to a single centre leaves the shell
/// no free rotation about the core (a zero-energy mode of point-to-centre
/// distance constraints).
pub fn core_anchors(cm: &ControlMesh) -> [glam::Vec3; ANCHORS] {
    use glam::Vec3;
    let (lo, hi) = cm.rest.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let q = (hi - lo) * 0.25;
    let c = cm.core;
    [
        c,
        c + Vec3::X * q.x,
        c - Vec3::X * q.x,
        c + Vec3::Y * q.y,
        c - Vec3::Y * q.y,
        c + Vec3::Z * q.z,
        c - Vec3::Z * q.z,
    ]
}

/// Builds every constraint of a control mesh in a fixed order: edges,
/// radials (each point to the core centre and its two nearest axis
/// anchors), then bends (if enabled).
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
    let anchors = core_anchors(cm);
    let pos = |i: u32| {
        if i >= n {
            anchors[(i - n) as usize]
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
            elastic_limit_m: m.elastic_limit_m,
            hardening: m.hardening,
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
        let p = pos(i);
        let mut axis: Vec<(f32, u32)> = (1..ANCHORS as u32)
            .map(|k| (p.distance_squared(anchors[k as usize]), n + k))
            .collect();
        axis.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        for &(_, anchor) in axis.iter().take(2) {
            out.push(make(i, anchor, ConstraintKind::Radial, *mat(i)));
        }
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
