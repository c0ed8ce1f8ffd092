//! Material zones: which damage material each control point gets.
//!
//! A description lists zones in order; every control point starts with the
//! description's `default_material` (steel unless told) and each zone that
//! contains the point overrides it, so a later zone wins over an earlier
//! one. A zone contains a point when the point is inside every bound of its
//! `region` **and**, if it names a `mesh_part`, the render vertex nearest to
//! the point belongs to a mesh part of that name (an OBJ object/group or
//! `usemtl` material name; a glTF node, mesh or material name).
//!
//! A region is a set of fractions of the render mesh's bounding box in the
//! car frame: `front = 0.25` is the front-most 25 % of the length, `rear`
//! the rear-most, `below`/`above` the lowest/highest share of the height,
//! `left`/`right` the share of the width on that side. Bounds are strict
//! (a point exactly on the boundary is outside).
//!
//! Materials are named: `steel` ([`MaterialTable::STEEL`]) and `bumper`
//! ([`MaterialTable::BUMPER`]) in [`MaterialTable::default`]. A description
//! with no `zone` key gets [`ZoneSet::default`]: bumper on the lower half of
//! the front- and rear-most 6 % of the length.

use glam::Vec3;
use serde::Deserialize;

use super::AssetError;
use crate::mesh::{MeshParts, RenderMesh};
use crate::solver::{MaterialId, MaterialTable};

/// Share of the length at each end that the default zones make bumper.
pub const BUMPER_FRACTION: f32 = 0.06;

/// The damage materials a description may name, with their ids.
pub const MATERIAL_NAMES: [(&str, MaterialId); 2] = [
    ("steel", MaterialTable::STEEL),
    ("bumper", MaterialTable::BUMPER),
];

/// The id of a named material.
pub fn material_by_name(name: &str) -> Result<MaterialId, AssetError> {
    MATERIAL_NAMES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, id)| *id)
        .ok_or_else(|| AssetError::UnknownMaterial {
            name: name.to_owned(),
            known: MATERIAL_NAMES.map(|(n, _)| n).join(", "),
        })
}

/// Fractions of the bounding box (see the module docs); `None` is no bound.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// The front-most share of the length (+X).
    pub front: Option<f32>,
    /// The rear-most share of the length (-X).
    pub rear: Option<f32>,
    /// The highest share of the height (+Y).
    pub above: Option<f32>,
    /// The lowest share of the height (-Y).
    pub below: Option<f32>,
    /// The right-most share of the width (+Z).
    pub right: Option<f32>,
    /// The left-most share of the width (-Z).
    pub left: Option<f32>,
}

impl Region {
    fn bounds(&self) -> [(&'static str, Option<f32>); 6] {
        [
            ("front", self.front),
            ("rear", self.rear),
            ("above", self.above),
            ("below", self.below),
            ("right", self.right),
            ("left", self.left),
        ]
    }

    /// Checks every fraction is in `(0, 1]`.
    fn validate(&self) -> Result<(), String> {
        for (name, f) in self.bounds() {
            if let Some(f) = f {
                if !(f > 0.0 && f <= 1.0) {
                    return Err(format!("region.{name} = {f} is not in (0, 1]"));
                }
            }
        }
        Ok(())
    }

    /// Whether `p` is inside every bound, for the box `(lo, hi)`.
    pub fn contains(&self, p: Vec3, (lo, hi): (Vec3, Vec3)) -> bool {
        let size = hi - lo;
        let high = |f: Option<f32>, v: f32, hi: f32, s: f32| f.is_none_or(|f| v > hi - s * f);
        let low = |f: Option<f32>, v: f32, lo: f32, s: f32| f.is_none_or(|f| v < lo + s * f);
        high(self.front, p.x, hi.x, size.x)
            && low(self.rear, p.x, lo.x, size.x)
            && high(self.above, p.y, hi.y, size.y)
            && low(self.below, p.y, lo.y, size.y)
            && high(self.right, p.z, hi.z, size.z)
            && low(self.left, p.z, lo.z, size.z)
    }
}

/// One zone, as written in a description (`[[zone]]`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneSpec {
    /// The damage material (`"steel"`, `"bumper"`).
    pub material: String,
    /// Bounding-box fractions the point must be inside.
    pub region: Option<Region>,
    /// A mesh part name the point's nearest vertex must belong to.
    pub mesh_part: Option<String>,
}

/// A checked zone.
#[derive(Clone, Debug, PartialEq)]
pub struct Zone {
    /// The material it gives.
    pub material: MaterialId,
    /// The region (`Region::default()`: everywhere).
    pub region: Region,
    /// The mesh part, if any.
    pub mesh_part: Option<String>,
}

/// Every zone of a car and the material of points in none.
#[derive(Clone, Debug, PartialEq)]
pub struct ZoneSet {
    /// Material of a point in no zone.
    pub base: MaterialId,
    /// The zones, in order (later wins).
    pub zones: Vec<Zone>,
}

impl Default for ZoneSet {
    /// Steel, with bumper on the lower half of the front- and rear-most
    /// [`BUMPER_FRACTION`] of the length.
    fn default() -> Self {
        let bumper = |front: Option<f32>, rear: Option<f32>| Zone {
            material: MaterialTable::BUMPER,
            region: Region {
                front,
                rear,
                below: Some(0.5),
                ..Region::default()
            },
            mesh_part: None,
        };
        Self {
            base: MaterialTable::STEEL,
            zones: vec![
                bumper(Some(BUMPER_FRACTION), None),
                bumper(None, Some(BUMPER_FRACTION)),
            ],
        }
    }
}

impl ZoneSet {
    /// Every point the same material, no zones.
    pub fn uniform(material: MaterialId) -> Self {
        Self {
            base: material,
            zones: Vec::new(),
        }
    }

    /// Checks and resolves written zones (`None`: [`ZoneSet::default`]);
    /// `base` names the material of points in no zone (`None`: steel).
    /// Mesh part names are checked against `parts`.
    pub fn from_specs(
        base: Option<&str>,
        specs: Option<&[ZoneSpec]>,
        parts: &MeshParts,
    ) -> Result<Self, AssetError> {
        let base = base.map_or(Ok(MaterialTable::STEEL), material_by_name)?;
        let Some(specs) = specs else {
            return Ok(Self {
                base,
                ..Self::default()
            });
        };
        let mut zones = Vec::with_capacity(specs.len());
        for (i, s) in specs.iter().enumerate() {
            let material = material_by_name(&s.material)?;
            if s.region.is_none() && s.mesh_part.is_none() {
                return Err(AssetError::BadZone {
                    zone: i,
                    reason: "a zone needs a region, a mesh_part or both".into(),
                });
            }
            let region = s.region.unwrap_or_default();
            region
                .validate()
                .map_err(|reason| AssetError::BadZone { zone: i, reason })?;
            if let Some(name) = &s.mesh_part {
                if !parts.has_name(name) {
                    return Err(AssetError::UnknownMeshPart {
                        name: name.clone(),
                        known: parts.names().join(", "),
                    });
                }
            }
            zones.push(Zone {
                material,
                region,
                mesh_part: s.mesh_part.clone(),
            });
        }
        Ok(Self { base, zones })
    }

    /// The material of each of `points` (car frame) on `mesh`, whose
    /// vertices belong to `parts` (empty parts: no vertex is in any part).
    pub fn materials(
        &self,
        points: &[Vec3],
        mesh: &RenderMesh,
        parts: &MeshParts,
    ) -> Vec<MaterialId> {
        let bounds = mesh.bounds();
        let by_part = self.zones.iter().any(|z| z.mesh_part.is_some());
        points
            .iter()
            .map(|&p| {
                let nearest = if by_part {
                    nearest_vertex(&mesh.positions, p)
                } else {
                    None
                };
                let mut m = self.base;
                for z in &self.zones {
                    let in_part = match &z.mesh_part {
                        None => true,
                        Some(name) => nearest.is_some_and(|v| parts.vertex_has_name(v, name)),
                    };
                    if in_part && z.region.contains(p, bounds) {
                        m = z.material;
                    }
                }
                m
            })
            .collect()
    }
}

/// Index of the vertex nearest to `p` (the first of equals).
fn nearest_vertex(positions: &[Vec3], p: Vec3) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (i, v) in positions.iter().enumerate() {
        let d = v.distance_squared(p);
        if best.is_none_or(|(_, b)| d < b) {
            best = Some((i, d));
        }
    }
    best.map(|(i, _)| i)
}
