//! Guesses for a bare mesh (no description, no `.vehicle` file).
//!
//! - Up: +Y (the glTF spec says so; OBJ has no convention, and +Y is what
//!   most OBJ exporters write).
//! - Forward: glTF +Z (the spec: "the front of a glTF asset faces +Z");
//!   OBJ: the longer horizontal axis (perpendicular to up), positive way.
//! - Units: the car must be 2.5–7 m long along forward; the first of
//!   metres, centimetres, millimetres, decimetres and inches that makes it
//!   so, else scaled to [`FALLBACK_LENGTH_M`].
//! - Mass: [`DEFAULT_CAR_MASS_KG`].
//!
//! Anything given explicitly (`--up`, `--forward`, `--length-m`, `--scale`,
//! `--mass-kg`) replaces its guess. The result says what was assumed in one
//! line ([`Guess::summary`]), for the binaries to print.

use std::path::Path;

use glam::Vec3;

use super::axis::{Axis, Frame};
use super::description::Scale;
use super::{AssetError, Overrides};
use crate::mesh::DEFAULT_CAR_MASS_KG;

/// Shortest plausible car, m.
pub const MIN_LENGTH_M: f32 = 2.5;
/// Longest plausible car, m.
pub const MAX_LENGTH_M: f32 = 7.0;
/// Length given to a mesh no unit makes plausible, m.
pub const FALLBACK_LENGTH_M: f32 = 4.5;

/// Units tried, in order: (name, metres per unit).
pub const UNITS: [(&str, f32); 5] = [
    ("metres", 1.0),
    ("centimetres", 0.01),
    ("millimetres", 0.001),
    ("decimetres", 0.1),
    ("inches", 0.0254),
];

/// What was decided for a bare mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Guess {
    /// The frame.
    pub frame: Frame,
    /// Source units to metres.
    pub scale: f32,
    /// Mass, kg.
    pub mass_kg: f32,
    /// One line saying what was assumed and why.
    pub summary: String,
}

/// Extent of `positions` along each source axis.
pub fn extents(positions: &[Vec3]) -> Vec3 {
    let (lo, hi) = crate::mesh::bounds(positions);
    (hi - lo).max(Vec3::ZERO)
}

/// The guesses for a mesh at `path` with `positions` (source frame).
pub fn guess(path: &Path, positions: &[Vec3], o: &Overrides) -> Result<Guess, AssetError> {
    let gltf = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"));
    let format = if gltf { "glTF" } else { "OBJ" };
    let ext = extents(positions).to_array();
    let mut said = Vec::new();

    let up = match o.up {
        Some(a) => {
            said.push(format!("up {a} (given)"));
            a
        }
        None => {
            said.push(format!("up +Y ({format} convention)"));
            Axis::PosY
        }
    };
    let forward = match o.forward {
        Some(a) => {
            said.push(format!("forward {a} (given)"));
            a
        }
        None if gltf && up.index() != 2 => {
            said.push("forward +Z (glTF spec)".into());
            Axis::PosZ
        }
        None => {
            let (a, b) = match up.index() {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            let axis = Axis::positive(if ext[b] > ext[a] { b } else { a });
            said.push(format!("forward {axis} (longest horizontal extent)"));
            axis
        }
    };
    let frame = Frame::new(up, forward)?;
    let length = ext[forward.index()];
    if !(length.is_finite() && length > 0.0) {
        return Err(AssetError::NoLength { axis: forward });
    }
    let scale = match o.scale()? {
        Some(Scale::Factor(s)) => {
            said.push(format!("scale {s} (given, length {:.2} m)", length * s));
            s
        }
        Some(Scale::LengthM(l)) => {
            said.push(format!("length {l} m (given)"));
            l / length
        }
        None => match UNITS
            .iter()
            .find(|(_, m)| (MIN_LENGTH_M..=MAX_LENGTH_M).contains(&(length * m)))
        {
            Some((name, m)) => {
                said.push(format!("units {name} (length {:.2} m)", length * m));
                *m
            }
            None => {
                said.push(format!(
                    "length {FALLBACK_LENGTH_M} m (no unit gives {MIN_LENGTH_M}-{MAX_LENGTH_M} m)"
                ));
                FALLBACK_LENGTH_M / length
            }
        },
    };
    let mass_kg = match o.mass_kg {
        Some(m) => {
            said.push(format!("mass {m} kg (given)"));
            super::description::check_mass(m)?
        }
        None => {
            said.push(format!("mass {DEFAULT_CAR_MASS_KG} kg (default)"));
            DEFAULT_CAR_MASS_KG
        }
    };
    let summary = format!(
        "{}: no car description, assumed {}; override with --up, --forward, --length-m, --mass-kg",
        path.display(),
        said.join(", ")
    );
    Ok(Guess {
        frame,
        scale,
        mass_kg,
        summary,
    })
}
