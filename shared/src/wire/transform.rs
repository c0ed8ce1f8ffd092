//! Car transforms (after Gaffer On Games' snapshot compression): position
//! bounded to the arena at 2^-9 m (about 2 mm), orientation as the smallest
//! three quaternion components at 9 bits each, and an at-rest flag; 80 bits
//! raw, and far fewer coded against the client's acknowledged baselines
//! ([`pack_transforms`]): the residual from the line through the last two
//! acknowledged transforms, so a car moving steadily costs a few bits a
//! field.
//!
//! | field | bits | range |
//! |---|---|---|
//! | x, z | 18 each | ±256 m |
//! | y | 14 | -2 m ..= 30 m |
//! | largest quaternion component | 2 | index 0..=3 |
//! | other three components | 9 each | ±1/√2 |
//! | at rest | 1 | |

// Axis loops index several parallel per-axis arrays.
#![allow(clippy::needless_range_loop)]

use glam::{Quat, Vec3};

use super::bits::{unzigzag, zigzag, BitReader, BitWriter};
use super::WireError;

/// Bits per packed transform.
pub const TRANSFORM_BITS: u32 = 80;
/// Position quantum, m.
pub const POSITION_QUANTUM_M: f32 = 1.0 / 512.0;
/// Largest |x| and |z| that can be sent, m.
pub const HORIZONTAL_LIMIT_M: f32 = 256.0;
const XZ_BITS: u32 = 18;
const Y_BITS: u32 = 14;
const Y_MIN_M: f32 = -2.0;
const ROT_BITS: u32 = 9;

/// A quantised car transform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QTransform {
    /// Position of the car frame's origin.
    pub position: Vec3,
    /// Orientation.
    pub rotation: Quat,
    /// The car is at rest (a receiver may stop extrapolating).
    pub at_rest: bool,
}

fn quantise(v: f32, min: f32, bits: u32) -> u32 {
    let max_q = (1u32 << bits) - 1;
    let q = ((v - min) / POSITION_QUANTUM_M).round();
    if q.is_nan() {
        0
    } else {
        (q.max(0.0) as u32).min(max_q)
    }
}

fn dequantise(q: u32, min: f32) -> f32 {
    min + q as f32 * POSITION_QUANTUM_M
}

const ROT_SCALE: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// A transform's quantised integers (what both sides predict from and
/// compare; [`QTransform`] is what they stand for).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QtCode {
    /// x, y, z in position quanta from the range's minimum.
    pub pos: [u32; 3],
    /// Index of the largest quaternion component (0..=3).
    pub largest: u32,
    /// The other three components, `ROT_BITS` each.
    pub rot: [u32; 3],
    /// At rest.
    pub at_rest: bool,
}

const POS_BITS: [u32; 3] = [XZ_BITS, Y_BITS, XZ_BITS];
const POS_MIN: [f32; 3] = [-HORIZONTAL_LIMIT_M, Y_MIN_M, -HORIZONTAL_LIMIT_M];

impl QTransform {
    /// The quantised integers of this transform (clamped to the ranges).
    pub fn code(&self) -> QtCode {
        let p = self.position.to_array();
        let mut pos = [0; 3];
        for a in 0..3 {
            pos[a] = quantise(p[a], POS_MIN[a], POS_BITS[a]);
        }
        let q = self.rotation.normalize();
        let c = if q.is_finite() {
            q.to_array()
        } else {
            [0.0, 0.0, 0.0, 1.0]
        };
        let mut largest = 0;
        for i in 1..4 {
            if c[i].abs() > c[largest].abs() {
                largest = i;
            }
        }
        let sign = if c[largest] < 0.0 { -1.0 } else { 1.0 };
        let max_q = ((1u32 << ROT_BITS) - 1) as f32;
        let mut rot = [0; 3];
        let mut k = 0;
        for (i, v) in c.iter().enumerate() {
            if i == largest {
                continue;
            }
            let unit = ((v * sign / ROT_SCALE).clamp(-1.0, 1.0) + 1.0) * 0.5;
            rot[k] = (unit * max_q).round() as u32;
            k += 1;
        }
        QtCode {
            pos,
            largest: largest as u32,
            rot,
            at_rest: self.at_rest,
        }
    }
}

impl QtCode {
    /// The transform these integers stand for.
    pub fn transform(&self) -> QTransform {
        let max_q = ((1u32 << ROT_BITS) - 1) as f32;
        let mut c = [0.0f32; 4];
        let mut sum = 0.0;
        let mut k = 0;
        for (i, slot) in c.iter_mut().enumerate() {
            if i == self.largest as usize {
                continue;
            }
            let v = (self.rot[k] as f32 / max_q * 2.0 - 1.0) * ROT_SCALE;
            k += 1;
            *slot = v;
            sum += v * v;
        }
        c[(self.largest as usize).min(3)] = (1.0 - sum).max(0.0).sqrt();
        QTransform {
            position: Vec3::new(
                dequantise(self.pos[0], POS_MIN[0]),
                dequantise(self.pos[1], POS_MIN[1]),
                dequantise(self.pos[2], POS_MIN[2]),
            ),
            rotation: Quat::from_array(c).normalize(),
            at_rest: self.at_rest,
        }
    }

    /// Appends the raw 80-bit packing.
    pub(super) fn pack(&self, w: &mut BitWriter) {
        for a in 0..3 {
            w.write(self.pos[a], POS_BITS[a]);
        }
        w.write(self.largest, 2);
        for c in self.rot {
            w.write(c, ROT_BITS);
        }
        w.write(u32::from(self.at_rest), 1);
    }

    /// Reads the raw 80-bit packing.
    pub(super) fn unpack(r: &mut BitReader<'_>) -> Result<Self, WireError> {
        let mut pos = [0; 3];
        for a in 0..3 {
            pos[a] = r.read(POS_BITS[a])?;
        }
        let largest = r.read(2)?;
        let mut rot = [0; 3];
        for c in &mut rot {
            *c = r.read(ROT_BITS)?;
        }
        let at_rest = r.read(1)? == 1;
        Ok(Self {
            pos,
            largest,
            rot,
            at_rest,
        })
    }
}

/// What a transform is coded against: the client's acknowledged baseline
/// `b1`, `base_ago` ticks before the message, and optionally the baseline
/// before it, `b0`, `prev_gap` ticks before `b1` (then the position and
/// rotation are predicted by extending the line from `b0` to `b1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransformRef {
    /// Ticks from `b1` to the message (at least 1).
    pub base_ago: u32,
    /// The acknowledged baseline.
    pub b1: QtCode,
    /// Ticks from `b0` to `b1` and `b0` itself, if predicting.
    pub b0: Option<(u32, QtCode)>,
}

fn extend(b1: u32, b0: u32, ago: u32, gap: u32, bits: u32) -> u32 {
    let slope = i64::from(b1) - i64::from(b0);
    let num = slope * i64::from(ago);
    let den = i64::from(gap.max(1));
    let step = (2 * num + den).div_euclid(2 * den);
    (i64::from(b1) + step).clamp(0, (1i64 << bits) - 1) as u32
}

impl TransformRef {
    /// The predicted transform (at-rest flag aside).
    fn predict(&self) -> QtCode {
        let Some((gap, b0)) = self.b0 else {
            return self.b1;
        };
        let mut p = self.b1;
        for a in 0..3 {
            p.pos[a] = extend(self.b1.pos[a], b0.pos[a], self.base_ago, gap, POS_BITS[a]);
        }
        if b0.largest == self.b1.largest {
            for c in 0..3 {
                p.rot[c] = extend(self.b1.rot[c], b0.rot[c], self.base_ago, gap, ROT_BITS);
            }
        }
        p
    }
}

/// Exp-Golomb order of position and rotation residuals.
const RESIDUAL_K: u32 = 1;

fn write_residual(w: &mut BitWriter, actual: u32, predicted: u32) {
    let d = i64::from(actual) - i64::from(predicted);
    // Both are under 2^18: the difference fits an i32.
    w.write_eg(zigzag(d as i32), RESIDUAL_K);
}

fn apply_residual(predicted: u32, d: i32, bits: u32) -> Result<u32, WireError> {
    let v = i64::from(predicted) + i64::from(d);
    if (0..1i64 << bits).contains(&v) {
        Ok(v as u32)
    } else {
        Err(WireError::OutOfRange("transform residual"))
    }
}

/// One car of a transforms message, to pack.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransformEntry {
    /// The car.
    pub car: u32,
    /// What it is coded against (`None`: the raw 80 bits).
    pub reference: Option<TransformRef>,
    /// The transform.
    pub code: QtCode,
}

/// Packs the transforms of some cars (ascending car ids). Layout per
/// message: car count (exp-Golomb k = 0); per car: id gap from the previous
/// car + 1 (k = 0), `base_ago` (k = 2; 0 = raw 80 bits follow), when coded
/// against a baseline `prev_gap` (k = 1; 0 = no prediction), the three
/// position residuals, a bit "same largest component" and then either three
/// rotation residuals or the raw 2 + 27 bits, and the at-rest bit.
pub fn pack_transforms(entries: &[TransformEntry]) -> Vec<u8> {
    let mut w = BitWriter::default();
    w.write_eg(entries.len() as u32, 0);
    let mut next = 0u32;
    for e in entries {
        write_entry(&mut w, e, next);
        next = e.car + 1;
    }
    w.finish()
}

/// Bits [`pack_transforms`] spends on one entry (after a car `prev + 1`).
pub fn entry_bits(e: &TransformEntry, next: u32) -> usize {
    let mut w = BitWriter::default();
    write_entry(&mut w, e, next);
    w.bits()
}

fn write_entry(w: &mut BitWriter, e: &TransformEntry, next: u32) {
    w.write_eg(e.car.saturating_sub(next), 0);
    let Some(r) = e.reference else {
        w.write_eg(0, 2);
        e.code.pack(w);
        return;
    };
    w.write_eg(r.base_ago.max(1), 2);
    w.write_eg(r.b0.map_or(0, |(gap, _)| gap.max(1)), 1);
    let p = r.predict();
    for a in 0..3 {
        write_residual(w, e.code.pos[a], p.pos[a]);
    }
    if e.code.largest == p.largest {
        w.write(1, 1);
        for c in 0..3 {
            write_residual(w, e.code.rot[c], p.rot[c]);
        }
    } else {
        w.write(0, 1);
        w.write(e.code.largest, 2);
        for c in e.code.rot {
            w.write(c, ROT_BITS);
        }
    }
    w.write(u32::from(e.code.at_rest), 1);
}

/// Unpacks a transforms message of tick `tick`. `lookup(car, tick)` gives
/// the transform the receiver holds of `car` at `tick`; a car coded against
/// a transform the receiver does not hold comes back as `None` (it is still
/// read past). At most `max_cars` cars; car ids ascending.
pub fn unpack_transforms(
    bytes: &[u8],
    tick: u64,
    max_cars: usize,
    mut lookup: impl FnMut(u32, u64) -> Option<QtCode>,
) -> Result<Vec<(u32, Option<QtCode>)>, WireError> {
    let mut r = BitReader::new(bytes);
    let count = r.read_eg(0)? as usize;
    if count > max_cars {
        return Err(WireError::OutOfRange("transform count"));
    }
    let mut out = Vec::with_capacity(count);
    let mut next = 0u64;
    for _ in 0..count {
        let car = next + u64::from(r.read_eg(0)?);
        let car = u32::try_from(car).map_err(|_| WireError::OutOfRange("car id"))?;
        next = u64::from(car) + 1;
        let base_ago = r.read_eg(2)?;
        if base_ago == 0 {
            out.push((car, Some(QtCode::unpack(&mut r)?)));
            continue;
        }
        let gap = r.read_eg(1)?;
        let t1 = tick.checked_sub(u64::from(base_ago));
        let t0 = t1.and_then(|t| t.checked_sub(u64::from(gap)));
        let b1 = t1.and_then(|t| lookup(car, t));
        let b0 = if gap == 0 {
            Some(None)
        } else {
            t0.and_then(|t| lookup(car, t)).map(|b| Some((gap, b)))
        };
        // Without the references the residuals are still read past.
        let reference = match (b1, b0) {
            (Some(b1), Some(b0)) => Some(TransformRef { base_ago, b1, b0 }),
            _ => None,
        };
        let mut pos = [0i32; 3];
        for d in &mut pos {
            *d = unzigzag(r.read_eg(RESIDUAL_K)?);
        }
        let same_largest = r.read(1)? == 1;
        let mut rot = [0i32; 3];
        let mut raw = None;
        if same_largest {
            for d in &mut rot {
                *d = unzigzag(r.read_eg(RESIDUAL_K)?);
            }
        } else {
            let largest = r.read(2)?;
            let mut c = [0; 3];
            for v in &mut c {
                *v = r.read(ROT_BITS)?;
            }
            raw = Some((largest, c));
        }
        let at_rest = r.read(1)? == 1;
        let Some(reference) = reference else {
            out.push((car, None));
            continue;
        };
        let p = reference.predict();
        let mut code = QtCode {
            at_rest,
            ..QtCode::default()
        };
        for a in 0..3 {
            code.pos[a] = apply_residual(p.pos[a], pos[a], POS_BITS[a])?;
        }
        match raw {
            None => {
                code.largest = p.largest;
                for c in 0..3 {
                    code.rot[c] = apply_residual(p.rot[c], rot[c], ROT_BITS)?;
                }
            }
            Some((largest, c)) => {
                code.largest = largest;
                code.rot = c;
            }
        }
        out.push((car, Some(code)));
    }
    if !r.at_end() {
        return Err(WireError::Malformed("bits after the transforms".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transforms() -> Vec<QTransform> {
        (0..50)
            .map(|i| {
                let f = i as f32;
                QTransform {
                    position: Vec3::new(f * 3.7 - 90.0, 0.3 + f * 0.05, 120.0 - f * 4.1),
                    rotation: Quat::from_euler(glam::EulerRot::YXZ, f * 0.7, f * 0.05 - 1.0, 0.3),
                    at_rest: i % 3 == 0,
                }
            })
            .collect()
    }

    fn raw(ts: &[QTransform]) -> Vec<TransformEntry> {
        ts.iter()
            .enumerate()
            .map(|(i, t)| TransformEntry {
                car: 2 * i as u32,
                reference: None,
                code: t.code(),
            })
            .collect()
    }

    #[test]
    fn raw_round_trip_within_quantum() {
        let ts = transforms();
        let bytes = pack_transforms(&raw(&ts));
        // 80 bits each, a bit of id gap and three of base_ago.
        assert!(bytes.len() <= 50 * 11, "{}", bytes.len());
        let back = unpack_transforms(&bytes, 100, 64, |_, _| None).unwrap();
        assert_eq!(back.len(), ts.len());
        for (i, (a, (car, b))) in ts.iter().zip(&back).enumerate() {
            assert_eq!(*car, 2 * i as u32);
            let b = b.unwrap().transform();
            assert!(
                (a.position - b.position).abs().max_element() <= POSITION_QUANTUM_M * 0.5 + 1e-4
            );
            assert!(a.rotation.angle_between(b.rotation) < 0.01, "{a:?} {b:?}");
            assert_eq!(a.at_rest, b.at_rest);
            assert_eq!(b.code(), a.code(), "the code is a fixed point");
        }
        assert!(unpack_transforms(&bytes[..bytes.len() - 1], 100, 64, |_, _| None).is_err());
        assert!(unpack_transforms(&bytes, 100, 10, |_, _| None).is_err());
    }

    #[test]
    fn steady_motion_against_two_baselines_costs_few_bits_and_decodes_exactly() {
        // A car at 15 m/s turning at 0.4 rad/s, sampled every 2 ticks at 60 Hz.
        let at = |tick: u64| {
            let t = tick as f32 / 60.0;
            QTransform {
                position: Vec3::new(15.0 * t - 50.0, 0.31, 3.0 + 0.2 * t * t),
                rotation: Quat::from_rotation_y(0.4 * t),
                at_rest: false,
            }
            .code()
        };
        let (t0, t1, t) = (100, 104, 110);
        let e = TransformEntry {
            car: 3,
            reference: Some(TransformRef {
                base_ago: (t - t1) as u32,
                b1: at(t1),
                b0: Some(((t1 - t0) as u32, at(t0))),
            }),
            code: at(t),
        };
        let bits = entry_bits(&e, 0);
        assert!(bits <= 40, "{bits} bits");
        let bytes = pack_transforms(&[e]);
        let lookup = |car: u32, tick: u64| (car == 3).then(|| at(tick));
        let back = unpack_transforms(&bytes, t, 8, lookup).unwrap();
        assert_eq!(back, vec![(3, Some(at(t)))]);
        // Without the baselines it is skipped, not misread.
        let back = unpack_transforms(&bytes, t, 8, |_, _| None).unwrap();
        assert_eq!(back, vec![(3, None)]);
        // A single baseline, and a change of the largest component.
        let mut odd = at(t);
        odd.largest = (odd.largest + 1) % 4;
        let e1 = TransformEntry {
            car: 5,
            reference: Some(TransformRef {
                base_ago: 6,
                b1: at(t1),
                b0: None,
            }),
            code: odd,
        };
        let bytes = pack_transforms(&[e, e1]);
        let lookup = |_: u32, tick: u64| Some(at(tick));
        let back = unpack_transforms(&bytes, t, 8, lookup).unwrap();
        assert_eq!(back, vec![(3, Some(at(t))), (5, Some(odd))]);
    }

    #[test]
    fn clamps_instead_of_wrapping() {
        let t = QTransform {
            position: Vec3::new(1e9, f32::NAN, -1e9),
            rotation: Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0),
            at_rest: false,
        };
        let back = t.code().transform();
        assert!((back.position.x - (HORIZONTAL_LIMIT_M - POSITION_QUANTUM_M)).abs() < 0.01);
        assert!((back.position.z + HORIZONTAL_LIMIT_M).abs() < 0.01);
        assert!(back.rotation.is_finite());
    }
}
