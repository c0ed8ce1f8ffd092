//! A car model: what every car of one kind shares (control mesh, materials,
//! mass, wheel layout), built once from a render mesh.

use glam::Vec3;

use super::contact::ContactSample;
use super::WorldError;
use crate::control::{ControlMesh, ControlParams};
use crate::digest::Digest;
use crate::mesh::RenderMesh;
use crate::solver::{MaterialId, MaterialTable};

/// Length of the plastic bumper zone at each end of the car, as a fraction of
/// its length.
const BUMPER_FRACTION: f32 = 0.06;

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
    /// ([`DEFAULT_ASSET`] unless the server says otherwise).
    pub asset: String,
}

/// Asset name of the embedded default car.
pub const DEFAULT_ASSET: &str = "default-car";

impl CarModel {
    /// Builds the model of a render mesh with `points` control points.
    /// Control points in the lower front- and rear-most [`BUMPER_FRACTION`]
    /// of the length get the plastic bumper material, the rest steel.
    pub fn new(mesh: &RenderMesh, points: u32, mass_kg: f32) -> Result<Self, WorldError> {
        let control = ControlMesh::build(
            &mesh.positions,
            &ControlParams {
                points,
                total_mass_kg: mass_kg,
            },
        )?;
        let bounds = mesh.bounds();
        let (lo, hi) = bounds;
        let zone = (hi.x - lo.x) * BUMPER_FRACTION;
        let mid_y = 0.5 * (lo.y + hi.y);
        let materials = control
            .rest
            .iter()
            .map(|p| {
                if (p.x > hi.x - zone || p.x < lo.x + zone) && p.y < mid_y {
                    MaterialTable::BUMPER
                } else {
                    MaterialTable::STEEL
                }
            })
            .collect();
        Ok(Self {
            mesh_digest: mesh.digest(),
            asset: DEFAULT_ASSET.to_string(),
            contact_samples: ContactSample::of(&control),
            control,
            materials,
            table: MaterialTable::default(),
            mass_kg,
            bounds,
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
