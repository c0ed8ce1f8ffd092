//! Car description files (`*.car.toml`): parsing and checking.
//!
//! ```toml
//! name = "box-van"            # asset id; default: the file name without .car.toml
//! mesh = "box-van.obj"        # OBJ or glTF, relative to this file (required)
//! up = "+Y"                   # the mesh's up axis: +X, -X, +Y, -Y, +Z, -Z (required)
//! forward = "+X"              # the mesh's forward axis, perpendicular to up (required)
//! length_m = 4.8              # scale so the length along `forward` is this...
//! # scale = 0.01              # ...or multiply the mesh units by this (not both; default 1)
//! mass_kg = 1900              # total mass (required, positive)
//! centre_of_mass = [0, 0.5, 0.45]  # in the mesh's units and axes, like a vertex
//!                             # (default: the middle of the length and width,
//!                             # 30 % of the height up)
//! control_points = 60         # default level of detail (default 60)
//! default_material = "steel"  # material of points in no zone (default steel)
//!
//! [[zone]]                    # no [[zone]] at all: the default bumper zones
//! material = "bumper"
//! region = { front = 0.06, below = 0.5 }
//!
//! [[zone]]
//! material = "bumper"
//! mesh_part = "rear_bumper"   # an OBJ object/group/usemtl or glTF node/mesh/material name
//! ```
//!
//! Zones are explained in [`super::zone`]. Unknown keys are errors (a typo
//! must not be silently ignored). This module only parses and checks values;
//! [`super::load_car`] loads the mesh and resolves mesh part names.

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::Deserialize;

use super::axis::{Axis, Frame};
use super::zone::{material_by_name, ZoneSpec};
use super::AssetError;

/// Control points of a description that does not say.
pub const DEFAULT_CONTROL_POINTS: u32 = 60;
/// Fewest control points accepted.
pub const MIN_CONTROL_POINTS: u32 = 8;
/// Most control points accepted.
pub const MAX_CONTROL_POINTS: u32 = 4096;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDescription {
    name: Option<String>,
    mesh: PathBuf,
    up: String,
    forward: String,
    scale: Option<f32>,
    length_m: Option<f32>,
    mass_kg: f32,
    centre_of_mass: Option<[f32; 3]>,
    control_points: Option<u32>,
    default_material: Option<String>,
    zone: Option<Vec<ZoneSpec>>,
}

/// How the mesh's units become metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scale {
    /// Multiply source units by this.
    Factor(f32),
    /// Scale so that the extent along `forward` is this many metres.
    LengthM(f32),
}

impl Scale {
    /// From the optional `scale` and `length_m` (neither: factor 1).
    pub fn from_fields(scale: Option<f32>, length_m: Option<f32>) -> Result<Self, AssetError> {
        let check = |field: &'static str, value: f32| {
            if value.is_finite() && value > 0.0 {
                Ok(value)
            } else {
                Err(AssetError::BadScale { field, value })
            }
        };
        match (scale, length_m) {
            (Some(_), Some(_)) => Err(AssetError::ConflictingScale),
            (Some(s), None) => Ok(Self::Factor(check("scale", s)?)),
            (None, Some(l)) => Ok(Self::LengthM(check("length_m", l)?)),
            (None, None) => Ok(Self::Factor(1.0)),
        }
    }
}

/// A checked description (the mesh is not loaded yet).
#[derive(Clone, Debug, PartialEq)]
pub struct CarDescription {
    /// Asset id.
    pub name: String,
    /// The mesh file, resolved against the description's folder.
    pub mesh: PathBuf,
    /// The mesh's frame.
    pub frame: Frame,
    /// Units to metres.
    pub scale: Scale,
    /// Total mass, kg.
    pub mass_kg: f32,
    /// The centre of mass in the mesh's own units and axes, if given.
    pub centre_of_mass: Option<Vec3>,
    /// Default level of detail.
    pub control_points: u32,
    /// Material of points in no zone (a name, checked).
    pub default_material: Option<String>,
    /// The zones as written (`None`: the default zones).
    pub zones: Option<Vec<ZoneSpec>>,
}

/// Checks a mass.
pub fn check_mass(mass_kg: f32) -> Result<f32, AssetError> {
    if mass_kg.is_finite() && mass_kg > 0.0 {
        Ok(mass_kg)
    } else {
        Err(AssetError::BadMass(mass_kg))
    }
}

/// Checks a control-point count.
pub fn check_control_points(value: u32) -> Result<u32, AssetError> {
    if (MIN_CONTROL_POINTS..=MAX_CONTROL_POINTS).contains(&value) {
        Ok(value)
    } else {
        Err(AssetError::BadControlPoints {
            value,
            min: MIN_CONTROL_POINTS,
            max: MAX_CONTROL_POINTS,
        })
    }
}

/// Checks an asset name: 1 to 64 of `A-Z a-z 0-9 _ - .`, not starting with
/// a dot (names travel to clients, which look them up as file names).
pub fn check_name(name: &str) -> Result<&str, AssetError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && !name.starts_with('.')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'));
    if ok {
        Ok(name)
    } else {
        Err(AssetError::BadName(name.to_owned()))
    }
}

/// The asset name a file gives by default: its name without `.car.toml`,
/// `.toml` or the mesh/vehicle extension.
pub fn default_name(path: &Path) -> String {
    let file = path.file_name().and_then(|s| s.to_str()).unwrap_or("car");
    let lower = file.to_ascii_lowercase();
    for ext in [".car.toml", ".toml", ".vehicle", ".obj", ".gltf", ".glb"] {
        if lower.ends_with(ext) && file.len() > ext.len() {
            return file[..file.len() - ext.len()].to_owned();
        }
    }
    file.to_owned()
}

impl CarDescription {
    /// Reads and checks a description file.
    pub fn read(path: &Path) -> Result<Self, AssetError> {
        let text = std::fs::read_to_string(path).map_err(AssetError::io(path))?;
        Self::parse(&text, path)
    }

    /// Parses and checks description text; `path` names it in errors and
    /// is the base of the relative mesh path.
    pub fn parse(text: &str, path: &Path) -> Result<Self, AssetError> {
        let raw: RawDescription = toml::from_str(text).map_err(|e| AssetError::Toml {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let up: Axis = raw.up.parse()?;
        let forward: Axis = raw.forward.parse()?;
        let frame = Frame::new(up, forward)?;
        let scale = Scale::from_fields(raw.scale, raw.length_m)?;
        let mass_kg = check_mass(raw.mass_kg)?;
        let centre_of_mass = match raw.centre_of_mass {
            Some(c) if c.iter().all(|x| x.is_finite()) => Some(Vec3::from_array(c)),
            Some(c) => return Err(AssetError::BadCentreOfMass(c)),
            None => None,
        };
        let control_points =
            check_control_points(raw.control_points.unwrap_or(DEFAULT_CONTROL_POINTS))?;
        if let Some(m) = &raw.default_material {
            material_by_name(m)?;
        }
        for z in raw.zone.iter().flatten() {
            material_by_name(&z.material)?;
        }
        let name = match raw.name {
            Some(n) => check_name(&n)?.to_owned(),
            None => check_name(&default_name(path))?.to_owned(),
        };
        let dir = path.parent().unwrap_or(Path::new(""));
        Ok(Self {
            name,
            mesh: dir.join(raw.mesh),
            frame,
            scale,
            mass_kg,
            centre_of_mass,
            control_points,
            default_material: raw.default_material,
            zones: raw.zone,
        })
    }
}
