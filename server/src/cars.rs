//! The server's car models: the embedded default car, or the cars of the
//! `--car FILE` flags (descriptions, Trigger Rally `.vehicle` files, bare
//! meshes), loaded with crumple-shared's one loader
//! ([`crumple_shared::asset`]) and assigned to the arena's slots in turn.
//!
//! A car whose render mesh is too large to send to clients that lack it
//! ([`crumple_shared::wire::MAX_MESH_BYTES`]) is refused at start-up. What was assumed about a
//! bare mesh is logged. It does not watch the files or reload them.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use tracing::info;

use crumple_shared::asset::{load_car, AssetError, CarAsset, Overrides};
use crumple_shared::wire::MeshData;
use crumple_shared::world::{CarModel, WorldError};

/// Why a car could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum CarError {
    /// The car file was refused.
    #[error(transparent)]
    Asset(#[from] AssetError),
    /// Its model could not be built.
    #[error("{path}: {source}")]
    Model {
        /// The car file.
        path: PathBuf,
        /// Why.
        source: WorldError,
    },
    /// Its render mesh is larger than clients can be sent.
    #[error("{path}: render mesh of {bytes} bytes is over the {limit}-byte limit for sending it")]
    MeshTooLarge {
        /// The car file.
        path: PathBuf,
        /// Its size on the wire.
        bytes: usize,
        /// [`crumple_shared::wire::MAX_MESH_BYTES`].
        limit: usize,
    },
    /// Two files give cars of the same asset name but different meshes.
    #[error("two cars are named {0:?} but have different meshes")]
    DuplicateName(String),
}

/// One model per file, with `control_points` points (no files: the
/// embedded default car).
pub fn load_models(files: &[PathBuf], control_points: u32) -> Result<Vec<Arc<CarModel>>, CarError> {
    if files.is_empty() {
        let model = CarAsset::embedded()
            .model_with_points(control_points)
            .map_err(|source| CarError::Model {
                path: PathBuf::from("<embedded>"),
                source,
            })?;
        return Ok(vec![Arc::new(model)]);
    }
    let mut models: Vec<Arc<CarModel>> = Vec::with_capacity(files.len());
    for path in files {
        let model = load_one(path, control_points)?;
        // The same file twice shares one model; different meshes under one
        // name would make clients' lookups ambiguous.
        if let Some(m) = models.iter().find(|m| m.asset == model.asset) {
            if m.mesh_digest != model.mesh_digest {
                return Err(CarError::DuplicateName(model.asset.clone()));
            }
            models.push(m.clone());
        } else {
            models.push(Arc::new(model));
        }
    }
    Ok(models)
}

fn load_one(path: &Path, control_points: u32) -> Result<CarModel, CarError> {
    let asset = load_car(path, &Overrides::default())?;
    if let Some(line) = &asset.assumed {
        info!("{line}");
    }
    if let Err(crumple_shared::wire::WireError::TooLarge { len, limit }) =
        MeshData::new(0, &asset.mesh)
    {
        return Err(CarError::MeshTooLarge {
            path: path.to_path_buf(),
            bytes: len,
            limit,
        });
    }
    let model = asset
        .model_with_points(control_points)
        .map_err(|source| CarError::Model {
            path: path.to_path_buf(),
            source,
        })?;
    info!(
        car = %asset.name,
        vertices = asset.mesh.positions.len(),
        mass_kg = asset.mass_kg,
        mesh_digest = %model.mesh_digest,
        "car loaded"
    );
    Ok(model)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn van() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../cars/box-van/box-van.car.toml")
    }

    #[test]
    fn no_files_is_the_default_car_and_files_share_models_by_name() {
        let m = load_models(&[], 24).unwrap();
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].asset, crumple_shared::world::DEFAULT_ASSET);
        let m = load_models(&[van(), van()], 24).unwrap();
        assert_eq!(m.len(), 2);
        assert!(Arc::ptr_eq(&m[0], &m[1]));
        assert_eq!(m[0].asset, "box-van");
        assert_eq!(m[0].control.rest.len(), 24);
        assert_eq!(m[0].mass_kg, 1900.0);
    }

    #[test]
    fn a_bad_file_is_a_typed_error() {
        assert!(matches!(
            load_models(&[PathBuf::from("nope.car.toml")], 24),
            Err(CarError::Asset(AssetError::Io { .. }))
        ));
    }
}
