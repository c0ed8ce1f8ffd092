//! Midpoint (1 -> 4) subdivision, used to build large render meshes for the
//! skinning benchmark (the paper's 900,000 vertices).

use std::collections::hash_map::DefaultHasher;
use std::collections::HashMap;
use std::hash::BuildHasherDefault;

use glam::Vec3;

use super::RenderMesh;

/// A fixed-key hasher: no OS randomness (the map is only looked up, never
/// iterated, so the output does not depend on it anyway).
type FixedHasher = BuildHasherDefault<DefaultHasher>;

impl RenderMesh {
    /// Midpoint subdivision: every triangle `[a, b, c]` becomes
    /// `[a, ab, ca]`, `[ab, b, bc]`, `[ca, bc, c]`, `[ab, bc, ca]` (same
    /// winding), with one shared midpoint per edge. The original vertices
    /// keep their indices; midpoints follow, numbered in order of first use
    /// (triangles in order, edges `ab`, `bc`, `ca`), so the result is
    /// deterministic. A mesh with `V` vertices and `E` distinct edges gets
    /// `V + E` vertices and four times the triangles; the bounds are
    /// unchanged. Normals are recomputed. If the result would not fit 32-bit
    /// indices, an unchanged copy is returned.
    pub fn subdivided(&self) -> Self {
        let v = self.positions.len();
        let t = self.triangles.len();
        // Distinct edges are at most 3T; refuse anything that might not fit.
        if v.saturating_add(t.saturating_mul(3)) > u32::MAX as usize
            || t.saturating_mul(4) > u32::MAX as usize
        {
            return self.clone();
        }
        let mut positions = self.positions.clone();
        positions.reserve(t * 3 / 2 + 1);
        let mut midpoints: HashMap<(u32, u32), u32, FixedHasher> =
            HashMap::with_capacity_and_hasher(t * 3 / 2 + 1, FixedHasher::default());
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
            let key = if a < b { (a, b) } else { (b, a) };
            *midpoints.entry(key).or_insert_with(|| {
                let (pa, pb) = (positions[a as usize], positions[b as usize]);
                let m = Vec3::new(
                    (pa.x + pb.x) * 0.5,
                    (pa.y + pb.y) * 0.5,
                    (pa.z + pb.z) * 0.5,
                );
                positions.push(m);
                (positions.len() - 1) as u32
            })
        };
        let mut triangles = Vec::with_capacity(t * 4);
        for &[a, b, c] in &self.triangles {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            triangles.push([a, ab, ca]);
            triangles.push([ab, b, bc]);
            triangles.push([ca, bc, c]);
            triangles.push([ab, bc, ca]);
        }
        Self::from_valid(positions, triangles)
    }

    /// Subdivides repeatedly until the mesh has at least `min_vertices`
    /// vertices (returns a copy if it already has). Stops early if a step
    /// cannot grow the mesh (32-bit index limit).
    pub fn subdivided_to(&self, min_vertices: usize) -> Self {
        let mut mesh = self.clone();
        while mesh.positions.len() < min_vertices {
            let next = mesh.subdivided();
            if next.positions.len() <= mesh.positions.len() {
                break;
            }
            mesh = next;
        }
        mesh
    }
}
