//! Car transforms in 80 bits (after Gaffer On Games' snapshot compression):
//! position bounded to the arena at 2^-9 m (about 2 mm), orientation as the
//! smallest three quaternion components at 9 bits each, and an at-rest flag.
//!
//! | field | bits | range |
//! |---|---|---|
//! | x, z | 18 each | ±256 m |
//! | y | 14 | -2 m ..= 30 m |
//! | largest quaternion component | 2 | index 0..=3 |
//! | other three components | 9 each | ±1/√2 |
//! | at rest | 1 | |

use glam::{Quat, Vec3};

use super::bits::{BitReader, BitWriter};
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

impl QTransform {
    /// Appends the 80-bit packing of this transform (clamped to the ranges).
    pub(super) fn pack(&self, w: &mut BitWriter) {
        let half = HORIZONTAL_LIMIT_M;
        w.write(quantise(self.position.x, -half, XZ_BITS), XZ_BITS);
        w.write(quantise(self.position.y, Y_MIN_M, Y_BITS), Y_BITS);
        w.write(quantise(self.position.z, -half, XZ_BITS), XZ_BITS);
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
        w.write(largest as u32, 2);
        let max_q = ((1u32 << ROT_BITS) - 1) as f32;
        for (i, v) in c.iter().enumerate() {
            if i == largest {
                continue;
            }
            let unit = ((v * sign / ROT_SCALE).clamp(-1.0, 1.0) + 1.0) * 0.5;
            w.write((unit * max_q).round() as u32, ROT_BITS);
        }
        w.write(u32::from(self.at_rest), 1);
    }

    /// Reads one packed transform.
    pub(super) fn unpack(r: &mut BitReader<'_>) -> Result<Self, WireError> {
        let half = HORIZONTAL_LIMIT_M;
        let x = dequantise(r.read(XZ_BITS)?, -half);
        let y = dequantise(r.read(Y_BITS)?, Y_MIN_M);
        let z = dequantise(r.read(XZ_BITS)?, -half);
        let largest = r.read(2)? as usize;
        let max_q = ((1u32 << ROT_BITS) - 1) as f32;
        let mut c = [0.0f32; 4];
        let mut sum = 0.0;
        for (i, slot) in c.iter_mut().enumerate() {
            if i == largest {
                continue;
            }
            let v = (r.read(ROT_BITS)? as f32 / max_q * 2.0 - 1.0) * ROT_SCALE;
            *slot = v;
            sum += v * v;
        }
        c[largest] = (1.0 - sum).max(0.0).sqrt();
        let at_rest = r.read(1)? == 1;
        Ok(Self {
            position: Vec3::new(x, y, z),
            rotation: Quat::from_array(c).normalize(),
            at_rest,
        })
    }
}

/// Packs transforms, in order, into `TRANSFORM_BITS` each.
pub fn pack_all(transforms: &[QTransform]) -> Vec<u8> {
    let mut w = BitWriter::default();
    for t in transforms {
        t.pack(&mut w);
    }
    w.finish()
}

/// Unpacks exactly `count` transforms.
pub fn unpack_all(bytes: &[u8], count: usize) -> Result<Vec<QTransform>, WireError> {
    let need = (count * TRANSFORM_BITS as usize).div_ceil(8);
    if bytes.len() != need {
        return Err(WireError::Malformed(format!(
            "{count} transforms need {need} bytes, got {}",
            bytes.len()
        )));
    }
    let mut r = BitReader::new(bytes);
    (0..count).map(|_| QTransform::unpack(&mut r)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_within_quantum() {
        let ts: Vec<QTransform> = (0..50)
            .map(|i| {
                let f = i as f32;
                QTransform {
                    position: Vec3::new(f * 3.7 - 90.0, 0.3 + f * 0.05, 120.0 - f * 4.1),
                    rotation: Quat::from_euler(glam::EulerRot::YXZ, f * 0.7, f * 0.05 - 1.0, 0.3),
                    at_rest: i % 3 == 0,
                }
            })
            .collect();
        let bytes = pack_all(&ts);
        assert_eq!(bytes.len(), 50 * 10);
        let back = unpack_all(&bytes, ts.len()).unwrap();
        for (a, b) in ts.iter().zip(&back) {
            assert!(
                (a.position - b.position).abs().max_element() <= POSITION_QUANTUM_M * 0.5 + 1e-4
            );
            assert!(a.rotation.angle_between(b.rotation) < 0.01, "{a:?} {b:?}");
            assert_eq!(a.at_rest, b.at_rest);
        }
        assert!(unpack_all(&bytes[..bytes.len() - 1], ts.len()).is_err());
    }

    #[test]
    fn clamps_instead_of_wrapping() {
        let t = QTransform {
            position: Vec3::new(1e9, f32::NAN, -1e9),
            rotation: Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0),
            at_rest: false,
        };
        let back = unpack_all(&pack_all(&[t]), 1).unwrap()[0];
        assert!((back.position.x - (HORIZONTAL_LIMIT_M - POSITION_QUANTUM_M)).abs() < 0.01);
        assert!((back.position.z + HORIZONTAL_LIMIT_M).abs() < 0.01);
        assert!(back.rotation.is_finite());
    }
}
