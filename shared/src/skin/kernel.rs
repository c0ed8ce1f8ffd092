//! The packed forward table and the per-vertex skinning kernel, in two real
//! code paths that give the same bits: 128-bit SIMD (`wide`, SSE2 `pmaddwd`
//! on x86-64) and plain scalar integers (`--features scalar-math`).
//!
//! Layout (per vertex, `s` slots, `s` = `k` rounded up to even, padding slots
//! have weight 0 on point 0):
//! - `s` control indices as `u8` when there are at most 256 control points,
//!   else `u16`;
//! - `s` weights as *negated* `i16` (`-w`, so `w = 2^15` fits), two per `u32`
//!   (slot `2p` in the low half, `2p + 1` in the high half).
//!
//! So the full kernel reads `3 s` bytes of weights (`u8` indices) plus the
//! 12-byte rest position and writes the 12-byte position: 48 B per vertex
//! for `k = 8` (the previous layout read 32 + 12 and wrote 24).
//!
//! The arithmetic is exact integer arithmetic, so its grouping does not
//! matter: `|d| <= 2^12` (`DISP_LIMIT_Q`) and the weights sum to `2^15`, so
//! every partial sum of `w * d` lies within `±2^27`. The SIMD path holds a
//! displacement as `i16` lanes `[dx, 0, dy, 0, dz, 0, 0, 0]` (point `a`) or
//! `[0, dx, 0, dy, 0, dz, 0, 0]` (point `b`); OR-ing the two gives a pair,
//! and one `pmaddwd` against `[-wa, -wb, ...]` adds `-(wa·da + wb·db)` per
//! axis into an `i32` lane. The end of both paths is the same: quanta
//! `(acc + 2^14) >> 15`, converted to `f32` (exact), times `DISP_QUANTUM_M`
//! (a power of two: exact), plus the rest coordinate (one IEEE add).

use glam::Vec3;
use wide::{f32x4, i16x8, i32x4};

use super::{SkinWeights, WEIGHT_BITS};
use crate::quant::{QDisp, DISP_QUANTUM_M};

/// Whether the SIMD path runs (both paths are always compiled; the unit
/// tests compare them in every build).
pub(super) const USE_SIMD: bool = !cfg!(feature = "scalar-math");

const HALF: i32 = 1 << (WEIGHT_BITS - 1);

/// Most control points for which the kernel looks pairs up in one table of
/// `N²` pair vectors (256 KB at 128 points; it stays in L2).
pub(super) const PAIR_TABLE_MAX_POINTS: usize = 128;

/// Control indices, narrowed to the smallest type that names every point.
#[derive(Clone, Debug)]
enum Indices {
    /// At most [`PAIR_TABLE_MAX_POINTS`] control points: one `u16`
    /// `a·N + b` per pair of slots `(a, b)` (the same 2 bytes as two `u8`).
    Pairs(Vec<u16>, usize),
    /// At most 256 control points.
    U8(Vec<u8>),
    /// More.
    U16(Vec<u16>),
}

/// The forward weights packed for the kernel (see the module docs).
#[derive(Clone, Debug)]
pub(super) struct Packed {
    slots: usize,
    indices: Indices,
    pairs: Vec<u32>,
}

impl Packed {
    pub(super) fn new(w: &SkinWeights) -> Self {
        let k = w.influences_per_vertex();
        let slots = k + (k & 1);
        let nv = w.vertex_count();
        let mut idx: Vec<u16> = Vec::with_capacity(nv * slots);
        let mut pairs: Vec<u32> = Vec::with_capacity(nv * slots / 2);
        for v in 0..nv {
            let infl = w.of_vertex(v);
            let slot = |i: usize| {
                infl.get(i).map_or((0u16, 0u16), |inf| {
                    // -w as i16, stored as its u16 bit pattern (-2^15 fits).
                    (inf.index, (-i32::from(inf.weight)) as i16 as u16)
                })
            };
            for p in 0..slots / 2 {
                let (ia, wa) = slot(2 * p);
                let (ib, wb) = slot(2 * p + 1);
                idx.push(ia);
                idx.push(ib);
                pairs.push(u32::from(wa) | (u32::from(wb) << 16));
            }
        }
        let n = w.control_count();
        let indices = if n <= PAIR_TABLE_MAX_POINTS {
            Indices::Pairs(
                idx.chunks_exact(2)
                    .map(|ab| ab[0] * n as u16 + ab[1])
                    .collect(),
                n,
            )
        } else if n <= 256 {
            Indices::U8(idx.iter().map(|&i| i as u8).collect())
        } else {
            Indices::U16(idx)
        };
        Self {
            slots,
            indices,
            pairs,
        }
    }

    /// Bytes the full kernel reads and writes per vertex: indices and
    /// weights, the rest position read, the position written.
    pub(super) fn kernel_bytes_per_vertex(&self) -> usize {
        let idx = match self.indices {
            Indices::Pairs(..) | Indices::U8(_) => 1,
            Indices::U16(_) => 2,
        };
        self.slots * (idx + 2) + 2 * size_of::<Vec3>()
    }

    /// Positions of the vertices `first..first + out.len()`.
    pub(super) fn skin_range(&self, table: &Table, rest: &[Vec3], first: usize, out: &mut [Vec3]) {
        let s = self.slots;
        let n = out.len();
        let pairs = &self.pairs[first * s / 2..(first + n) * s / 2];
        let rest = &rest[first..first + n];
        match &self.indices {
            Indices::Pairs(i, _) if USE_SIMD => {
                let i = &i[first * s / 2..(first + n) * s / 2];
                let t = &table.pairs[..];
                match s {
                    4 => run_pairs::<2>(i, pairs, t, rest, out),
                    6 => run_pairs::<3>(i, pairs, t, rest, out),
                    8 => run_pairs::<4>(i, pairs, t, rest, out),
                    12 => run_pairs::<6>(i, pairs, t, rest, out),
                    16 => run_pairs::<8>(i, pairs, t, rest, out),
                    _ => run_pairs_dyn(s / 2, i, pairs, t, rest, out),
                }
            }
            Indices::Pairs(i, points) => {
                let i = &i[first * s / 2..(first + n) * s / 2];
                for (((ij, p), r), o) in i
                    .chunks_exact(s / 2)
                    .zip(pairs.chunks_exact(s / 2))
                    .zip(rest)
                    .zip(out.iter_mut())
                {
                    *o = vertex_scalar_pairs(ij, p, *points, table, *r);
                }
            }
            Indices::U8(i) if USE_SIMD => {
                let i = &i[first * s..(first + n) * s];
                match s {
                    4 => run_u8::<4, 2>(i, pairs, table, rest, out),
                    6 => run_u8::<6, 3>(i, pairs, table, rest, out),
                    8 => run_u8::<8, 4>(i, pairs, table, rest, out),
                    12 => run_u8::<12, 6>(i, pairs, table, rest, out),
                    16 => run_u8::<16, 8>(i, pairs, table, rest, out),
                    _ => dispatch(s, i, pairs, table, rest, out),
                }
            }
            Indices::U8(i) => dispatch(s, &i[first * s..(first + n) * s], pairs, table, rest, out),
            Indices::U16(i) => dispatch(s, &i[first * s..(first + n) * s], pairs, table, rest, out),
        }
    }
}

/// The displacements of one build in both kernels' forms.
#[derive(Clone, Debug)]
pub(super) struct Table {
    n: usize,
    /// Per point: `[lo, hi]` (see the module docs).
    simd: Vec<[i16x8; 2]>,
    /// Per pair of points `(a, b)` at `a·n + b`: `lo[a] | hi[b]`, for at
    /// most [`PAIR_TABLE_MAX_POINTS`] points (else empty).
    pairs: Vec<i16x8>,
    scalar: Vec<[i32; 3]>,
}

impl Table {
    /// A table for `n` control points (zero displacement); at least 256
    /// entries so that a `u8` index never leaves it.
    pub(super) fn new(n: usize) -> Self {
        let len = n.max(256);
        // 2^16 entries whatever n (a `u16` pair index then needs no bounds
        // check); only the first n² are ever written or read, so the rest
        // stays untouched zeroed memory.
        let pairs = if n <= PAIR_TABLE_MAX_POINTS {
            1 << 16
        } else {
            0
        };
        Self {
            n,
            simd: vec![[i16x8::ZERO; 2]; len],
            pairs: vec![i16x8::ZERO; pairs],
            scalar: vec![[0; 3]; len],
        }
    }

    /// Sets every point from `disp` (one per point, in range).
    pub(super) fn set_all(&mut self, disp: &[QDisp]) {
        for (i, &d) in disp.iter().enumerate() {
            self.set_point(i, d);
        }
        if !self.pairs.is_empty() {
            let n = self.n;
            for (a, row) in self.pairs[..n * n].chunks_exact_mut(n).enumerate() {
                let lo = self.simd[a][0];
                for (p, s) in row.iter_mut().zip(&self.simd) {
                    *p = lo | s[1];
                }
            }
        }
    }

    /// Sets point `i` (in range: `|d| <= 2^12`, checked by the caller),
    /// with its row and column of the pair table.
    pub(super) fn set(&mut self, i: usize, d: QDisp) {
        self.set_point(i, d);
        if !self.pairs.is_empty() {
            let n = self.n;
            let [lo, hi] = self.simd[i];
            for (p, s) in self.pairs[i * n..(i + 1) * n].iter_mut().zip(&self.simd) {
                *p = lo | s[1];
            }
            for (a, s) in self.simd[..n].iter().enumerate() {
                self.pairs[a * n + i] = s[0] | hi;
            }
        }
    }

    fn set_point(&mut self, i: usize, d: QDisp) {
        let [x, y, z] = d.0.map(|c| c as i16);
        self.simd[i] = [
            i16x8::new([x, 0, y, 0, z, 0, 0, 0]),
            i16x8::new([0, x, 0, y, 0, z, 0, 0]),
        ];
        self.scalar[i] = d.0;
    }
}

/// Anything that names a control point.
pub(super) trait ControlIndex: Copy {
    fn at(self) -> usize;
}

impl ControlIndex for u8 {
    #[inline(always)]
    fn at(self) -> usize {
        usize::from(self)
    }
}

impl ControlIndex for u16 {
    #[inline(always)]
    fn at(self) -> usize {
        usize::from(self)
    }
}

/// The full kernel with the slot count as a constant where it is common
/// (unrolled inner loop).
fn dispatch<I: ControlIndex>(
    s: usize,
    idx: &[I],
    pairs: &[u32],
    table: &Table,
    rest: &[Vec3],
    out: &mut [Vec3],
) {
    match s {
        4 => run::<I, 4, 2>(idx, pairs, table, rest, out),
        6 => run::<I, 6, 3>(idx, pairs, table, rest, out),
        8 => run::<I, 8, 4>(idx, pairs, table, rest, out),
        12 => run::<I, 12, 6>(idx, pairs, table, rest, out),
        16 => run::<I, 16, 8>(idx, pairs, table, rest, out),
        0 => out.copy_from_slice(rest),
        _ => {
            for (((i, p), r), o) in idx
                .chunks_exact(s)
                .zip(pairs.chunks_exact(s / 2))
                .zip(rest)
                .zip(out)
            {
                *o = vertex(i, p, table, *r);
            }
        }
    }
}

fn run<I: ControlIndex, const S: usize, const P: usize>(
    idx: &[I],
    pairs: &[u32],
    table: &Table,
    rest: &[Vec3],
    out: &mut [Vec3],
) {
    for (((i, p), r), o) in idx
        .chunks_exact(S)
        .zip(pairs.chunks_exact(P))
        .zip(rest)
        .zip(out)
    {
        *o = vertex(i, p, table, *r);
    }
}

/// The SIMD kernel for `u8` indices into a 256-entry table (no bounds
/// checks), `S` slots, `P = S / 2` pairs.
fn run_u8<const S: usize, const P: usize>(
    idx: &[u8],
    pairs: &[u32],
    table: &Table,
    rest: &[Vec3],
    out: &mut [Vec3],
) {
    let Ok(t) = <&[[i16x8; 2]; 256]>::try_from(&table.simd[..256]) else {
        return;
    };
    for (((i, p), r), o) in idx
        .chunks_exact(S)
        .zip(pairs.chunks_exact(P))
        .zip(rest)
        .zip(out)
    {
        let mut s = i32x4::ZERO;
        for q in 0..P {
            let d = t[usize::from(i[2 * q])][0] | t[usize::from(i[2 * q + 1])][1];
            let w: i16x8 = wide::bytemuck::cast(i32x4::splat(p[q] as i32));
            s += d.dot(w);
        }
        *o = finish_simd(s, *r);
    }
}

/// The SIMD kernel over the pair table: one load and one `pmaddwd` per
/// pair of influences, `P` pairs per vertex; four vertices per step so that
/// their rest positions are read and their positions written as three
/// 16-byte vectors (the per-lane arithmetic is the same as [`finish_simd`]).
fn run_pairs<const P: usize>(
    idx: &[u16],
    pairs: &[u32],
    t: &[i16x8],
    rest: &[Vec3],
    out: &mut [Vec3],
) {
    let Ok(t) = <&[i16x8; 1 << 16]>::try_from(t) else {
        return run_pairs_dyn(P, idx, pairs, t, rest, out);
    };
    let sum = |i: &[u16], p: &[u32]| {
        let mut s = i32x4::ZERO;
        for q in 0..P {
            let w: i16x8 = wide::bytemuck::cast(i32x4::splat(p[q] as i32));
            s += t[usize::from(i[q])].dot(w);
        }
        s
    };
    let quarter = out.len() / 4 * 4;
    let (out4, out1) = out.split_at_mut(quarter);
    let (rest4, rest1) = rest.split_at(quarter);
    let (idx4, idx1) = idx.split_at(quarter * P);
    let (pairs4, pairs1) = pairs.split_at(quarter * P);
    let half = i32x4::splat(HALF);
    let quantum = f32x4::splat(DISP_QUANTUM_M);
    for (((i, p), r), o) in idx4
        .chunks_exact(4 * P)
        .zip(pairs4.chunks_exact(4 * P))
        .zip(rest4.chunks_exact(4))
        .zip(out4.chunks_exact_mut(4))
    {
        let (i, p) = (i.split_at(2 * P), p.split_at(2 * P));
        let (i01, i23, p01, p23) = (
            i.0.split_at(P),
            i.1.split_at(P),
            p.0.split_at(P),
            p.1.split_at(P),
        );
        let s = [
            sum(i01.0, p01.0).to_array(),
            sum(i01.1, p01.1).to_array(),
            sum(i23.0, p23.0).to_array(),
            sum(i23.1, p23.1).to_array(),
        ];
        // Four vertices' [x, y, z] as three vectors, AoS order.
        let lanes = [
            [s[0][0], s[0][1], s[0][2], s[1][0]],
            [s[1][1], s[1][2], s[2][0], s[2][1]],
            [s[2][2], s[3][0], s[3][1], s[3][2]],
        ];
        let rs = [
            [r[0].x, r[0].y, r[0].z, r[1].x],
            [r[1].y, r[1].z, r[2].x, r[2].y],
            [r[2].z, r[3].x, r[3].y, r[3].z],
        ];
        let place = |lanes: [i32; 4], rs: [f32; 4]| {
            let q = (half - i32x4::new(lanes)) >> WEIGHT_BITS;
            (f32x4::new(rs) + q.round_float() * quantum).to_array()
        };
        let v = [
            place(lanes[0], rs[0]),
            place(lanes[1], rs[1]),
            place(lanes[2], rs[2]),
        ];
        o[0] = Vec3::new(v[0][0], v[0][1], v[0][2]);
        o[1] = Vec3::new(v[0][3], v[1][0], v[1][1]);
        o[2] = Vec3::new(v[1][2], v[1][3], v[2][0]);
        o[3] = Vec3::new(v[2][1], v[2][2], v[2][3]);
    }
    for (((i, p), r), o) in idx1
        .chunks_exact(P)
        .zip(pairs1.chunks_exact(P))
        .zip(rest1)
        .zip(out1)
    {
        *o = finish_simd(sum(i, p), *r);
    }
}

/// [`run_pairs`] for any number of pairs.
fn run_pairs_dyn(
    per: usize,
    idx: &[u16],
    pairs: &[u32],
    t: &[i16x8],
    rest: &[Vec3],
    out: &mut [Vec3],
) {
    if per == 0 {
        out.copy_from_slice(rest);
        return;
    }
    for (((i, p), r), o) in idx
        .chunks_exact(per)
        .zip(pairs.chunks_exact(per))
        .zip(rest)
        .zip(out)
    {
        let mut s = i32x4::ZERO;
        for (&i, &wp) in i.iter().zip(p) {
            let w: i16x8 = wide::bytemuck::cast(i32x4::splat(wp as i32));
            s += t[usize::from(i)].dot(w);
        }
        *o = finish_simd(s, *r);
    }
}

/// One vertex, scalar, from pair indices `a·n + b`.
#[inline(always)]
fn vertex_scalar_pairs(ij: &[u16], pairs: &[u32], n: usize, table: &Table, rest: Vec3) -> Vec3 {
    let (mut x, mut y, mut z) = (0i32, 0i32, 0i32);
    for (&ab, &wp) in ij.iter().zip(pairs) {
        let ab = usize::from(ab);
        for (i, w) in [(ab / n, wp as u16), (ab % n, (wp >> 16) as u16)] {
            let w = -i32::from(w as i16);
            let d = table.scalar[i];
            x += w * d[0];
            y += w * d[1];
            z += w * d[2];
        }
    }
    Vec3::new(rest.x + metres(x), rest.y + metres(y), rest.z + metres(z))
}

/// Quanta `(acc + 2^14) >> 15` of `s = -acc`, in metres, plus the rest
/// position.
#[inline(always)]
fn finish_simd(s: i32x4, rest: Vec3) -> Vec3 {
    let q = (i32x4::splat(HALF) - s) >> WEIGHT_BITS;
    let p =
        f32x4::new([rest.x, rest.y, rest.z, 0.0]) + q.round_float() * f32x4::splat(DISP_QUANTUM_M);
    let a = p.to_array();
    Vec3::new(a[0], a[1], a[2])
}

#[inline(always)]
fn vertex<I: ControlIndex>(idx: &[I], pairs: &[u32], table: &Table, rest: Vec3) -> Vec3 {
    if USE_SIMD {
        vertex_simd(idx, pairs, table, rest)
    } else {
        vertex_scalar(idx, pairs, table, rest)
    }
}

/// One vertex, 128-bit SIMD: one `pmaddwd` per pair of influences.
#[inline(always)]
pub(super) fn vertex_simd<I: ControlIndex>(
    idx: &[I],
    pairs: &[u32],
    table: &Table,
    rest: Vec3,
) -> Vec3 {
    let mut s = i32x4::ZERO;
    for (ij, &wp) in idx.chunks_exact(2).zip(pairs) {
        let d = table.simd[ij[0].at()][0] | table.simd[ij[1].at()][1];
        let w: i16x8 = wide::bytemuck::cast(i32x4::splat(wp as i32));
        s += d.dot(w);
    }
    // s = -acc per axis.
    finish_simd(s, rest)
}

/// One vertex, scalar integers: `acc = sum w * d` per axis.
#[inline(always)]
pub(super) fn vertex_scalar<I: ControlIndex>(
    idx: &[I],
    pairs: &[u32],
    table: &Table,
    rest: Vec3,
) -> Vec3 {
    let (mut x, mut y, mut z) = (0i32, 0i32, 0i32);
    for (ij, &wp) in idx.chunks_exact(2).zip(pairs) {
        for (i, w) in [(ij[0], wp as u16), (ij[1], (wp >> 16) as u16)] {
            let w = -i32::from(w as i16);
            let d = table.scalar[i.at()];
            x += w * d[0];
            y += w * d[1];
            z += w * d[2];
        }
    }
    Vec3::new(rest.x + metres(x), rest.y + metres(y), rest.z + metres(z))
}

/// Rounded shift of an accumulator to displacement quanta, in metres (exact).
#[inline(always)]
fn metres(acc: i32) -> f32 {
    ((acc + HALF) >> WEIGHT_BITS) as f32 * DISP_QUANTUM_M
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quant::DISP_LIMIT_Q;

    /// The two paths agree bit for bit on random weights and displacements,
    /// extremes included (both index widths, weights of 2^15).
    #[test]
    fn simd_and_scalar_paths_agree() {
        let mut s: u64 = 7;
        let mut next = |m: u64| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) % m
        };
        for n in [3usize, 60, 256, 300] {
            let mut t = Table::new(n);
            for i in 0..n {
                let c = |r: u64| r as i32 - DISP_LIMIT_Q;
                let extreme = i % 7 == 0;
                let d = if extreme {
                    QDisp([DISP_LIMIT_Q, -DISP_LIMIT_Q, if i % 2 == 0 { 1 } else { -1 }])
                } else {
                    QDisp([
                        c(next(2 * DISP_LIMIT_Q as u64 + 1)),
                        c(next(2 * DISP_LIMIT_Q as u64 + 1)),
                        c(next(2 * DISP_LIMIT_Q as u64 + 1)),
                    ])
                };
                t.set(i, d);
            }
            for case in 0..2000 {
                // Weights summing to 2^15 over 8 slots (sometimes one slot
                // holds all of it).
                let mut w = [0u32; 8];
                if case % 5 == 0 {
                    w[(case / 5) % 8] = 1 << 15;
                } else {
                    let mut left = 1u32 << 15;
                    for x in w.iter_mut().take(7) {
                        *x = next(u64::from(left) + 1) as u32;
                        left -= *x;
                    }
                    w[7] = left;
                }
                let idx16: Vec<u16> = (0..8).map(|_| next(n as u64) as u16).collect();
                let pairs: Vec<u32> = (0..4)
                    .map(|p| {
                        let a = (-(w[2 * p] as i32)) as i16 as u16;
                        let b = (-(w[2 * p + 1] as i32)) as i16 as u16;
                        u32::from(a) | (u32::from(b) << 16)
                    })
                    .collect();
                let rest = Vec3::new(
                    next(1000) as f32 * 0.013 - 6.0,
                    next(1000) as f32 * 0.007 - 3.0,
                    -(next(1000) as f32) * 0.011,
                );
                let a = vertex_simd(&idx16, &pairs, &t, rest);
                let b = vertex_scalar(&idx16, &pairs, &t, rest);
                assert_eq!(
                    a.to_array().map(f32::to_bits),
                    b.to_array().map(f32::to_bits)
                );
                if n <= PAIR_TABLE_MAX_POINTS {
                    let ab: Vec<u16> = idx16
                        .chunks_exact(2)
                        .map(|p| p[0] * n as u16 + p[1])
                        .collect();
                    let mut out = [Vec3::ZERO];
                    run_pairs::<4>(&ab, &pairs, &t.pairs, &[rest], &mut out);
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        out[0].to_array().map(f32::to_bits)
                    );
                    run_pairs_dyn(4, &ab, &pairs, &t.pairs, &[rest], &mut out);
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        out[0].to_array().map(f32::to_bits)
                    );
                    let c = vertex_scalar_pairs(&ab, &pairs, n, &t, rest);
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        c.to_array().map(f32::to_bits)
                    );
                }
                if n <= 256 {
                    let idx8: Vec<u8> = idx16.iter().map(|&i| i as u8).collect();
                    let c = vertex_simd(&idx8, &pairs, &t, rest);
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        c.to_array().map(f32::to_bits)
                    );
                }
                // And both are today's formula: rest + round(sum w d / 2^15) quanta.
                let mut acc = [0i64; 3];
                for (j, &i) in idx16.iter().enumerate() {
                    for (ax, a) in acc.iter_mut().enumerate() {
                        *a += i64::from(w[j]) * i64::from(t.scalar[usize::from(i)][ax]);
                    }
                }
                let want = Vec3::new(
                    rest.x + metres(acc[0] as i32),
                    rest.y + metres(acc[1] as i32),
                    rest.z + metres(acc[2] as i32),
                );
                assert_eq!(
                    a.to_array().map(f32::to_bits),
                    want.to_array().map(f32::to_bits)
                );
            }
        }
    }
}
