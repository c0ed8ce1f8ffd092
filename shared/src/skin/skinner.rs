//! The skinning kernel: rebuilds the deformed render mesh from quantised
//! control-point displacements, in full or incrementally, bit-exactly.

use glam::Vec3;

use super::kernel::{Packed, Table};
use super::{SkinError, SkinWeights};
use crate::digest::{Digest, Digester};
use crate::mesh::normals::{
    face_and_vertex_normals_into, face_normal, face_normals_into, vertex_normal_from_faces,
    VertexTriangles,
};
use crate::mesh::RenderMesh;
use crate::quant::QDisp;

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

/// A skinned mesh: rest data, the packed weights, the displacements of the
/// last build, and the deformed positions and normals.
///
/// Position of vertex `j`: `acc_j = sum_i w_ij * d_i` exactly in `i32`
/// (weights sum to 2^15 and `|d| <= 2^12`, so `|acc| <= 2^27`); the
/// displacement in quanta is `(acc_j + 2^14) >> 15` (round half up); then
/// `v'_j = v_j + units * DISP_QUANTUM_M`, one IEEE `f32` add per axis (the
/// product is exact). Normals are [`crate::mesh::normals`] of the deformed
/// positions. Only integer arithmetic and IEEE basic operations in a fixed
/// order are used (no FMA, no transcendentals, no glam arithmetic), so the
/// result is the same bits on every machine and build (SIMD or
/// `scalar-math`: two code paths, see `kernel`), and an incremental update
/// recomputes each moved vertex with the same function a full rebuild uses.
///
/// Memory per vertex (k = 8, at most 256 control points): 24 B packed
/// weights (`u8` index and `i16` weight per slot), ~48 B inverted index
/// (the `SkinWeights` kept for [`Skinner::weights`] and incremental updates),
/// 12 B rest position, 12 B position, 12 B normal, plus ~24 B face normals
/// and the vertex-triangle incidence when normals are on. The full kernel
/// reads 36 B and writes 12 B per vertex ([`Skinner::kernel_bytes_per_vertex`]);
/// no accumulator is stored.
#[derive(Clone, Debug)]
pub struct Skinner {
    rest: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    incidence: VertexTriangles,
    weights: SkinWeights,
    packed: Packed,
    disp: Vec<QDisp>,
    /// `disp` in the kernel's forms.
    table: Table,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    faces: Vec<[f32; 3]>,
    with_normals: bool,
    // Scratch for incremental updates (reused; no per-update allocation
    // once grown): vertices moved, triangles touched, normals to redo.
    moved: Marks,
    tris: Marks,
    renormal: Marks,
}

/// A set of indices that is cleared in time proportional to what was put
/// in it and drained in ascending order (so the memory it points into is
/// walked forwards).
#[derive(Clone, Debug, Default)]
struct Marks {
    bits: Vec<u64>,
    words: Vec<u32>,
}

impl Marks {
    fn new(len: usize) -> Self {
        Self {
            bits: vec![0; len.div_ceil(64)],
            words: Vec::new(),
        }
    }

    /// Adds `i`; whether it was new.
    #[inline]
    fn insert(&mut self, i: u32) -> bool {
        let (w, b) = ((i / 64) as usize, i % 64);
        let word = &mut self.bits[w];
        if *word == 0 {
            self.words.push(w as u32);
        }
        let new = *word & (1 << b) == 0;
        *word |= 1 << b;
        new
    }

    /// Calls `f` on every index, ascending, and empties the set.
    fn drain(&mut self, mut f: impl FnMut(u32)) {
        self.words.sort_unstable();
        for &w in &self.words {
            let mut word = std::mem::take(&mut self.bits[w as usize]);
            while word != 0 {
                f(w * 64 + word.trailing_zeros());
                word &= word - 1;
            }
        }
        self.words.clear();
    }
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
            moved: Marks::new(nv),
            tris: Marks::new(triangles.len()),
            renormal: Marks::new(if with_normals { nv } else { 0 }),
            triangles,
            incidence,
            packed: Packed::new(&weights),
            disp: zeros.clone(),
            table: Table::new(zeros.len()),
            positions: vec![Vec3::ZERO; nv],
            normals,
            faces,
            with_normals,
            weights,
        };
        s.rebuild_full(&zeros)?;
        Ok(s)
    }

    /// Bytes the full positions kernel reads and writes per vertex (packed
    /// weights and rest position read, position written).
    pub fn kernel_bytes_per_vertex(&self) -> usize {
        self.packed.kernel_bytes_per_vertex()
    }

    /// Recomputes every vertex from `disp` (one entry per control point).
    ///
    /// # Errors
    /// Wrong length or an out-of-range displacement; nothing changes then.
    pub fn rebuild_full(&mut self, disp: &[QDisp]) -> Result<(), SkinError> {
        self.rebuild_full_threaded(disp, 1)
    }

    /// [`Skinner::rebuild_full`] on up to `threads` threads (scoped; each
    /// takes one contiguous range of vertices, then of triangles, then of
    /// vertex normals). Every vertex, face and normal is computed by the
    /// same function from the same inputs as on one thread, so the result is
    /// bit-identical for any `threads`.
    ///
    /// # Errors
    /// Wrong length or an out-of-range displacement; nothing changes then.
    pub fn rebuild_full_threaded(
        &mut self,
        disp: &[QDisp],
        threads: usize,
    ) -> Result<(), SkinError> {
        self.check(disp)?;
        self.disp.copy_from_slice(disp);
        self.table.set_all(disp);
        let threads = threads.max(1);
        let (packed, table, rest) = (&self.packed, &self.table, &self.rest[..]);
        par_chunks(&mut self.positions, threads, |first, out| {
            packed.skin_range(table, rest, first, out);
        });
        if self.with_normals && threads == 1 {
            // One pass over the triangles in order (same bits as the
            // per-vertex gather below).
            face_and_vertex_normals_into(
                &self.positions,
                &self.triangles,
                &mut self.faces,
                &mut self.normals,
            );
        } else if self.with_normals {
            let (positions, triangles) = (&self.positions[..], &self.triangles[..]);
            par_chunks(&mut self.faces, threads, |first, out| {
                face_normals_into(positions, &triangles[first..first + out.len()], out);
            });
            let (faces, incidence) = (&self.faces[..], &self.incidence);
            par_chunks(&mut self.normals, threads, |first, out| {
                for (j, n) in out.iter_mut().enumerate() {
                    *n = vertex_normal_from_faces(faces, incidence, first + j);
                }
            });
        }
        Ok(())
    }

    /// Brings the mesh to `disp` touching only what changed since the last
    /// build: every vertex with a non-zero weight on a control point whose
    /// displacement differs is recomputed (ascending vertex order, with the
    /// full kernel's own per-vertex function), then the face normals of the
    /// triangles around them and the vertex normals of those triangles'
    /// corners. The result is bit-identical to [`Skinner::rebuild_full`] of
    /// `disp`, and the cost is proportional to the vertices moved.
    ///
    /// # Errors
    /// Wrong length or an out-of-range displacement; nothing changes then.
    pub fn update(&mut self, disp: &[QDisp]) -> Result<UpdateStats, SkinError> {
        self.check(disp)?;
        let mut stats = UpdateStats::default();
        for (i, (new, old)) in disp.iter().zip(self.disp.iter_mut()).enumerate() {
            if new == old {
                continue;
            }
            stats.changed_points += 1;
            *old = *new;
            self.table.set(i, *new);
            for &v in self.weights.influenced_by(i).0 {
                self.moved.insert(v);
            }
        }
        // Moved vertices in ascending runs, each skinned by the full kernel.
        let (packed, table, rest) = (&self.packed, &self.table, &self.rest);
        let positions = &mut self.positions;
        let with_normals = self.with_normals;
        let (incidence, tris) = (&self.incidence, &mut self.tris);
        let mut moved = 0u32;
        let mut run: Option<(usize, usize)> = None;
        let mut flush = |(a, b): (usize, usize)| {
            packed.skin_range(table, rest, a, &mut positions[a..b]);
        };
        self.moved.drain(|v| {
            let vi = v as usize;
            moved += 1;
            run = match run {
                Some((a, b)) if b == vi => Some((a, vi + 1)),
                Some(r) => {
                    flush(r);
                    Some((vi, vi + 1))
                }
                None => Some((vi, vi + 1)),
            };
            if with_normals {
                for &t in incidence.of(vi) {
                    tris.insert(t);
                }
            }
        });
        if let Some(r) = run {
            flush(r);
        }
        stats.vertices_moved = moved;
        if self.with_normals {
            let (faces, triangles, renormal) =
                (&mut self.faces, &self.triangles, &mut self.renormal);
            let positions = &self.positions;
            self.tris.drain(|t| {
                let tri = triangles[t as usize];
                faces[t as usize] = face_normal(positions, tri);
                for v in tri {
                    renormal.insert(v);
                }
            });
            let (faces, normals) = (&self.faces, &mut self.normals);
            let mut count = 0u32;
            self.renormal.drain(|v| {
                normals[v as usize] = vertex_normal_from_faces(faces, incidence, v as usize);
                count += 1;
            });
            stats.normals_recomputed = count;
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
}

/// Splits `out` into at most `threads` contiguous chunks and calls
/// `f(first_index, chunk)` on each, on scoped threads when more than one.
fn par_chunks<T: Send>(out: &mut [T], threads: usize, f: impl Fn(usize, &mut [T]) + Sync) {
    let n = out.len();
    // Small jobs are not worth a thread.
    let threads = threads.min(n.div_ceil(16_384)).max(1);
    if threads == 1 {
        f(0, out);
        return;
    }
    let chunk = n.div_ceil(threads);
    std::thread::scope(|scope| {
        let f = &f;
        for (c, part) in out.chunks_mut(chunk).enumerate() {
            scope.spawn(move || f(c * chunk, part));
        }
    });
}
