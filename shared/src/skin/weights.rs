//! Inverse-distance skin weights (paper Eq. 1), quantised to integers.

use glam::Vec3;

use super::{SkinError, SkinParams};
use crate::digest::{Digest, Digester};

/// Fixed-point scale of a weight: every vertex's weights sum to exactly
/// `WEIGHT_ONE` (2^15).
pub const WEIGHT_ONE: u32 = 1 << 15;

/// Number of fractional bits of a weight (`WEIGHT_ONE == 1 << WEIGHT_BITS`).
pub const WEIGHT_BITS: u32 = 15;

/// Largest number of control points (they are named by `u16`).
pub const MAX_CONTROL_POINTS: usize = u16::MAX as usize;

/// One control point's influence on one vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(C)]
pub struct Influence {
    /// Control-point index.
    pub index: u16,
    /// Weight in units of 2^-15 (`0..=WEIGHT_ONE`).
    pub weight: u16,
}

/// Quantised skin weights of one mesh against one set of rest control points.
///
/// Layout (flat, no per-vertex allocation): every vertex has exactly
/// [`SkinWeights::influences_per_vertex`] entries `(u16 index, u16 weight)`,
/// 4 bytes each, sorted by ascending control-point index; their weights sum
/// to exactly [`WEIGHT_ONE`] (some may be 0). So the per-vertex state is
/// `4 * k` bytes (32 bytes for `k = 8`), plus the inverted index, which holds
/// each non-zero influence once more as `(u32 vertex, u16 weight)` (6 bytes)
/// for incremental rebuilds.
///
/// How the weights are made, bit-exactly on every machine:
/// 1. Squared distance `d2_i = dx*dx + dy*dy + dz*dz` in `f64`, each `dx` the
///    difference of the `f32` coordinates widened to `f64`, summed in that order.
/// 2. `phi_i = (d2_min / d2_i)^(alpha/2)`, i.e. Eq. 1 scaled by the nearest
///    distance (the scale cancels in the normalisation and keeps everything
///    in `[0, 1]`, free of overflow). Integer `alpha`: repeated
///    multiplication of the squared ratio (times its `sqrt` when `alpha` is
///    odd). Other `alpha`: `libm::pow`. A vertex on a control point
///    (`d2_min == 0`) gets `phi = 1` on the lowest such index and 0 elsewhere.
/// 3. Keep the `k` largest `phi` (ties: lower index first); normalise by their
///    sum taken in ascending index order.
/// 4. Quantise `w_i * 2^15` by largest remainder: floors, then the missing
///    units go one each to the largest fractional parts (ties: lower index).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SkinWeights {
    control_count: usize,
    vertex_count: usize,
    per_vertex: usize,
    influences: Vec<Influence>,
    inv_offsets: Vec<u32>,
    inv_vertices: Vec<u32>,
    inv_weights: Vec<u16>,
}

#[derive(Clone, Copy)]
struct Cand {
    index: u16,
    phi: f64,
}

impl SkinWeights {
    /// Computes the weights of every mesh vertex against the rest control
    /// points.
    ///
    /// # Errors
    /// Invalid `params`, no or more than 65535 control points, more than
    /// `u32::MAX` vertices or influences, or a non-finite coordinate.
    pub fn compute(
        rest_control_points: &[Vec3],
        mesh_positions: &[Vec3],
        params: &SkinParams,
    ) -> Result<Self, SkinError> {
        params.validate()?;
        let n = rest_control_points.len();
        if n == 0 {
            return Err(SkinError::NoControlPoints);
        }
        if n > MAX_CONTROL_POINTS {
            return Err(SkinError::TooManyControlPoints { count: n });
        }
        let vcount = mesh_positions.len();
        if u32::try_from(vcount).is_err() {
            return Err(SkinError::TooManyVertices { count: vcount });
        }
        if let Some(index) = rest_control_points.iter().position(|p| !p.is_finite()) {
            return Err(SkinError::NonFiniteControlPoint { index });
        }
        if let Some(index) = mesh_positions.iter().position(|p| !p.is_finite()) {
            return Err(SkinError::NonFiniteVertex { index });
        }
        let per_vertex = params.influences_per_vertex(n);
        let total = vcount
            .checked_mul(per_vertex)
            .filter(|&t| u32::try_from(t).is_ok())
            .ok_or(SkinError::TooManyInfluences {
                vertices: vcount,
                per_vertex,
            })?;

        let power = Power::new(params.alpha);
        let control: Vec<[f64; 3]> = rest_control_points
            .iter()
            .map(|c| [f64::from(c.x), f64::from(c.y), f64::from(c.z)])
            .collect();
        let mut influences = Vec::with_capacity(total);
        // Scratch reused for every vertex.
        let mut d2 = vec![0.0f64; n];
        let mut phi = vec![0.0f64; n];
        let mut top: Vec<Cand> = Vec::with_capacity(per_vertex + 1);
        let mut frac: Vec<(f64, u16, usize)> = Vec::with_capacity(per_vertex);
        let mut quant: Vec<u32> = Vec::with_capacity(per_vertex);

        for v in mesh_positions {
            let (vx, vy, vz) = (f64::from(v.x), f64::from(v.y), f64::from(v.z));
            let mut d2_min = f64::INFINITY;
            for (d, c) in d2.iter_mut().zip(&control) {
                let dx = c[0] - vx;
                let dy = c[1] - vy;
                let dz = c[2] - vz;
                *d = dx * dx + dy * dy + dz * dz;
                if *d < d2_min {
                    d2_min = *d;
                }
            }
            if d2_min > 0.0 {
                for (p, &d) in phi.iter_mut().zip(&d2) {
                    *p = power.apply(d2_min / d);
                }
            } else {
                let mut first = true;
                for (p, &d) in phi.iter_mut().zip(&d2) {
                    *p = if first && d == 0.0 {
                        first = false;
                        1.0
                    } else {
                        0.0
                    };
                }
            }

            // 3. Selection, then ascending index order.
            top.clear();
            if per_vertex == n {
                top.extend(phi.iter().enumerate().map(|(i, &p)| Cand {
                    index: i as u16,
                    phi: p,
                }));
            } else {
                for (i, &p) in phi.iter().enumerate() {
                    if top.len() == per_vertex && top.last().is_some_and(|l| p <= l.phi) {
                        continue;
                    }
                    // Insert after every candidate with phi >= p (they have
                    // lower indices, so they win ties).
                    let at = top.partition_point(|c| c.phi >= p);
                    top.insert(
                        at,
                        Cand {
                            index: i as u16,
                            phi: p,
                        },
                    );
                    top.truncate(per_vertex);
                }
                top.sort_unstable_by_key(|c| c.index);
            }
            let mut sum = 0.0f64;
            for c in &top {
                sum += c.phi;
            }

            // 4. Largest-remainder quantisation.
            quant.clear();
            frac.clear();
            let mut assigned: i64 = 0;
            for (pos, c) in top.iter().enumerate() {
                let s = c.phi / sum * f64::from(WEIGHT_ONE);
                let f = s.floor();
                quant.push(f as u32);
                assigned += f as i64;
                frac.push((s - f, c.index, pos));
            }
            let missing = i64::from(WEIGHT_ONE) - assigned;
            if missing != 0 {
                // Largest fraction first; ties: lower index first.
                frac.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
                distribute(&mut quant, &frac, missing);
            }
            influences.extend(top.iter().zip(&quant).map(|(c, &w)| Influence {
                index: c.index,
                weight: w as u16,
            }));
        }

        let (inv_offsets, inv_vertices, inv_weights) = invert(n, per_vertex, &influences);
        Ok(Self {
            control_count: n,
            vertex_count: vcount,
            per_vertex,
            influences,
            inv_offsets,
            inv_vertices,
            inv_weights,
        })
    }

    /// Number of control points.
    pub fn control_count(&self) -> usize {
        self.control_count
    }

    /// Number of mesh vertices.
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// Influences stored per vertex (`k` after clamping; all control points
    /// when dense).
    pub fn influences_per_vertex(&self) -> usize {
        self.per_vertex
    }

    /// Bytes of weight state per vertex in the forward table (`4 * k`).
    pub fn bytes_per_vertex(&self) -> usize {
        self.per_vertex * size_of::<Influence>()
    }

    /// All influences, vertex after vertex (`influences_per_vertex` each).
    pub fn influences(&self) -> &[Influence] {
        &self.influences
    }

    /// The influences of vertex `v`, ascending control-point index; empty if
    /// `v` is out of range.
    pub fn of_vertex(&self, v: usize) -> &[Influence] {
        let k = self.per_vertex;
        self.influences.get(v * k..(v + 1) * k).unwrap_or_default()
    }

    /// The vertices control point `i` influences with a non-zero weight
    /// (ascending) and those weights; empty if `i` is out of range.
    pub fn influenced_by(&self, i: usize) -> (&[u32], &[u16]) {
        let (Some(&a), Some(&b)) = (self.inv_offsets.get(i), self.inv_offsets.get(i + 1)) else {
            return (&[], &[]);
        };
        let r = a as usize..b as usize;
        (&self.inv_vertices[r.clone()], &self.inv_weights[r])
    }

    /// Digest of the forward table (indices and weights, vertex order) and
    /// its shape.
    pub fn digest(&self) -> Digest {
        let mut d = Digester::new();
        d.u64(self.control_count as u64)
            .u64(self.vertex_count as u64)
            .u64(self.per_vertex as u64);
        let mut buf = [0u8; 4096];
        for chunk in self.influences.chunks(buf.len() / 4) {
            for (b, inf) in buf.chunks_exact_mut(4).zip(chunk) {
                b[..2].copy_from_slice(&inf.index.to_le_bytes());
                b[2..].copy_from_slice(&inf.weight.to_le_bytes());
            }
            d.bytes(&buf[..chunk.len() * 4]);
        }
        d.finish()
    }
}

/// Adds `missing` units (one per slot, in slot order: largest fraction
/// first), or removes `-missing` units (in reverse slot order, skipping zero
/// weights), cycling until done. With correctly rounded `f64` arithmetic the
/// floors never overshoot and `missing <= k`, so this is one pass in practice.
fn distribute(quant: &mut [u32], slots: &[(f64, u16, usize)], mut missing: i64) {
    while missing != 0 {
        let before = missing;
        if missing > 0 {
            for s in slots {
                if missing == 0 {
                    break;
                }
                quant[s.2] += 1;
                missing -= 1;
            }
        } else {
            for s in slots.iter().rev() {
                if missing == 0 {
                    break;
                }
                if quant[s.2] > 0 {
                    quant[s.2] -= 1;
                    missing += 1;
                }
            }
        }
        if missing == before {
            break;
        }
    }
}

/// Builds the per-control-point lists of (vertex, weight), non-zero weights
/// only, ascending vertex (CSR).
fn invert(n: usize, per_vertex: usize, influences: &[Influence]) -> (Vec<u32>, Vec<u32>, Vec<u16>) {
    let mut offsets = vec![0u32; n + 1];
    for inf in influences {
        if inf.weight != 0 {
            offsets[inf.index as usize + 1] += 1;
        }
    }
    for i in 1..=n {
        offsets[i] += offsets[i - 1];
    }
    let total = offsets[n] as usize;
    let mut fill = offsets.clone();
    let mut vertices = vec![0u32; total];
    let mut weights = vec![0u16; total];
    if per_vertex > 0 {
        for (v, chunk) in influences.chunks_exact(per_vertex).enumerate() {
            for inf in chunk {
                if inf.weight != 0 {
                    let slot = &mut fill[inf.index as usize];
                    vertices[*slot as usize] = v as u32;
                    weights[*slot as usize] = inf.weight;
                    *slot += 1;
                }
            }
        }
    }
    (offsets, vertices, weights)
}

/// `x -> x^(alpha/2)` for a squared-distance ratio `x` in `[0, 1]`.
#[derive(Clone, Copy)]
enum Power {
    /// Integer alpha: `x^half * (sqrt(x) if odd)`.
    Int { half: u32, odd: bool },
    /// Non-integer alpha: `libm::pow(x, alpha / 2)`.
    Real(f64),
}

impl Power {
    fn new(alpha: f32) -> Self {
        let a = f64::from(alpha);
        if a.fract() == 0.0 {
            let n = a as u32;
            Self::Int {
                half: n / 2,
                odd: n % 2 == 1,
            }
        } else {
            Self::Real(a * 0.5)
        }
    }

    #[inline]
    fn apply(self, x: f64) -> f64 {
        match self {
            Self::Int { half, odd } => {
                let mut p = if odd { x.sqrt() } else { 1.0 };
                for _ in 0..half {
                    p *= x;
                }
                p
            }
            Self::Real(e) => libm::pow(x, e),
        }
    }
}
