//! The elements' XPBD projections four at a time, with the same bits as
//! projecting them one after another in their original order.
//!
//! Gauss-Seidel over the elements is sequential: each element reads the
//! positions the earlier ones wrote. But two elements that share no node
//! commute exactly (neither reads what the other writes), so any order that
//! keeps, for every node, the original order of the elements touching it
//! gives the same result. [`Levels`] is such an order: an element's level is
//! one more than the highest level of the earlier elements it shares a node
//! with (inner-layer nodes included), so the elements of one level touch
//! disjoint nodes and the levels run in ascending order. Within a level the
//! elements are projected in lanes of `f32x4`, each lane doing exactly the
//! scalar [`Tet::project`]'s IEEE operations in the same order (glam's `Mat3`
//! and `Vec3` are scalar and their operation order is spelled out below), so
//! every lane ends with the bits the scalar code gives. The last one to three
//! elements of a level take a four-lane step whose spare lanes write nothing.
//!
//! The plastic flow's strain norms are batched the same way
//! ([`strain_norms`]): every element computes its norm in a lane, with the
//! bits of the scalar [`Tet::strain`]; the flow itself (`prism_flow`) reads
//! them, and only the few elements that yield go on to scalar code.

use glam::Vec3;
use wide::f32x4;

use super::tet::Tet;

const SQRT_3: f32 = 1.732_050_8;

/// The elements in level order (see the module docs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct Levels {
    /// Element indices, level after level, ascending within a level.
    order: Vec<u32>,
    /// Where each level starts in `order` (plus the end).
    starts: Vec<u32>,
}

impl Levels {
    pub(super) fn new(tets: &[Tet], nodes: usize) -> Self {
        let mut last = vec![0u32; nodes];
        let mut level = Vec::with_capacity(tets.len());
        for t in tets {
            let l = t.nodes.iter().map(|&n| last[n as usize]).max().unwrap_or(0) + 1;
            for &n in &t.nodes {
                last[n as usize] = l;
            }
            level.push(l);
        }
        let levels = level.iter().copied().max().unwrap_or(0) as usize;
        let mut starts = vec![0u32; levels + 2];
        for &l in &level {
            starts[l as usize + 1] += 1;
        }
        for i in 1..starts.len() {
            starts[i] += starts[i - 1];
        }
        let mut fill = starts.clone();
        let mut order = vec![0u32; tets.len()];
        for (i, &l) in level.iter().enumerate() {
            let slot = &mut fill[l as usize];
            order[*slot as usize] = i as u32;
            *slot += 1;
        }
        starts.remove(0);
        Self { order, starts }
    }

    /// The element indices of each level.
    fn levels(&self) -> impl Iterator<Item = &[u32]> {
        self.starts
            .windows(2)
            .map(|w| &self.order[w[0] as usize..w[1] as usize])
    }
}

/// Three lanes-of-four vectors: one `Vec3` per lane.
#[derive(Clone, Copy)]
struct V3 {
    x: f32x4,
    y: f32x4,
    z: f32x4,
}

impl V3 {
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    fn neg(self) -> Self {
        Self {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }

    #[inline(always)]
    fn scale(self, s: f32x4) -> Self {
        Self {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    /// glam `Vec3::dot`: `(x·x' + y·y') + z·z'`.
    #[inline(always)]
    fn dot(self, o: Self) -> f32x4 {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }

    /// glam `Vec3::cross`.
    #[inline(always)]
    fn cross(self, o: Self) -> Self {
        Self {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }

    #[inline(always)]
    fn select(mask: f32x4, a: Self, b: Self) -> Self {
        Self {
            x: mask.select(a.x, b.x),
            y: mask.select(a.y, b.y),
            z: mask.select(a.z, b.z),
        }
    }
}

/// A 3×3 matrix per lane, as columns (glam `Mat3` layout).
#[derive(Clone, Copy)]
struct M3([V3; 3]);

impl M3 {
    /// glam `Mat3 * Vec3`: `(c0·v.x + c1·v.y) + c2·v.z`.
    #[inline(always)]
    fn mul_vec(&self, v: V3) -> V3 {
        let [a, b, c] = self.0;
        a.scale(v.x).add(b.scale(v.y)).add(c.scale(v.z))
    }

    /// glam `Mat3 * Mat3`.
    #[inline(always)]
    fn mul(&self, r: &Self) -> Self {
        Self([
            self.mul_vec(r.0[0]),
            self.mul_vec(r.0[1]),
            self.mul_vec(r.0[2]),
        ])
    }

    #[inline(always)]
    fn transpose(&self) -> Self {
        let [a, b, c] = self.0;
        Self([
            V3 {
                x: a.x,
                y: b.x,
                z: c.x,
            },
            V3 {
                x: a.y,
                y: b.y,
                z: c.y,
            },
            V3 {
                x: a.z,
                y: b.z,
                z: c.z,
            },
        ])
    }

    /// `(|c0|² + |c1|²) + |c2|²`, each `|c|²` glam's `length_squared`.
    #[inline(always)]
    fn frobenius2(&self) -> f32x4 {
        let [a, b, c] = self.0;
        a.dot(a) + b.dot(b) + c.dot(c)
    }
}

#[inline(always)]
fn lanes(f: impl Fn(usize) -> f32) -> f32x4 {
    f32x4::new([f(0), f(1), f(2), f(3)])
}

#[inline(always)]
fn gather(pos: &[Vec3], idx: &[[usize; 4]; 4], corner: usize) -> V3 {
    V3 {
        x: lanes(|l| pos[idx[l][corner]].x),
        y: lanes(|l| pos[idx[l][corner]].y),
        z: lanes(|l| pos[idx[l][corner]].z),
    }
}

#[inline(always)]
fn node_indices(tets: &[&Tet; 4]) -> [[usize; 4]; 4] {
    let one = |t: &Tet| {
        let [a, b, c, d] = t.nodes;
        [a as usize, b as usize, c as usize, d as usize]
    };
    [one(tets[0]), one(tets[1]), one(tets[2]), one(tets[3])]
}

#[inline(always)]
fn gather_all(pos: &[Vec3], idx: &[[usize; 4]; 4]) -> [V3; 4] {
    [
        gather(pos, idx, 0),
        gather(pos, idx, 1),
        gather(pos, idx, 2),
        gather(pos, idx, 3),
    ]
}

#[inline(always)]
fn rest_inv(tets: [&Tet; 4]) -> M3 {
    let col = |c: usize| V3 {
        x: lanes(|l| tets[l].rest_inv.col(c).x),
        y: lanes(|l| tets[l].rest_inv.col(c).y),
        z: lanes(|l| tets[l].rest_inv.col(c).z),
    };
    M3([col(0), col(1), col(2)])
}

/// `F = edges(x) · rest_inv` (scalar: `Mat3::from_cols(x1 - x0, ..) * rest_inv`).
#[inline(always)]
fn deformation(x: &[V3; 4], ri: &M3) -> M3 {
    M3([x[1].sub(x[0]), x[2].sub(x[0]), x[3].sub(x[0])]).mul(ri)
}

/// Up to four elements' [`Tet::project`] (XPBD) in lanes: the same bits.
/// Only the first `used` lanes write (the others repeat lane 0's element and
/// are dropped).
fn project4(
    tets: [&Tet; 4],
    lambda: &mut [[f32; 2]],
    ids: [usize; 4],
    used: usize,
    pos: &mut [Vec3],
    inv_mass: &[f32],
    inv_h2: f32,
) {
    let idx = node_indices(&tets);
    let wc = |c: usize| lanes(|l| inv_mass[idx[l][c]]);
    let w = [wc(0), wc(1), wc(2), wc(3)];
    let mut x = gather_all(pos, &idx);
    let ri = rest_inv(tets);
    let rit = ri.transpose();
    let inv_h2 = f32x4::splat(inv_h2);
    let one = f32x4::splat(1.0);
    // k: the constraint (deviatoric, then hydrostatic), as in `Tet::project`.
    #[allow(clippy::needless_range_loop)]
    for k in 0..2 {
        let f = deformation(&x, &ri);
        let (c, p, compliance, ok) = if k == 0 {
            let norm = f.frobenius2().sqrt();
            // Scalar: `if norm < 1e-9 { continue }`. A NaN norm passes that
            // test there but makes `wsum` NaN, which skips too.
            let big = norm.simd_ge(f32x4::splat(1e-9));
            let inv = one / norm;
            let p = M3([f.0[0].scale(inv), f.0[1].scale(inv), f.0[2].scale(inv)]);
            (
                norm - f32x4::splat(SQRT_3),
                p,
                lanes(|l| tets[l].compliance_dev),
                big,
            )
        } else {
            let [a, b, cc] = f.0;
            let det = a.dot(b.cross(cc));
            let p = M3([b.cross(cc), cc.cross(a), a.cross(b)]);
            (
                det - one,
                p,
                lanes(|l| tets[l].compliance_vol),
                one.simd_eq(one),
            )
        };
        let g = p.mul(&rit);
        let [g0, g1, g2] = g.0;
        let grads = [g0.add(g1).add(g2).neg(), g0, g1, g2];
        // `(0..4).map(|i| w[i] * |grad_i|²).sum()`: a fold from zero.
        let mut wsum = f32x4::splat(0.0);
        for i in 0..4 {
            wsum += w[i] * grads[i].dot(grads[i]);
        }
        let ok = ok & wsum.simd_gt(f32x4::splat(1e-12));
        let alpha = compliance * inv_h2;
        let lam = lanes(|l| lambda[ids[l]][k]);
        let dl = (-c - alpha * lam) / (wsum + alpha);
        let ok = ok & dl.is_finite();
        let dls = dl.to_array();
        let oks = ok.to_bitmask();
        for l in 0..used {
            if oks & (1 << l) != 0 {
                lambda[ids[l]][k] += dls[l];
            }
        }
        for i in 0..4 {
            let moved = x[i].add(grads[i].scale(w[i] * dl));
            x[i] = V3::select(ok, moved, x[i]);
        }
    }
    for i in 0..4 {
        let (xs, ys, zs) = (x[i].x.to_array(), x[i].y.to_array(), x[i].z.to_array());
        for l in 0..used {
            pos[idx[l][i]] = Vec3::new(xs[l], ys[l], zs[l]);
        }
    }
}

/// Every unbroken element projected once (XPBD), in level order, four at a
/// time: the same bits as projecting them in index order with
/// [`Tet::project`]. No allocation.
pub(super) fn project_all(
    levels: &Levels,
    tets: &[Tet],
    lambda: &mut [[f32; 2]],
    pos: &mut [Vec3],
    inv_mass: &[f32],
    inv_h2: f32,
) {
    for level in levels.levels() {
        let mut quad = [0usize; 4];
        let mut fill = 0;
        for &t in level {
            let t = t as usize;
            if tets[t].broken {
                continue;
            }
            quad[fill] = t;
            fill += 1;
            if fill == 4 {
                let four = [
                    &tets[quad[0]],
                    &tets[quad[1]],
                    &tets[quad[2]],
                    &tets[quad[3]],
                ];
                project4(four, lambda, quad, 4, pos, inv_mass, inv_h2);
                fill = 0;
            }
        }
        if fill > 0 {
            // The level's last one to three: padding lanes repeat the first.
            for l in fill..4 {
                quad[l] = quad[0];
            }
            let four = [
                &tets[quad[0]],
                &tets[quad[1]],
                &tets[quad[2]],
                &tets[quad[3]],
            ];
            project4(four, lambda, quad, fill, pos, inv_mass, inv_h2);
        }
    }
}

/// Every element's elastic Green strain norm at `pos` into `out` (one per
/// element), four elements at a time, each lane with the bits of the scalar
/// [`Tet::strain`]; the last one to three elements scalar. No allocation.
pub(super) fn strain_norms(tets: &[Tet], pos: &[Vec3], out: &mut [f32]) {
    let mut quads = tets.chunks_exact(4);
    let mut outs = out.chunks_exact_mut(4);
    for (four, o) in (&mut quads).zip(&mut outs) {
        let four = [&four[0], &four[1], &four[2], &four[3]];
        o.copy_from_slice(&norm4(four, pos).to_array());
    }
    for (t, o) in quads.remainder().iter().zip(outs.into_remainder()) {
        *o = t.strain(pos).1;
    }
}

/// Four elements' elastic Green strain norms (the scalar [`Tet::strain`]'s
/// operations, lane by lane).
fn norm4(four: [&Tet; 4], pos: &[Vec3]) -> f32x4 {
    let idx = node_indices(&four);
    let x = gather_all(pos, &idx);
    let f = deformation(&x, &rest_inv(four));
    // e = (fᵀf − I)·0.5 (glam: `Mat3 - Mat3::IDENTITY`, then `* 0.5`;
    // subtracting the identity's zeros leaves those entries' bits as they are).
    let mut ftf = f.transpose().mul(&f);
    let one = f32x4::splat(1.0);
    ftf.0[0].x -= one;
    ftf.0[1].y -= one;
    ftf.0[2].z -= one;
    let half = f32x4::splat(0.5);
    let e = M3([
        ftf.0[0].scale(half),
        ftf.0[1].scale(half),
        ftf.0[2].scale(half),
    ]);
    e.frobenius2().sqrt()
}
