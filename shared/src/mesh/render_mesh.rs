//! The render-mesh type and its validating constructor.

use glam::Vec3;

use super::normals::vertex_normals;
use super::validate::{check_volume, drop_zero_area};
use super::{MeshError, MeshLimits};

/// A triangle mesh in the car's local frame (metres; +X forward, +Y up, +Z
/// right). Several source objects are merged into one. Always valid once
/// constructed (see [`RenderMesh::new`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RenderMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles as vertex indices (counter-clockwise seen from outside).
    pub triangles: Vec<[u32; 3]>,
    /// Unit vertex normals, computed by [`super::normals`].
    pub normals: Vec<Vec3>,
}

impl RenderMesh {
    /// Validates positions and triangles and computes normals.
    ///
    /// Checks, in this order: the vertex limit, at least one triangle, finite
    /// coordinates, indices in range. Then triangles that repeat a vertex or
    /// have zero area are dropped (see [`super::validate`]; vertices are
    /// kept), and the mesh must span a volume ([`MeshError::Degenerate`]:
    /// not flat within [`super::validate::FLAT_TOLERANCE_M`], a convex hull
    /// that parry3d can build and that has volume). Never panics.
    pub fn new(
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
        limits: &MeshLimits,
    ) -> Result<Self, MeshError> {
        if positions.len() > limits.max_vertices as usize {
            return Err(MeshError::TooManyVertices {
                count: positions.len(),
                limit: limits.max_vertices,
            });
        }
        if triangles.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(MeshError::NonFinite { vertex: i });
        }
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&v| v as usize >= positions.len()) {
                return Err(MeshError::IndexOutOfRange {
                    triangle: t,
                    index,
                    vertex_count: positions.len(),
                });
            }
        }
        let triangles = drop_zero_area(&positions, triangles);
        if triangles.is_empty() {
            return Err(MeshError::Degenerate {
                reason: super::Degeneracy::ZeroAreaTriangles,
            });
        }
        check_volume(&positions).map_err(|reason| MeshError::Degenerate { reason })?;
        Ok(Self::from_valid(positions, triangles))
    }

    /// Builds a mesh from parts known to be valid (generated or derived from
    /// a valid mesh), computing only the normals.
    pub(super) fn from_valid(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Self {
        let normals = vertex_normals(&positions, &triangles);
        Self {
            positions,
            triangles,
            normals,
        }
    }

    /// Digest of the positions and triangles (the mesh's identity: a client
    /// checks that its copy of a named mesh asset is the server's).
    pub fn digest(&self) -> crate::digest::Digest {
        let mut d = crate::digest::Digester::new();
        d.u32(self.positions.len() as u32);
        for p in &self.positions {
            d.f32(p.x).f32(p.y).f32(p.z);
        }
        d.u32(self.triangles.len() as u32);
        for t in &self.triangles {
            d.u32(t[0]).u32(t[1]).u32(t[2]);
        }
        d.finish()
    }

    /// Axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        super::bounds(&self.positions)
    }
}
