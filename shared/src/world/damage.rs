//! A car's authoritative damage state: the quantised displacement of every
//! control point, when each last changed, and its digest.

use glam::Vec3;

use crate::digest::{Digest, Digester};
use crate::quant::{QDisp, DISP_QUANTUM_M};

/// Dead band of the quantisation, in quanta (0.5 would be plain rounding).
pub(crate) const HYSTERESIS_Q: f32 = 0.75;

/// A point whose float displacement stays within this many quanta of where
/// it settled is still (it jitters, it does not move).
pub(crate) const SETTLE_BAND_Q: f32 = 1.0;

/// Ticks a point must stay still before its quantised value freezes: from
/// then on it changes only once the point moves out of its settle band.
pub(crate) const SETTLE_TICKS: u16 = 30;

/// Quantised damage of one car (DESIGN rule 3: this, not the float state, is
/// the truth that goes on the wire and that meshes are rebuilt from).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DamageState {
    points: Vec<QDisp>,
    changed_at: Vec<u64>,
    /// The newest of `changed_at` (0: never changed).
    last_change: u64,
    digest: Digest,
    /// Per point: the float displacement where it last came to rest.
    anchor: Vec<[u32; 3]>,
    /// Per point: ticks it has stayed within [`SETTLE_BAND_Q`] of `anchor`.
    still: Vec<u16>,
}

impl DamageState {
    /// An undamaged car with `n` control points.
    pub fn new(n: usize) -> Self {
        let points = vec![QDisp::ZERO; n];
        let digest = digest_points(&points);
        Self {
            points,
            changed_at: vec![0; n],
            last_change: 0,
            digest,
            anchor: vec![[0; 3]; n],
            still: vec![0; n],
        }
    }

    /// Takes the float displacements (m) at `tick`; returns how many points
    /// changed. A point's quantised value moves only once the float value is
    /// `HYSTERESIS_Q` (0.75) quanta away from it on some axis (then it is
    /// re-quantised): sub-quantum jitter of a car pressed against a wall
    /// costs no bandwidth. Settle-then-freeze: a point that stays within
    /// `SETTLE_BAND_Q` (1) quanta of where it came to rest for
    /// `SETTLE_TICKS` (30) ticks freezes and stops changing until it moves out
    /// of that band, so a car at rest stops changing its state even when it
    /// jitters across a rounding boundary.
    pub fn update(&mut self, displacements: &[Vec3], tick: u64) -> u32 {
        let mut changed = 0;
        let band = HYSTERESIS_Q * DISP_QUANTUM_M;
        let settle = SETTLE_BAND_Q * DISP_QUANTUM_M;
        let points = self.points.iter_mut().zip(&mut self.changed_at);
        let rest = self.anchor.iter_mut().zip(&mut self.still);
        for (((old, at), (anchor, still)), d) in points.zip(rest).zip(displacements) {
            let a = Vec3::from_array(anchor.map(f32::from_bits));
            if (*d - a).abs().max_element() > settle || !d.is_finite() {
                *anchor = d.to_array().map(f32::to_bits);
                *still = 0;
            } else {
                *still = still.saturating_add(1);
            }
            if *still >= SETTLE_TICKS {
                continue;
            }
            let off = (*d - old.to_metres()).abs();
            if off.max_element() < band {
                continue;
            }
            let q = QDisp::from_metres(*d);
            if *old != q {
                *old = q;
                *at = tick;
                self.last_change = self.last_change.max(tick);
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

    /// Whether any point changed after `tick` (in constant time).
    pub fn changed_after(&self, tick: u64) -> bool {
        self.last_change > tick
    }

    /// The tick of the oldest change after `tick`, if any point changed since.
    pub fn oldest_change_after(&self, tick: u64) -> Option<u64> {
        if !self.changed_after(tick) {
            return None;
        }
        self.changed_at
            .iter()
            .copied()
            .filter(|&at| at > tick)
            .min()
    }

    /// The tick of the newest change at or before `tick` (0: none): the
    /// state at `tick` is the state at every tick from this one to `tick`.
    pub fn newest_change_at_or_before(&self, tick: u64) -> u64 {
        (self.changed_at.iter().copied())
            .filter(|&at| at <= tick)
            .max()
            .unwrap_or(0)
    }

    /// The tick of the newest change of any point (0: never changed).
    pub fn last_changed(&self) -> u64 {
        self.changed_at.iter().copied().max().unwrap_or(0)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A point jittering by 0.9 quanta across a rounding boundary (a car
    /// pressed against another, never asleep).
    fn jitter(tick: u64) -> Vec3 {
        let q = DISP_QUANTUM_M;
        let base = Vec3::new(10.4 * q, -3.0 * q, 0.2 * q);
        if tick % 2 == 0 {
            base
        } else {
            base + Vec3::new(0.9 * q, 0.0, -0.85 * q)
        }
    }

    #[test]
    fn sub_quantum_jitter_stops_changing_the_state_within_settle_ticks() {
        let mut d = DamageState::new(2);
        let mut last_change = 0;
        for tick in 1..=600 {
            let disp = [jitter(tick), Vec3::new(0.02, 0.0, 0.0)];
            if d.update(&disp, tick) > 0 {
                last_change = tick;
            }
        }
        assert!(
            last_change <= u64::from(SETTLE_TICKS) + 1,
            "still changing at tick {last_change}"
        );
        // The settled value is within the settle band of the float value.
        let off = (jitter(600) - d.points()[0].to_metres())
            .abs()
            .max_element();
        assert!(
            off <= (SETTLE_BAND_Q + HYSTERESIS_Q) * DISP_QUANTUM_M,
            "{off}"
        );
        assert_eq!(d.points()[1], QDisp::from_metres(Vec3::new(0.02, 0.0, 0.0)));
    }

    #[test]
    fn a_frozen_point_that_moves_again_is_requantised_at_once() {
        let mut d = DamageState::new(1);
        for tick in 1..=100 {
            d.update(&[jitter(tick)], tick);
        }
        let dent = jitter(100) + Vec3::new(0.0, -0.01, 0.0);
        assert_eq!(d.update(&[dent], 101), 1);
        assert_eq!(d.points()[0], QDisp::from_metres(dent));
        assert_eq!(d.changed_since(100).count(), 1);
    }

    #[test]
    fn changed_after_agrees_with_the_points_changed_since() {
        let mut d = DamageState::new(3);
        let dents = [(4, 0, 0.01), (9, 2, -0.02), (9, 1, 0.005), (15, 0, 0.03)];
        let mut disp = [Vec3::ZERO; 3];
        for tick in 1..=20 {
            for &(at, i, x) in &dents {
                if at == tick {
                    disp[i].x = x;
                }
            }
            d.update(&disp, tick);
            for since in 0..=tick {
                assert_eq!(
                    d.changed_after(since),
                    d.changed_since(since).next().is_some(),
                    "tick {tick}, since {since}"
                );
                assert_eq!(
                    d.oldest_change_after(since),
                    d.changed_at.iter().copied().filter(|&at| at > since).min()
                );
            }
        }
        assert!(d.changed_after(14) && !d.changed_after(15));
    }
}
