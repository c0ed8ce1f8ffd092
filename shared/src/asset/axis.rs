//! Axes and frames: which source axis is up and which is forward, and the
//! proper rotation that takes source coordinates into the car frame.
//!
//! The car frame is +X forward, +Y up, +Z right (see
//! [`crate::world::CarModel::wheel_hubs`]). A source frame is named by its
//! up and forward axes; its right axis is `forward × up` (source data is
//! taken as right-handed, as OBJ, glTF and every common tool are). The map
//! sends a point `p` to `(p·forward, p·up, p·right)`: the rows of the matrix
//! are an orthonormal right-handed triple, so its determinant is +1 — a
//! proper rotation that keeps triangle winding and handedness. Mirroring
//! maps are impossible by construction.
//!
//! It does not scale or translate: see [`super`] for scale and recentring.

use std::fmt;
use std::str::FromStr;

use glam::Vec3;

use super::AssetError;

/// A signed coordinate axis, written `+X`, `-X`, `+Y`, `-Y`, `+Z`, `-Z`
/// (the `+` may be left out; case-insensitive).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// +X.
    PosX,
    /// -X.
    NegX,
    /// +Y.
    PosY,
    /// -Y.
    NegY,
    /// +Z.
    PosZ,
    /// -Z.
    NegZ,
}

impl Axis {
    /// Every axis, in the order `+X, -X, +Y, -Y, +Z, -Z`.
    pub const ALL: [Self; 6] = [
        Self::PosX,
        Self::NegX,
        Self::PosY,
        Self::NegY,
        Self::PosZ,
        Self::NegZ,
    ];

    /// The unit vector.
    pub fn vector(self) -> Vec3 {
        match self {
            Self::PosX => Vec3::X,
            Self::NegX => Vec3::NEG_X,
            Self::PosY => Vec3::Y,
            Self::NegY => Vec3::NEG_Y,
            Self::PosZ => Vec3::Z,
            Self::NegZ => Vec3::NEG_Z,
        }
    }

    /// 0 for X, 1 for Y, 2 for Z.
    pub fn index(self) -> usize {
        self.index_const()
    }

    const fn index_const(self) -> usize {
        match self {
            Self::PosX | Self::NegX => 0,
            Self::PosY | Self::NegY => 1,
            Self::PosZ | Self::NegZ => 2,
        }
    }

    /// +1 or -1.
    pub fn sign(self) -> f32 {
        match self {
            Self::PosX | Self::PosY | Self::PosZ => 1.0,
            Self::NegX | Self::NegY | Self::NegZ => -1.0,
        }
    }

    /// The positive axis along `index` (0 X, 1 Y, 2 Z; anything else Z).
    pub fn positive(index: usize) -> Self {
        match index {
            0 => Self::PosX,
            1 => Self::PosY,
            _ => Self::PosZ,
        }
    }

    /// The opposite axis.
    pub fn opposite(self) -> Self {
        match self {
            Self::PosX => Self::NegX,
            Self::NegX => Self::PosX,
            Self::PosY => Self::NegY,
            Self::NegY => Self::PosY,
            Self::PosZ => Self::NegZ,
            Self::NegZ => Self::PosZ,
        }
    }

    /// `p`'s coordinate along this axis (exact: a component, maybe negated).
    pub fn component(self, p: Vec3) -> f32 {
        let v = p.to_array()[self.index()];
        if self.sign() > 0.0 {
            v
        } else {
            -v
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = if self.sign() > 0.0 { '+' } else { '-' };
        let a = ['X', 'Y', 'Z'][self.index()];
        write!(f, "{s}{a}")
    }
}

impl FromStr for Axis {
    type Err = AssetError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim().to_ascii_uppercase();
        Ok(match t.as_str() {
            "+X" | "X" => Self::PosX,
            "-X" => Self::NegX,
            "+Y" | "Y" => Self::PosY,
            "-Y" => Self::NegY,
            "+Z" | "Z" => Self::PosZ,
            "-Z" => Self::NegZ,
            _ => return Err(AssetError::UnknownAxis(s.to_owned())),
        })
    }
}

/// A source frame: its up and forward axes (perpendicular by construction).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame {
    up: Axis,
    forward: Axis,
}

impl Frame {
    /// The car frame itself (+Y up, +X forward).
    pub const CAR: Self = Self {
        up: Axis::PosY,
        forward: Axis::PosX,
    };

    /// A frame; refuses `up` and `forward` along the same line
    /// ([`AssetError::AxesNotPerpendicular`]).
    pub fn new(up: Axis, forward: Axis) -> Result<Self, AssetError> {
        if up.index() == forward.index() {
            return Err(AssetError::AxesNotPerpendicular { up, forward });
        }
        Ok(Self { up, forward })
    }

    /// [`Frame::new`] for constants: `None` when the axes are not
    /// perpendicular.
    pub const fn new_const(up: Axis, forward: Axis) -> Option<Self> {
        if up.index_const() == forward.index_const() {
            None
        } else {
            Some(Self { up, forward })
        }
    }

    /// The up axis.
    pub fn up(self) -> Axis {
        self.up
    }

    /// The forward axis.
    pub fn forward(self) -> Axis {
        self.forward
    }

    /// The source's right axis, `forward × up`.
    pub fn right(self) -> Axis {
        let r = self.forward.vector().cross(self.up.vector());
        // Exactly one non-zero component of ±1.
        Axis::ALL
            .into_iter()
            .find(|a| a.vector() == r)
            .unwrap_or(Axis::PosZ)
    }

    /// `p` (source coordinates) in the car frame: `(p·forward, p·up,
    /// p·right)`. Exact (only picks and negates components).
    pub fn to_car(self, p: Vec3) -> Vec3 {
        Vec3::new(
            self.forward.component(p),
            self.up.component(p),
            self.right().component(p),
        )
    }

    /// The rotation's matrix rows (forward, up, right as source vectors).
    pub fn rows(self) -> [Vec3; 3] {
        [
            self.forward.vector(),
            self.up.vector(),
            self.right().vector(),
        ]
    }
}

impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "up {}, forward {}", self.up, self.forward)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn every_frame_is_a_proper_rotation() {
        let mut frames = 0;
        for up in Axis::ALL {
            for forward in Axis::ALL {
                let Ok(f) = Frame::new(up, forward) else {
                    assert_eq!(up.index(), forward.index());
                    continue;
                };
                frames += 1;
                let [a, b, c] = f.rows();
                let det = a.dot(b.cross(c));
                assert_eq!(det, 1.0, "{f}");
                assert_eq!(f.to_car(forward.vector()), Vec3::X, "{f}");
                assert_eq!(f.to_car(up.vector()), Vec3::Y, "{f}");
                // A counter-clockwise triangle stays counter-clockwise: its
                // normal is rotated, not mirrored.
                let (p, q, r) = (
                    Vec3::ZERO,
                    Vec3::new(1.0, 0.2, 0.0),
                    Vec3::new(0.3, 1.0, 0.5),
                );
                let n = (q - p).cross(r - p);
                let n2 = (f.to_car(q) - f.to_car(p)).cross(f.to_car(r) - f.to_car(p));
                assert!((n2 - f.to_car(n)).length() < 1e-6, "{f}");
            }
        }
        assert_eq!(frames, 24);
    }

    #[test]
    fn known_frames() {
        // Trigger Rally: +Z up, +Y forward, +X right -> (y, z, x).
        let tr = Frame::new(Axis::PosZ, Axis::PosY).unwrap();
        assert_eq!(
            tr.to_car(Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(2.0, 3.0, 1.0)
        );
        // glTF: +Y up, +Z forward, so +X is the car's left.
        let gltf = Frame::new(Axis::PosY, Axis::PosZ).unwrap();
        assert_eq!(gltf.right(), Axis::NegX);
        assert_eq!(
            gltf.to_car(Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(3.0, 2.0, -1.0)
        );
        // The old UpAxis::Z: +Z up, +X forward -> (x, z, -y).
        let z_up = Frame::new(Axis::PosZ, Axis::PosX).unwrap();
        assert_eq!(
            z_up.to_car(Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(1.0, 3.0, -2.0)
        );
        assert_eq!(
            Frame::CAR.to_car(Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(1.0, 2.0, 3.0)
        );
    }

    #[test]
    fn axis_parsing() {
        assert_eq!("+x".parse::<Axis>().unwrap(), Axis::PosX);
        assert_eq!(" -Z ".parse::<Axis>().unwrap(), Axis::NegZ);
        assert_eq!("Y".parse::<Axis>().unwrap(), Axis::PosY);
        for a in Axis::ALL {
            assert_eq!(a.to_string().parse::<Axis>().unwrap(), a);
        }
        for bad in ["", "up", "+W", "++X", "x+"] {
            assert!(
                matches!(bad.parse::<Axis>(), Err(AssetError::UnknownAxis(s)) if s == bad),
                "{bad:?}"
            );
        }
        assert!(matches!(
            Frame::new(Axis::PosY, Axis::NegY),
            Err(AssetError::AxesNotPerpendicular { .. })
        ));
        assert!(Frame::new(Axis::PosX, Axis::PosX).is_err());
    }
}
