//! Car assets: one loader that turns a car file into a [`CarAsset`] (render
//! mesh in the car frame, mass, default level of detail, material zones)
//! and from it a [`CarModel`].
//!
//! Accepted files ([`load_car`]):
//! - a car description, `*.car.toml` ([`description`]): mesh path, axes,
//!   scale, mass, centre of mass, control points, material zones ([`zone`]);
//! - a Trigger Rally `.vehicle` file ([`vehicle`]): its body OBJ, +Z up,
//!   +Y forward, its body `scale`, its `mass`, its centre of mass (the body
//!   part's `pos`), the default zones;
//! - a bare mesh (`.obj`, `.gltf`, `.glb`): documented guesses ([`guess`]),
//!   reported as one line in [`CarAsset::assumed`] for the binaries to print.
//!
//! Every source frame is mapped to the car frame (+X forward, +Y up, +Z
//! right) by a proper rotation ([`axis`]), then scaled to metres and
//! moved so its origin is the centre of mass (the file's, else the assumed
//! one, [`crate::mesh::to_car_origin`]), then validated like every
//! [`RenderMesh`]. [`Overrides`] (the `--up`, `--forward`, `--length-m`,
//! `--scale`, `--mass-kg`, `--control-points` flags) replace what the file
//! says or what was guessed.
//!
//! What it does not do: it reads only the files named (the description,
//! the mesh, a glTF's buffers; never an OBJ's `.mtl`), reads no environment
//! and no clock. Where cars are cached and which directories are searched
//! is the callers' business ([`find_in_dir`] searches one given folder).

pub mod axis;
pub mod description;
mod error;
pub mod guess;
pub mod vehicle;
pub mod zone;

use std::path::{Path, PathBuf};

pub use axis::{Axis, Frame};
pub use description::{CarDescription, Scale};
pub use error::AssetError;
pub use vehicle::TRIGGER_RALLY_CARS;
pub use zone::{Region, Zone, ZoneSet, ZoneSpec};

use glam::Vec3;

use crate::digest::Digest;
use crate::mesh::{
    default_car, load_mesh_raw, MeshLimits, MeshParts, RawMesh, RenderMesh, DEFAULT_CAR_MASS_KG,
};
use crate::world::{CarModel, WorldError, DEFAULT_ASSET};

/// What the flags say, overriding the file or the guesses (`None`: not
/// given).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Overrides {
    /// The mesh's up axis.
    pub up: Option<Axis>,
    /// The mesh's forward axis.
    pub forward: Option<Axis>,
    /// Length along forward, m.
    pub length_m: Option<f32>,
    /// Source units to metres.
    pub scale: Option<f32>,
    /// Total mass, kg.
    pub mass_kg: Option<f32>,
    /// Default level of detail.
    pub control_points: Option<u32>,
}

impl Overrides {
    /// The scale given, if any (checked; both at once is an error).
    pub fn scale(&self) -> Result<Option<Scale>, AssetError> {
        if self.scale.is_none() && self.length_m.is_none() {
            return Ok(None);
        }
        Scale::from_fields(self.scale, self.length_m).map(Some)
    }

    /// Whether nothing is given.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// Where an asset came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CarSource {
    /// The embedded default car (built in code).
    Embedded,
    /// A car description file.
    Description(PathBuf),
    /// A Trigger Rally `.vehicle` file.
    Vehicle(PathBuf),
    /// A bare mesh file.
    Mesh(PathBuf),
    /// A mesh received from a server.
    Received,
}

/// A loaded car: everything needed to build its [`CarModel`].
#[derive(Clone, Debug, PartialEq)]
pub struct CarAsset {
    /// Asset id: clients look the mesh up by this name.
    pub name: String,
    /// The render mesh: car frame (+X forward, +Y up, +Z right), metres,
    /// origin at the centre of mass (the file's, else the assumed one,
    /// [`crate::mesh::to_car_origin`]).
    pub mesh: RenderMesh,
    /// The mesh part of each vertex (for zones by part name).
    pub parts: MeshParts,
    /// Total mass, kg.
    pub mass_kg: f32,
    /// Default level of detail.
    pub control_points: u32,
    /// Material zones.
    pub zones: ZoneSet,
    /// Where it came from.
    pub source: CarSource,
    /// What was assumed for a bare mesh (one line), else `None`.
    pub assumed: Option<String>,
}

impl CarAsset {
    /// The embedded default car: [`DEFAULT_ASSET`], [`DEFAULT_CAR_MASS_KG`],
    /// 60 points, the default zones.
    pub fn embedded() -> Self {
        Self {
            name: DEFAULT_ASSET.to_owned(),
            mesh: default_car(),
            parts: MeshParts::default(),
            mass_kg: DEFAULT_CAR_MASS_KG,
            control_points: description::DEFAULT_CONTROL_POINTS,
            zones: ZoneSet::default(),
            source: CarSource::Embedded,
            assumed: None,
        }
    }

    /// Digest of the render mesh (what clients check their copy against).
    pub fn mesh_digest(&self) -> Digest {
        self.mesh.digest()
    }

    /// The car model at its default level of detail.
    pub fn model(&self) -> Result<CarModel, WorldError> {
        self.model_with_points(self.control_points)
    }

    /// The car model with `points` control points.
    pub fn model_with_points(&self, points: u32) -> Result<CarModel, WorldError> {
        CarModel::with_zones(
            &self.mesh,
            points,
            self.mass_kg,
            self.name.clone(),
            &self.zones,
            &self.parts,
        )
    }
}

/// Loads a car file (see the module docs) with the default mesh limits.
pub fn load_car(path: &Path, overrides: &Overrides) -> Result<CarAsset, AssetError> {
    load_car_with_limits(path, overrides, &MeshLimits::default())
}

/// Whether `path` is a car description (`.toml`).
pub fn is_description(path: &Path) -> bool {
    ext_is(path, &["toml"])
}

fn ext_is(path: &Path, exts: &[&str]) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| exts.iter().any(|x| e.eq_ignore_ascii_case(x)))
}

/// [`load_car`] with explicit mesh limits (a server bounds what it loads).
pub fn load_car_with_limits(
    path: &Path,
    o: &Overrides,
    limits: &MeshLimits,
) -> Result<CarAsset, AssetError> {
    if is_description(path) {
        let d = CarDescription::read(path)?;
        let frame = frame_with(d.frame, o)?;
        let scale = o.scale()?.unwrap_or(d.scale);
        let raw = read_mesh(&d.mesh, limits)?;
        let zones = ZoneSet::from_specs(
            d.default_material.as_deref(),
            d.zones.as_deref(),
            &raw.parts,
        )?;
        let (mesh, parts) = convert(raw, frame, scale, d.centre_of_mass, &d.mesh, limits)?;
        Ok(CarAsset {
            name: d.name,
            mesh,
            parts,
            mass_kg: description::check_mass(o.mass_kg.unwrap_or(d.mass_kg))?,
            control_points: description::check_control_points(
                o.control_points.unwrap_or(d.control_points),
            )?,
            zones,
            source: CarSource::Description(path.to_path_buf()),
            assumed: None,
        })
    } else if ext_is(path, &["vehicle"]) {
        let v = vehicle::read_vehicle(path)?;
        let frame = frame_with(v.frame, o)?;
        let scale = o.scale()?.unwrap_or(Scale::Factor(v.scale));
        let raw = read_mesh(&v.mesh, limits)?;
        // The file's centre of mass is in scaled metres; `convert` takes it
        // in the mesh's own units.
        let centre = v.centre_of_mass.map(|c| c / v.scale);
        let (mesh, parts) = convert(raw, frame, scale, centre, &v.mesh, limits)?;
        Ok(CarAsset {
            name: description::check_name(&description::default_name(path))?.to_owned(),
            mesh,
            parts,
            mass_kg: description::check_mass(o.mass_kg.unwrap_or(v.mass_kg))?,
            control_points: description::check_control_points(
                o.control_points
                    .unwrap_or(description::DEFAULT_CONTROL_POINTS),
            )?,
            zones: ZoneSet::default(),
            source: CarSource::Vehicle(path.to_path_buf()),
            assumed: None,
        })
    } else if ext_is(path, &["obj", "gltf", "glb"]) {
        let raw = read_mesh(path, limits)?;
        let g = guess::guess(path, &raw.positions, o)?;
        let (mesh, parts) = convert(raw, g.frame, Scale::Factor(g.scale), None, path, limits)?;
        Ok(CarAsset {
            name: description::check_name(&description::default_name(path))?.to_owned(),
            mesh,
            parts,
            mass_kg: g.mass_kg,
            control_points: description::check_control_points(
                o.control_points
                    .unwrap_or(description::DEFAULT_CONTROL_POINTS),
            )?,
            zones: ZoneSet::default(),
            source: CarSource::Mesh(path.to_path_buf()),
            assumed: Some(g.summary),
        })
    } else {
        Err(AssetError::UnknownFormat {
            path: path.to_path_buf(),
        })
    }
}

/// A frame with the overrides applied (each axis replaced if given).
fn frame_with(f: Frame, o: &Overrides) -> Result<Frame, AssetError> {
    Frame::new(o.up.unwrap_or(f.up()), o.forward.unwrap_or(f.forward()))
}

fn read_mesh(path: &Path, limits: &MeshLimits) -> Result<RawMesh, AssetError> {
    if !path.is_file() {
        return Err(AssetError::MissingMesh {
            path: path.to_path_buf(),
        });
    }
    load_mesh_raw(path, limits).map_err(|source| AssetError::Mesh {
        path: path.to_path_buf(),
        source,
    })
}

/// Rotates into the car frame, scales to metres, puts the origin at the
/// centre of mass (`centre`, in the mesh's coordinates, if the file gives
/// it; else the assumed one, [`crate::mesh::to_car_origin`]), validates.
fn convert(
    raw: RawMesh,
    frame: Frame,
    scale: Scale,
    centre: Option<Vec3>,
    path: &Path,
    limits: &MeshLimits,
) -> Result<(RenderMesh, MeshParts), AssetError> {
    let factor = match scale {
        Scale::Factor(s) => s,
        Scale::LengthM(l) => {
            let length = guess::extents(&raw.positions).to_array()[frame.forward().index()];
            if !(length.is_finite() && length > 0.0) {
                return Err(AssetError::NoLength {
                    axis: frame.forward(),
                });
            }
            l / length
        }
    };
    let mut positions: Vec<Vec3> = raw
        .positions
        .iter()
        .map(|&p| frame.to_car(p) * factor)
        .collect();
    match centre {
        Some(raw_c) => {
            let c = frame.to_car(raw_c) * factor;
            let (lo, hi) = crate::mesh::bounds(&positions);
            if !(c.cmpge(lo).all() && c.cmple(hi).all()) {
                return Err(AssetError::CentreOfMassOutside(raw_c.to_array()));
            }
            positions.iter_mut().for_each(|p| *p -= c);
        }
        None => crate::mesh::to_car_origin(&mut positions),
    }
    let mesh =
        RenderMesh::new(positions, raw.triangles, limits).map_err(|source| AssetError::Mesh {
            path: path.to_path_buf(),
            source,
        })?;
    Ok((mesh, raw.parts))
}

/// The file in `dir` that holds asset `name`, if any: tried in order
/// `NAME.car.toml`, `NAME.vehicle`, `NAME/NAME.car.toml`, `NAME/NAME.vehicle`,
/// `vehicles/NAME/NAME.vehicle` (the Trigger Rally cache layout), then
/// `NAME.obj`, `NAME.gltf`, `NAME.glb`. Names that are not valid asset
/// names ([`description::check_name`]) find nothing.
pub fn find_in_dir(dir: &Path, name: &str) -> Option<PathBuf> {
    description::check_name(name).ok()?;
    let candidates = [
        dir.join(format!("{name}.car.toml")),
        dir.join(format!("{name}.vehicle")),
        dir.join(name).join(format!("{name}.car.toml")),
        dir.join(name).join(format!("{name}.vehicle")),
        dir.join("vehicles")
            .join(name)
            .join(format!("{name}.vehicle")),
        dir.join(format!("{name}.obj")),
        dir.join(format!("{name}.gltf")),
        dir.join(format!("{name}.glb")),
    ];
    candidates.into_iter().find(|p| p.is_file())
}
