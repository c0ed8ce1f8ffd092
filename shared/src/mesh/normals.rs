//! Deterministic vertex normals.
//!
//! A vertex normal is the normalised sum of the (area-weighted) face normals
//! of its incident triangles, summed in ascending triangle order from zero
//! with scalar IEEE operations only. A full recomputation walks the
//! triangles once and adds each face to its corners
//! ([`face_and_vertex_normals_into`]); an incremental one gathers a
//! vertex's faces ([`vertex_normal_from_faces`]). Both add the same terms in
//! the same order, so they give identical bits, with or without glam's
//! SIMD.

use glam::Vec3;

/// For every vertex, the triangles that use it, ascending (CSR layout).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VertexTriangles {
    offsets: Vec<u32>,
    triangles: Vec<u32>,
}

impl VertexTriangles {
    /// Builds the incidence lists. Indices must be in range (a validated mesh).
    pub fn new(vertex_count: usize, triangles: &[[u32; 3]]) -> Self {
        let mut counts = vec![0u32; vertex_count + 1];
        for t in triangles {
            for &v in t {
                counts[v as usize + 1] += 1;
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let offsets = counts.clone();
        let mut fill = counts;
        let mut tris = vec![0u32; offsets[vertex_count] as usize];
        for (ti, t) in triangles.iter().enumerate() {
            for &v in t {
                let slot = &mut fill[v as usize];
                tris[*slot as usize] = ti as u32;
                *slot += 1;
            }
        }
        Self {
            offsets,
            triangles: tris,
        }
    }

    /// Number of vertices covered.
    pub fn vertex_count(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Triangles incident to vertex `v`, ascending.
    pub fn of(&self, v: usize) -> &[u32] {
        &self.triangles[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }
}

/// The unnormalised face normal of a triangle (twice its area), computed
/// with scalar operations in a fixed order.
pub fn face_normal(positions: &[Vec3], tri: [u32; 3]) -> [f32; 3] {
    let a = positions[tri[0] as usize];
    let b = positions[tri[1] as usize];
    let c = positions[tri[2] as usize];
    let (ux, uy, uz) = (b.x - a.x, b.y - a.y, b.z - a.z);
    let (vx, vy, vz) = (c.x - a.x, c.y - a.y, c.z - a.z);
    [uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx]
}

/// The normal of vertex `v`: normalised sum of its incident face normals;
/// `+Y` where that sum is zero (an isolated vertex).
pub fn vertex_normal(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    incidence: &VertexTriangles,
    v: usize,
) -> Vec3 {
    let (mut x, mut y, mut z) = (0.0f32, 0.0f32, 0.0f32);
    for &t in incidence.of(v) {
        let n = face_normal(positions, triangles[t as usize]);
        x += n[0];
        y += n[1];
        z += n[2];
    }
    normalise(x, y, z)
}

/// All vertex normals (same bits as [`vertex_normal`] for each vertex; each
/// face normal is computed once).
pub fn vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut faces = vec![[0.0f32; 3]; triangles.len()];
    let mut normals = vec![Vec3::ZERO; positions.len()];
    face_and_vertex_normals_into(positions, triangles, &mut faces, &mut normals);
    normals
}

/// Every face normal into `faces` and every vertex normal into `normals`
/// (one per vertex), in one pass over the triangles in ascending order that
/// adds each face normal to its corners' sums, then one pass that
/// normalises them. Each vertex's sum so takes its incident faces in
/// ascending order starting from zero, exactly as
/// [`vertex_normal_from_faces`] does, so the bits are the same; but the
/// triangles are read once, in order, instead of gathered per vertex.
pub fn face_and_vertex_normals_into(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    faces: &mut [[f32; 3]],
    normals: &mut [Vec3],
) {
    normals.iter_mut().for_each(|n| *n = Vec3::ZERO);
    for (f, &t) in faces.iter_mut().zip(triangles) {
        let n = face_normal(positions, t);
        *f = n;
        for v in t {
            let s = &mut normals[v as usize];
            s.x += n[0];
            s.y += n[1];
            s.z += n[2];
        }
    }
    for n in normals.iter_mut() {
        *n = normalise(n.x, n.y, n.z);
    }
}

/// Writes [`face_normal`] of every triangle into `out` (pairs up to the
/// shorter of the two slices).
pub fn face_normals_into(positions: &[Vec3], triangles: &[[u32; 3]], out: &mut [[f32; 3]]) {
    for (o, &t) in out.iter_mut().zip(triangles) {
        *o = face_normal(positions, t);
    }
}

/// The normal of vertex `v` from precomputed face normals (as written by
/// [`face_normals_into`]): the same sum in the same order as
/// [`vertex_normal`], so the same bits.
pub fn vertex_normal_from_faces(
    face_normals: &[[f32; 3]],
    incidence: &VertexTriangles,
    v: usize,
) -> Vec3 {
    let (mut x, mut y, mut z) = (0.0f32, 0.0f32, 0.0f32);
    for &t in incidence.of(v) {
        let n = face_normals[t as usize];
        x += n[0];
        y += n[1];
        z += n[2];
    }
    normalise(x, y, z)
}

fn normalise(x: f32, y: f32, z: f32) -> Vec3 {
    let len = (x * x + y * y + z * z).sqrt();
    if len > 0.0 && len.is_finite() {
        Vec3::new(x / len, y / len, z / len)
    } else {
        Vec3::Y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_normals_point_outwards() {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let inc = VertexTriangles::new(4, &t);
        assert_eq!(inc.of(0), &[0, 1, 2]);
        let n = vertex_normals(&p, &t);
        for (v, nv) in n.iter().enumerate() {
            let one = vertex_normal(&p, &t, &inc, v);
            assert_eq!(
                one.to_array().map(f32::to_bits),
                nv.to_array().map(f32::to_bits)
            );
        }
        let centre = Vec3::splat(0.25);
        for (pi, ni) in p.iter().zip(&n) {
            assert!((ni.length() - 1.0).abs() < 1e-6);
            assert!(ni.dot(*pi - centre) > 0.0);
        }
    }
}
