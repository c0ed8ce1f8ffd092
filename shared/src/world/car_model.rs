//! A car model: what every car of one kind shares (control mesh, materials,
//! mass, wheel layout), built once from a render mesh.
//!
//! Each model carries its own asset id (the name clients look its mesh up
//! by) and the digest of its render mesh. Materials per control point come
//! from material zones ([`ZoneSet`]); [`CarModel::new`] uses the default
//! zones. Loading car files is [`crate::asset`]'s job, not this module's.

use std::sync::{Arc, OnceLock};

use glam::Vec3;

use super::contact::ContactSample;
use super::WorldError;
use crate::asset::ZoneSet;
use crate::control::{ControlMesh, ControlParams, ShellSplit};
use crate::digest::Digest;
use crate::mesh::{default_car, MeshParts, RenderMesh};
use crate::solver::{MaterialId, MaterialTable};

/// Shared, immutable description of one kind of car.
#[derive(Clone, Debug, PartialEq)]
pub struct CarModel {
    /// The coarse control mesh at rest.
    pub control: ControlMesh,
    /// Material of each control point.
    pub materials: Vec<MaterialId>,
    /// The materials.
    pub table: MaterialTable,
    /// Total mass, kg.
    pub mass_kg: f32,
    /// Render-mesh bounds in the car frame `(min, max)`.
    pub bounds: (Vec3, Vec3),
    /// Where contacts are tested on the control hull.
    pub contact_samples: Vec<ContactSample>,
    /// Digest of the render mesh the model was built from
    /// ([`RenderMesh::digest`]).
    pub mesh_digest: Digest,
    /// Name of the render-mesh asset that clients load for this model
    /// ([`DEFAULT_ASSET`] for the embedded default car).
    pub asset: String,
    /// The render mesh itself (what a server sends to clients that lack
    /// the asset).
    pub render_mesh: Arc<RenderMesh>,
}

/// Asset name of the embedded default car.
pub const DEFAULT_ASSET: &str = "default-car";

/// Digest of the embedded default car's mesh (computed once).
pub fn default_car_digest() -> Digest {
    static DIGEST: OnceLock<Digest> = OnceLock::new();
    *DIGEST.get_or_init(|| default_car().digest())
}

/// The asset id [`CarModel::new`] gives a mesh: [`DEFAULT_ASSET`] for the
/// embedded default car, else `mesh-<digest>`.
pub fn asset_name_of(mesh_digest: Digest) -> String {
    if mesh_digest == default_car_digest() {
        DEFAULT_ASSET.to_owned()
    } else {
        format!("mesh-{mesh_digest}")
    }
}

impl CarModel {
    /// Builds the model of a render mesh with `points` control points and
    /// the default zones ([`ZoneSet::default`]: bumper on the lower half of
    /// the front- and rear-most 6 % of the length, the rest steel). Its
    /// asset id is [`asset_name_of`] its mesh digest.
    pub fn new(mesh: &RenderMesh, points: u32, mass_kg: f32) -> Result<Self, WorldError> {
        let digest = mesh.digest();
        Self::build(
            mesh,
            digest,
            points,
            mass_kg,
            asset_name_of(digest),
            &ZoneSet::default(),
            &MeshParts::default(),
        )
    }

    /// Builds the model with asset id `asset` and the materials of `zones`
    /// (`parts`: the mesh part of each vertex, for zones by part name).
    pub fn with_zones(
        mesh: &RenderMesh,
        points: u32,
        mass_kg: f32,
        asset: String,
        zones: &ZoneSet,
        parts: &MeshParts,
    ) -> Result<Self, WorldError> {
        Self::build(mesh, mesh.digest(), points, mass_kg, asset, zones, parts)
    }

    fn build(
        mesh: &RenderMesh,
        mesh_digest: Digest,
        points: u32,
        mass_kg: f32,
        asset: String,
        zones: &ZoneSet,
        parts: &MeshParts,
    ) -> Result<Self, WorldError> {
        let control = ControlMesh::build(
            &mesh.positions,
            &ControlParams {
                points,
                total_mass_kg: mass_kg,
                ..ControlParams::default()
            },
        )?;
        let bounds = mesh.bounds();
        let materials = zones.materials(&control.rest, mesh, parts);
        Ok(Self {
            render_mesh: Arc::new(mesh.clone()),
            mesh_digest,
            asset,
            contact_samples: ContactSample::of(&control),
            control,
            materials,
            table: MaterialTable::default(),
            mass_kg,
            bounds,
        })
    }

    /// The same car with its control points numbered in another order
    /// ([`ControlMesh::relabeled`]; each point keeps its material): what
    /// the damage would be had the level-of-detail selection listed the
    /// same points differently.
    pub fn relabeled(&self, order: &[u32]) -> Result<Self, WorldError> {
        let control = self.control.relabeled(order)?;
        Ok(Self {
            contact_samples: ContactSample::of(&control),
            materials: order.iter().map(|&i| self.materials[i as usize]).collect(),
            control,
            ..self.clone()
        })
    }

    /// The same car with its shell's prisms split as `split` says
    /// ([`ControlMesh::resplit`]; the same points and materials).
    pub fn resplit(&self, split: ShellSplit) -> Result<Self, WorldError> {
        let control = self.control.resplit(split)?;
        Ok(Self {
            contact_samples: ContactSample::of(&control),
            control,
            ..self.clone()
        })
    }

    /// Half extents of the render mesh's bounding box.
    pub fn half_extents(&self) -> Vec3 {
        (self.bounds.1 - self.bounds.0) * 0.5
    }

    /// Principal moments of inertia of a uniform box of this size and mass
    /// (the rigid body's inertia; deformation never changes it).
    pub fn principal_inertia(&self) -> Vec3 {
        let s = self.bounds.1 - self.bounds.0;
        let m = self.mass_kg / 12.0;
        Vec3::new(
            m * (s.y * s.y + s.z * s.z),
            m * (s.x * s.x + s.z * s.z),
            m * (s.x * s.x + s.y * s.y),
        )
    }

    /// NHTSA's static stability factor T / 2h: half the track width over the
    /// centre of mass's height above the ground as the car stands (spawned
    /// on its wheels). The lateral acceleration, in g, that tips a rigid car
    /// onto two wheels: the lower, the more easily it rolls.
    pub fn static_stability_factor(&self) -> f32 {
        let [right, left, ..] = self.tyre_contacts();
        // The centre of mass is the frame's origin.
        (right.z - left.z) / (2.0 * -left.y)
    }

    /// Where the tyres touch the ground as the car stands (spawned on its
    /// wheels), in the car frame: below the [`Self::wheel_hubs`], in their
    /// order.
    pub fn tyre_contacts(&self) -> [Vec3; 4] {
        let ground = self.bounds.0.y - super::sim_world::SPAWN_CLEARANCE_M;
        self.wheel_hubs().map(|h| Vec3::new(h.x, ground, h.z))
    }

    /// Wheel hub positions in the car frame: front right, front left, rear
    /// right, rear left (+Z is the car's right) (wheelbase 62 % of the length, track 84 % of the width).
    pub fn wheel_hubs(&self) -> [Vec3; 4] {
        let (lo, hi) = self.bounds;
        let c = (lo + hi) * 0.5;
        let hx = (hi.x - lo.x) * 0.31;
        let hz = (hi.z - lo.z) * 0.42;
        let y = lo.y + WHEEL_RADIUS_M;
        [
            Vec3::new(c.x + hx, y, c.z + hz),
            Vec3::new(c.x + hx, y, c.z - hz),
            Vec3::new(c.x - hx, y, c.z + hz),
            Vec3::new(c.x - hx, y, c.z - hz),
        ]
    }
}

/// Wheel radius of every car, m.
pub const WHEEL_RADIUS_M: f32 = 0.33;

/// The material ids of `model`'s points that are `id`, counted.
#[cfg(test)]
fn count(materials: &[MaterialId], id: MaterialId) -> usize {
    materials.iter().filter(|m| **m == id).count()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Golden: the embedded car's mesh digest. It changes only when
    /// `default_car()` changes on purpose (and every client's copy with it).
    const DEFAULT_CAR_MESH_DIGEST: &str = "81306fddce2feafe";

    #[test]
    fn default_car_mesh_digest_is_pinned() {
        let m = CarModel::new(&default_car(), 24, 1270.0).unwrap();
        assert_eq!(m.mesh_digest.to_string(), DEFAULT_CAR_MESH_DIGEST);
        assert_eq!(m.asset, DEFAULT_ASSET);
    }

    #[test]
    fn other_meshes_get_their_own_asset_id() {
        let mesh = default_car();
        let mut moved = mesh.positions.clone();
        for p in &mut moved {
            p.x *= 1.1;
        }
        let other = RenderMesh::new(moved, mesh.triangles.clone(), &Default::default()).unwrap();
        let m = CarModel::new(&other, 24, 1270.0).unwrap();
        assert_ne!(m.mesh_digest, default_car_digest());
        assert_eq!(m.asset, format!("mesh-{}", other.digest()));
    }

    #[test]
    fn default_zones_make_lower_ends_bumper() {
        let mesh = default_car();
        let m = CarModel::new(&mesh, 60, 1270.0).unwrap();
        let (lo, hi) = m.bounds;
        let zone = (hi.x - lo.x) * 0.06;
        let mid_y = 0.5 * (lo.y + hi.y);
        let mut bumpers = 0;
        for (p, mat) in m.control.rest.iter().zip(&m.materials) {
            let expect = (p.x > hi.x - zone || p.x < lo.x + zone) && p.y < mid_y;
            assert_eq!(*mat == MaterialTable::BUMPER, expect, "{p}");
            bumpers += usize::from(expect);
        }
        assert!(bumpers > 0 && bumpers < 60, "{bumpers}");
        // All steel: no bumper point at all.
        let steel = CarModel::with_zones(
            &mesh,
            60,
            1270.0,
            "x".into(),
            &ZoneSet::uniform(MaterialTable::STEEL),
            &MeshParts::default(),
        )
        .unwrap();
        assert_eq!(count(&steel.materials, MaterialTable::BUMPER), 0);
        assert_eq!(steel.asset, "x");
    }
}
