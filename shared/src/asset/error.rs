//! Why a car asset (description, `.vehicle` file or bare mesh) was refused.

use std::path::PathBuf;

use super::Axis;
use crate::mesh::MeshError;

/// Why a car asset could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// The description or `.vehicle` file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The description is not valid TOML, or has an unknown key, a missing
    /// key or a value of the wrong type.
    #[error("{path}: bad car description: {message}")]
    Toml {
        /// The description file.
        path: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// An axis that is not one of `+X`, `-X`, `+Y`, `-Y`, `+Z`, `-Z`.
    #[error("unknown axis {0:?} (expected +X, -X, +Y, -Y, +Z or -Z)")]
    UnknownAxis(String),
    /// `up` and `forward` are the same axis or opposite axes.
    #[error("up ({up}) and forward ({forward}) must be perpendicular axes")]
    AxesNotPerpendicular {
        /// The up axis.
        up: Axis,
        /// The forward axis.
        forward: Axis,
    },
    /// The render mesh named by the description (or `.vehicle` file) does
    /// not exist.
    #[error("mesh file {path} does not exist")]
    MissingMesh {
        /// The path, resolved against the description's folder.
        path: PathBuf,
    },
    /// The mass is NaN, infinite, zero or negative.
    #[error("mass_kg must be a positive finite number, not {0}")]
    BadMass(f32),
    /// `centre_of_mass` has a NaN or infinite coordinate.
    #[error("centre_of_mass must be three finite numbers, not {0:?}")]
    BadCentreOfMass([f32; 3]),
    /// The file's centre of mass (in its mesh's units and axes) lies outside
    /// the mesh's bounding box: no body balances there.
    #[error("the centre of mass {0:?} lies outside the mesh's bounding box")]
    CentreOfMassOutside([f32; 3]),
    /// `scale` or `length_m` is NaN, infinite, zero or negative.
    #[error("{field} must be a positive finite number, not {value}")]
    BadScale {
        /// `scale` or `length_m`.
        field: &'static str,
        /// The value given.
        value: f32,
    },
    /// Both `scale` and `length_m` are given.
    #[error("give either scale or length_m, not both")]
    ConflictingScale,
    /// `control_points` is outside the supported range.
    #[error("control_points must be in {min}..={max}, not {value}")]
    BadControlPoints {
        /// The value given.
        value: u32,
        /// Smallest accepted.
        min: u32,
        /// Largest accepted.
        max: u32,
    },
    /// A zone names a damage material that the material table does not
    /// have.
    #[error("unknown material {name:?} (known: {known})")]
    UnknownMaterial {
        /// The name given.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A zone names a mesh part (object, group or material name) that the
    /// mesh does not have.
    #[error("the mesh has no part named {name:?} (it has: {known})")]
    UnknownMeshPart {
        /// The name given.
        name: String,
        /// The mesh's part names, comma-separated.
        known: String,
    },
    /// A zone's region is malformed (a fraction outside `(0, 1]`, or a
    /// zone that selects nothing: no `region` and no `mesh_part`).
    #[error("zone {zone}: {reason}")]
    BadZone {
        /// Index of the zone in the description (0-based).
        zone: usize,
        /// What is wrong.
        reason: String,
    },
    /// An asset name that is not 1 to 64 of `A-Z a-z 0-9 _ - .` (not
    /// starting with a dot).
    #[error("bad asset name {0:?} (1-64 of A-Z a-z 0-9 _ - ., not starting with a dot)")]
    BadName(String),
    /// The render mesh could not be loaded or is invalid.
    #[error("{path}: {source}")]
    Mesh {
        /// The mesh file.
        path: PathBuf,
        /// Why.
        source: MeshError,
    },
    /// A Trigger Rally `.vehicle` file lacks what is needed (body model,
    /// body scale) or holds a bad value.
    #[error("{path}: bad .vehicle file: {reason}")]
    Vehicle {
        /// The `.vehicle` file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The file is not a car description (`.car.toml`, `.toml`), a
    /// `.vehicle` file or a mesh (`.obj`, `.gltf`, `.glb`).
    #[error("{path}: not a car file (expected .car.toml, .vehicle, .obj, .gltf or .glb)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The mesh has no extent along its forward axis, so neither the
    /// length nor a scale can be derived from it.
    #[error("the mesh has no length along its forward axis ({axis})")]
    NoLength {
        /// The forward axis.
        axis: Axis,
    },
}

impl AssetError {
    pub(super) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
