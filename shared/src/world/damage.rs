//! A car's authoritative damage state: the quantised displacement of every
//! control point, when each last changed, and its digest.

use glam::Vec3;

use crate::digest::{Digest, Digester};
use crate::quant::{QDisp, DISP_QUANTUM_M};

/// Dead band of the quantisation, in quanta (0.5 would be plain rounding).
pub(crate) const HYSTERESIS_Q: f32 = 0.75;

/// Quantised damage of one car (DESIGN rule 3: this, not the float state, is
/// the truth that goes on the wire and that meshes are rebuilt from).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DamageState {
    points: Vec<QDisp>,
    changed_at: Vec<u64>,
    digest: Digest,
}

impl DamageState {
    /// An undamaged car with `n` control points.
    pub fn new(n: usize) -> Self {
        let points = vec![QDisp::ZERO; n];
        let digest = digest_points(&points);
        Self {
            points,
            changed_at: vec![0; n],
            digest,
        }
    }

    /// Takes the float displacements (m) at `tick`; returns how many points
    /// changed. A point's quantised value moves only once the float value is
    /// [`HYSTERESIS_Q`] quanta away from it on some axis (then it is
    /// re-quantised): sub-quantum jitter of a car pressed against a wall
    /// costs no bandwidth, and a settled car's state stops changing.
    pub fn update(&mut self, displacements: &[Vec3], tick: u64) -> u32 {
        let mut changed = 0;
        let band = HYSTERESIS_Q * DISP_QUANTUM_M;
        for ((old, at), d) in self
            .points
            .iter_mut()
            .zip(&mut self.changed_at)
            .zip(displacements)
        {
            let off = (*d - old.to_metres()).abs();
            if off.max_element() < band {
                continue;
            }
            let q = QDisp::from_metres(*d);
            if *old != q {
                *old = q;
                *at = tick;
                changed += 1;
            }
        }
        if changed > 0 {
            self.digest = digest_points(&self.points);
        }
        changed
    }

    /// Every point's displacement.
    pub fn points(&self) -> &[QDisp] {
        &self.points
    }

    /// Points that changed after `tick`, as `(index, displacement)`, ascending.
    pub fn changed_since(&self, tick: u64) -> impl Iterator<Item = (u32, QDisp)> + '_ {
        self.points
            .iter()
            .zip(&self.changed_at)
            .enumerate()
            .filter(move |(_, (_, &at))| at > tick)
            .map(|(i, (q, _))| (i as u32, *q))
    }

    /// Digest of the quantised state (independent of when points changed).
    pub fn digest(&self) -> Digest {
        self.digest
    }
}

/// Digest of a list of quantised displacements.
pub fn digest_points(points: &[QDisp]) -> Digest {
    let mut d = Digester::new();
    d.u32(points.len() as u32);
    for q in points {
        for c in q.0 {
            d.i32(c);
        }
    }
    d.finish()
}
