//! The elements' XPBD projections and strain norms four at a time, one
//! [`Quad`] of the projection order ([`Packed`]) per step, with the same bits as
//! the scalar [`Tet::project`] and [`Tet::strain`] element by element in
//! index order.
//!
//! Each lane does exactly the scalar code's IEEE operations in the same
//! order (glam's `Mat3` and `Vec3` are scalar and their operation order is
//! spelled out below), so every lane ends with the bits the scalar code
//! gives; the projection order makes the lanes of a quad independent (see
//! `packed`). The plastic flow (`prism_flow`) reads the batched strain
//! norms, and only the few elements that yield go on to scalar code.
//!
//! [`Tet::project`]: super::tet::Tet::project
//! [`Tet::strain`]: super::tet::Tet::strain

use glam::Vec3;
use wide::f32x4;

use super::packed::{lanes, Packed, Quad};

const SQRT_3: f32 = 1.732_050_8;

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

/// The four corners' positions, lane by lane.
#[inline(always)]
fn gather(pos: &[Vec3], nodes: &[[u32; 4]; 4]) -> [V3; 4] {
    let corner = |c: usize| {
        let p = |l: usize| pos[nodes[c][l] as usize];
        let [a, b, cc, d] = [p(0), p(1), p(2), p(3)];
        V3 {
            x: f32x4::new([a.x, b.x, cc.x, d.x]),
            y: f32x4::new([a.y, b.y, cc.y, d.y]),
            z: f32x4::new([a.z, b.z, cc.z, d.z]),
        }
    };
    [corner(0), corner(1), corner(2), corner(3)]
}

/// The inverse rest shape as columns.
#[inline(always)]
fn rest_inv(q: &Quad) -> M3 {
    let r = &q.rest_inv;
    let col = |c: usize| V3 {
        x: r[3 * c],
        y: r[3 * c + 1],
        z: r[3 * c + 2],
    };
    M3([col(0), col(1), col(2)])
}

/// `F = edges(x) · rest_inv` (scalar: `Mat3::from_cols(x1 - x0, ..) * rest_inv`).
#[inline(always)]
fn deformation(x: &[V3; 4], ri: &M3) -> M3 {
    M3([x[1].sub(x[0]), x[2].sub(x[0]), x[3].sub(x[0])]).mul(ri)
}

/// One quad's [`Tet::project`] (XPBD) in lanes: the same bits. Only the
/// quad's `used` lanes write, and a broken element's lane moves nothing.
///
/// [`Tet::project`]: super::tet::Tet::project
fn project4(q: &Quad, lambda: &mut [[f32; 2]], pos: &mut [Vec3], inv_h2: f32) {
    let w = q.inv_mass;
    let mut x = gather(pos, &q.nodes);
    let ri = rest_inv(q);
    let rit = ri.transpose();
    let inv_h2 = f32x4::splat(inv_h2);
    let one = f32x4::splat(1.0);
    let zero = f32x4::splat(0.0);
    let used = q.used as usize;
    // k: the constraint (deviatoric, then hydrostatic), as in `Tet::project`.
    #[allow(clippy::needless_range_loop)]
    for k in 0..2 {
        let f = deformation(&x, &ri);
        let (c, p, ok) = if k == 0 {
            let norm = f.frobenius2().sqrt();
            // Scalar: `if norm < 1e-9 { continue }`. A NaN norm passes that
            // test there but makes `wsum` NaN, which skips too.
            let big = norm.simd_ge(f32x4::splat(1e-9));
            let inv = one / norm;
            let p = M3([f.0[0].scale(inv), f.0[1].scale(inv), f.0[2].scale(inv)]);
            (norm - f32x4::splat(SQRT_3), p, q.live & big)
        } else {
            let [a, b, cc] = f.0;
            let det = a.dot(b.cross(cc));
            let p = M3([b.cross(cc), cc.cross(a), a.cross(b)]);
            (det - one, p, q.live)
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
        let alpha = q.compliance[k] * inv_h2;
        let lam = lanes(|l| lambda[q.tets[l] as usize][k]);
        let dl = (-c - alpha * lam) / (wsum + alpha);
        let ok = ok & dl.is_finite();
        let dls = dl.to_array();
        let oks = ok.to_bitmask();
        for l in 0..used {
            if oks & (1 << l) != 0 {
                lambda[q.tets[l] as usize][k] += dls[l];
            }
        }
        for i in 0..4 {
            // As in the scalar code, a node without inverse mass keeps its
            // bits.
            let moved = x[i].add(grads[i].scale(w[i] * dl));
            x[i] = V3::select(ok & w[i].simd_ne(zero), moved, x[i]);
        }
    }
    for (corner, xi) in q.nodes.iter().zip(&x) {
        let (xs, ys, zs) = (xi.x.to_array(), xi.y.to_array(), xi.z.to_array());
        for l in 0..used {
            pos[corner[l] as usize] = Vec3::new(xs[l], ys[l], zs[l]);
        }
    }
}

/// Every unbroken element projected once (XPBD), quad by quad: the same
/// bits as projecting them in index order with [`Tet::project`]. No
/// allocation.
///
/// [`Tet::project`]: super::tet::Tet::project
pub(super) fn project_all(packed: &Packed, lambda: &mut [[f32; 2]], pos: &mut [Vec3], inv_h2: f32) {
    for q in packed.quads() {
        project4(q, lambda, pos, inv_h2);
    }
}

/// Every element's elastic Green strain norm at `pos` into `out` (indexed
/// by element), each lane with the bits of the scalar [`Tet::strain`]. No
/// allocation.
///
/// [`Tet::strain`]: super::tet::Tet::strain
pub(super) fn strain_norms(packed: &Packed, pos: &[Vec3], out: &mut [f32]) {
    for q in packed.quads() {
        let norms = norm4(q, pos).to_array();
        for l in 0..q.used as usize {
            out[q.tets[l] as usize] = norms[l];
        }
    }
}

/// A quad's elastic Green strain norms (the scalar [`Tet::strain`]'s
/// operations, lane by lane).
///
/// [`Tet::strain`]: super::tet::Tet::strain
fn norm4(q: &Quad, pos: &[Vec3]) -> f32x4 {
    let x = gather(pos, &q.nodes);
    let f = deformation(&x, &rest_inv(q));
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
