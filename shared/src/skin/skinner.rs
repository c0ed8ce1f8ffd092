//! The skinning kernel: rebuilds the deformed render mesh from quantised
//! control-point displacements, in full or incrementally, bit-exactly.

use glam::Vec3;

use super::{Influence, SkinError, SkinWeights, WEIGHT_BITS};
use crate::digest::{Digest, Digester};
use crate::mesh::normals::{
    face_normal, face_normals_into, vertex_normal_from_faces, VertexTriangles,
};
use crate::mesh::RenderMesh;
use crate::quant::{QDisp, DISP_QUANTUM_M};

/// What one incremental [`Skinner::update`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UpdateStats {
    /// Control points whose displacement differed from the last build.
    pub changed_points: u32,
    /// Distinct vertices with a non-zero weight on a changed point; their
    /// positions were recomputed (a position may come out unchanged when the
    /// rounded displacement did not change).
    pub vertices_moved: u32,
    /// Vertex normals recomputed: every vertex of a triangle that touches a
    /// moved vertex (0 for a positions-only skinner).
    pub normals_recomputed: u32,
}

/// A skinned mesh: rest data, weights, the integer accumulators and the
/// displacements of the last build, and the deformed positions and normals.
///
/// Position of vertex `j`: `acc_j = sum_i w_ij * d_i` exactly in `i32`
/// (weights sum to 2^15 and `|d| <= 2^15`, so `|acc| <= 2^30`); the
/// displacement in quanta is `(acc_j + 2^14) >> 15` (round half up); then
/// `v'_j = v_j + units * DISP_QUANTUM_M`, one IEEE `f32` add per axis (the
/// product is exact). Normals are [`crate::mesh::normals`] of the deformed
/// positions. Only integer arithmetic and IEEE basic operations in a fixed
/// order are used (no FMA, no transcendentals, no glam arithmetic), so the
/// result is the same bits on every machine and build, and an incremental
/// update gives exactly what a full rebuild of the same displacements gives.
///
/// Memory per vertex (k = 8): 32 B forward weights, ~48 B inverted index
/// (6 B per non-zero influence), 12 B rest position, 12 B accumulator,
/// 12 B position, 12 B normal, 12 B scratch stamps, plus ~24 B face normals
/// and the vertex-triangle incidence when normals are on.
#[derive(Clone, Debug)]
pub struct Skinner {
    rest: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    incidence: VertexTriangles,
    weights: SkinWeights,
    acc: Vec<[i32; 3]>,
    disp: Vec<QDisp>,
    /// `disp` packed for the full kernel.
    table: Vec<[i64; 2]>,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    faces: Vec<[f32; 3]>,
    with_normals: bool,
    // Scratch for incremental updates (reused; no per-update allocation
    // once grown).
    epoch: u32,
    vert_stamp: Vec<u32>,
    tri_stamp: Vec<u32>,
    normal_stamp: Vec<u32>,
    touched: Vec<u32>,
    touched_tris: Vec<u32>,
}

impl Skinner {
    /// A skinner for `mesh` with positions and normals, built for zero
    /// displacement.
    ///
    /// # Errors
    /// [`SkinError::VertexCountMismatch`] if `weights` is for another mesh.
    pub fn new(mesh: &RenderMesh, weights: SkinWeights) -> Result<Self, SkinError> {
        Self::build(mesh, weights, true)
    }

    /// Like [`Skinner::new`] but keeps no normals: [`Skinner::normals`] is
    /// empty and [`Skinner::digest`] covers positions only (for a server that
    /// needs positions only).
    ///
    /// # Errors
    /// [`SkinError::VertexCountMismatch`] if `weights` is for another mesh.
    pub fn positions_only(mesh: &RenderMesh, weights: SkinWeights) -> Result<Self, SkinError> {
        Self::build(mesh, weights, false)
    }

    fn build(
        mesh: &RenderMesh,
        weights: SkinWeights,
        with_normals: bool,
    ) -> Result<Self, SkinError> {
        let nv = mesh.positions.len();
        if weights.vertex_count() != nv {
            return Err(SkinError::VertexCountMismatch {
                weights: weights.vertex_count(),
                mesh: nv,
            });
        }
        let (incidence, triangles, faces, normals) = if with_normals {
            (
                VertexTriangles::new(nv, &mesh.triangles),
                mesh.triangles.clone(),
                vec![[0.0; 3]; mesh.triangles.len()],
                vec![Vec3::ZERO; nv],
            )
        } else {
            (
                VertexTriangles::new(0, &[]),
                Vec::new(),
                Vec::new(),
                Vec::new(),
            )
        };
        let zeros = vec![QDisp::ZERO; weights.control_count()];
        let mut s = Self {
            rest: mesh.positions.clone(),
            tri_stamp: vec![0; triangles.len()],
            normal_stamp: vec![0; if with_normals { nv } else { 0 }],
            triangles,
            incidence,
            acc: vec![[0; 3]; nv],
            disp: zeros.clone(),
            table: vec![[0; 2]; zeros.len()],
            positions: vec![Vec3::ZERO; nv],
            normals,
            faces,
            with_normals,
            epoch: 0,
            vert_stamp: vec![0; nv],
            touched: Vec::new(),
            touched_tris: Vec::new(),
            weights,
        };
        s.rebuild_full(&zeros)?;
        Ok(s)
    }

    /// Recomputes every vertex from `disp` (one entry per control point).
    ///
    /// # Errors
    /// Wrong length or an out-of-range displacement; nothing changes then.
    pub fn rebuild_full(&mut self, disp: &[QDisp]) -> Result<(), SkinError> {
        self.check(disp)?;
        self.disp.copy_from_slice(disp);
        for (t, &d) in self.table.iter_mut().zip(disp) {
            *t = pack(d);
        }
        let infl = self.weights.influences();
        let k = self.weights.influences_per_vertex();
        let (d, r, a, o) = (
            &self.table[..],
            &self.rest[..],
            &mut self.acc[..],
            &mut self.positions[..],
        );
        match k {
            4 => full_kernel::<4>(infl, d, r, a, o),
            6 => full_kernel::<6>(infl, d, r, a, o),
            8 => full_kernel::<8>(infl, d, r, a, o),
            12 => full_kernel::<12>(infl, d, r, a, o),
            16 => full_kernel::<16>(infl, d, r, a, o),
            _ => full_kernel_dyn(k, infl, d, r, a, o),
        }
        if self.with_normals {
            face_normals_into(&self.positions, &self.triangles, &mut self.faces);
            for (v, n) in self.normals.iter_mut().enumerate() {
                *n = vertex_normal_from_faces(&self.faces, &self.incidence, v);
            }
        }
        Ok(())
    }

    /// Brings the mesh to `disp` touching only what changed since the last
    /// build: for each control point whose displacement differs, adds
    /// `w * (d_new - d_old)` to the accumulators of the vertices it
    /// influences (exact integer arithmetic, so order does not matter), then
    /// recomputes those vertices' positions and the normals of their 1-ring.
    /// The result is bit-identical to [`Skinner::rebuild_full`] of `disp`.
    ///
    /// # Errors
    /// Wrong length or an out-of-range displacement; nothing changes then.
    pub fn update(&mut self, disp: &[QDisp]) -> Result<UpdateStats, SkinError> {
        self.check(disp)?;
        let epoch = self.next_epoch();
        self.touched.clear();
        let mut stats = UpdateStats::default();
        for (i, (new, old)) in disp.iter().zip(self.disp.iter_mut()).enumerate() {
            if new == old {
                continue;
            }
            stats.changed_points += 1;
            // |new - old| <= 2^16 per axis. w * delta may exceed i32 and the
            // running sum may transiently leave i32, but the final value is
            // the exact sum (|acc| <= 2^30), so wrapping (mod 2^32)
            // arithmetic lands on it exactly.
            let delta = [
                new.0[0].wrapping_sub(old.0[0]),
                new.0[1].wrapping_sub(old.0[1]),
                new.0[2].wrapping_sub(old.0[2]),
            ];
            let (verts, ws) = self.weights.influenced_by(i);
            for (&v, &w) in verts.iter().zip(ws) {
                let vi = v as usize;
                let w = i32::from(w);
                let a = &mut self.acc[vi];
                a[0] = a[0].wrapping_add(w.wrapping_mul(delta[0]));
                a[1] = a[1].wrapping_add(w.wrapping_mul(delta[1]));
                a[2] = a[2].wrapping_add(w.wrapping_mul(delta[2]));
                let st = &mut self.vert_stamp[vi];
                if *st != epoch {
                    *st = epoch;
                    self.touched.push(v);
                }
            }
            *old = *new;
        }
        for &v in &self.touched {
            let vi = v as usize;
            self.positions[vi] = place(self.rest[vi], self.acc[vi]);
        }
        stats.vertices_moved = self.touched.len() as u32;
        if self.with_normals {
            self.touched_tris.clear();
            for &v in &self.touched {
                for &t in self.incidence.of(v as usize) {
                    let st = &mut self.tri_stamp[t as usize];
                    if *st != epoch {
                        *st = epoch;
                        self.touched_tris.push(t);
                        self.faces[t as usize] =
                            face_normal(&self.positions, self.triangles[t as usize]);
                    }
                }
            }
            for &t in &self.touched_tris {
                for v in self.triangles[t as usize] {
                    let st = &mut self.normal_stamp[v as usize];
                    if *st != epoch {
                        *st = epoch;
                        self.normals[v as usize] =
                            vertex_normal_from_faces(&self.faces, &self.incidence, v as usize);
                        stats.normals_recomputed += 1;
                    }
                }
            }
        }
        Ok(stats)
    }

    /// Deformed vertex positions.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Deformed unit vertex normals (empty for [`Skinner::positions_only`]).
    pub fn normals(&self) -> &[Vec3] {
        &self.normals
    }

    /// The displacements of the last build.
    pub fn displacements(&self) -> &[QDisp] {
        &self.disp
    }

    /// The weights in use.
    pub fn weights(&self) -> &SkinWeights {
        &self.weights
    }

    /// XXH3 of the bit patterns of every vertex's position then normal
    /// (`px py pz nx ny nz`, little-endian), in vertex order; positions only
    /// for a positions-only skinner.
    pub fn digest(&self) -> Digest {
        let mut d = Digester::new();
        let mut buf = [0u8; 24 * 170];
        let per = if self.with_normals { 24 } else { 12 };
        let verts_per_chunk = buf.len() / per;
        for start in (0..self.positions.len()).step_by(verts_per_chunk) {
            let end = (start + verts_per_chunk).min(self.positions.len());
            let mut at = 0;
            for v in start..end {
                let p = self.positions[v];
                let n = self.normals.get(v).copied();
                let vals = [p.x, p.y, p.z];
                for c in vals
                    .into_iter()
                    .chain(n.into_iter().flat_map(|n| [n.x, n.y, n.z]))
                {
                    buf[at..at + 4].copy_from_slice(&c.to_bits().to_le_bytes());
                    at += 4;
                }
            }
            d.bytes(&buf[..at]);
        }
        d.finish()
    }

    fn check(&self, disp: &[QDisp]) -> Result<(), SkinError> {
        if disp.len() != self.disp.len() {
            return Err(SkinError::DisplacementCount {
                expected: self.disp.len(),
                got: disp.len(),
            });
        }
        if let Some(index) = disp.iter().position(|d| !d.is_in_range()) {
            return Err(SkinError::DisplacementOutOfRange { index });
        }
        Ok(())
    }

    fn next_epoch(&mut self) -> u32 {
        if self.epoch == u32::MAX {
            self.vert_stamp.fill(0);
            self.tri_stamp.fill(0);
            self.normal_stamp.fill(0);
            self.epoch = 0;
        }
        self.epoch += 1;
        self.epoch
    }
}

/// Rounded shift of an accumulator to displacement quanta, in metres (exact).
#[inline(always)]
fn metres(acc: i32) -> f32 {
    ((acc + (1 << (WEIGHT_BITS - 1))) >> WEIGHT_BITS) as f32 * DISP_QUANTUM_M
}

#[inline(always)]
fn place(rest: Vec3, acc: [i32; 3]) -> Vec3 {
    Vec3::new(
        rest.x + metres(acc[0]),
        rest.y + metres(acc[1]),
        rest.z + metres(acc[2]),
    )
}

/// Packs a displacement for the kernel: `x + y * 2^32` (one `i64`, so one
/// multiply scales both axes) and `z`. Because every partial sum of
/// `w * x` and `w * y` stays within ±2^30, `sum w * packed` is exactly
/// `ax + ay * 2^32` and both halves can be recovered (see [`unpack`]).
#[inline(always)]
fn pack(d: QDisp) -> [i64; 2] {
    let [x, y, z] = d.0;
    [i64::from(x).wrapping_add(i64::from(y) << 32), i64::from(z)]
}

/// Splits `ax + ay * 2^32` back into `(ax, ay)`.
#[inline(always)]
fn unpack(xy: i64) -> (i32, i32) {
    let ax = xy as i32;
    let ay = (xy.wrapping_sub(i64::from(ax)) >> 32) as i32;
    (ax, ay)
}

/// One vertex of the full kernel: the exact integer sum of its influences,
/// kept as its accumulator, and its position.
#[inline(always)]
fn skin_vertex(ch: &[Influence], table: &[[i64; 2]], r: Vec3, a: &mut [i32; 3], o: &mut Vec3) {
    let (mut xy, mut z) = (0i64, 0i64);
    for inf in ch {
        let d = table[inf.index as usize];
        let w = i64::from(inf.weight);
        xy = xy.wrapping_add(w.wrapping_mul(d[0]));
        z = z.wrapping_add(w.wrapping_mul(d[1]));
    }
    let (x, y) = unpack(xy);
    *a = [x, y, z as i32];
    *o = place(r, *a);
}

/// The full kernel for a compile-time `K` (unrolled inner loop).
fn full_kernel<const K: usize>(
    infl: &[Influence],
    table: &[[i64; 2]],
    rest: &[Vec3],
    acc: &mut [[i32; 3]],
    out: &mut [Vec3],
) {
    for (((ch, a), r), o) in infl.chunks_exact(K).zip(acc).zip(rest).zip(out) {
        skin_vertex(ch, table, *r, a, o);
    }
}

/// The full kernel for any `k`.
fn full_kernel_dyn(
    k: usize,
    infl: &[Influence],
    table: &[[i64; 2]],
    rest: &[Vec3],
    acc: &mut [[i32; 3]],
    out: &mut [Vec3],
) {
    if k == 0 {
        return;
    }
    for (((ch, a), r), o) in infl.chunks_exact(k).zip(acc).zip(rest).zip(out) {
        skin_vertex(ch, table, *r, a, o);
    }
}
