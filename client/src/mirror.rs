//! The client's meshes: every mirrored car's high-detail mesh, rebuilt
//! incrementally from its quantised damage with `crumple-shared`'s skinning.
//!
//! A model's render mesh comes from, in order: the built-in default car
//! ([`DEFAULT_ASSET`]); the local assets folder (`--assets DIR`, searched
//! by [`crumple_shared::asset::find_in_dir`] and loaded with the shared
//! loader); the mesh the server sent ([`MeshData`]). Whatever the source,
//! its digest must equal the server's [`ModelInfo::mesh_digest`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::Vec3;

use crumple_shared::asset::{find_in_dir, load_car, AssetError, Overrides};
use crumple_shared::digest::Digest;
use crumple_shared::mesh::MeshError;
use crumple_shared::mesh::{default_car, RenderMesh};
use crumple_shared::quant::QDisp;
use crumple_shared::skin::{SkinError, SkinParams, SkinWeights, Skinner};
use crumple_shared::wire::{MeshData, ModelInfo};

pub use crumple_shared::world::DEFAULT_ASSET;

/// Why a car's mesh cannot be rebuilt.
#[derive(Debug, thiserror::Error)]
pub enum MirrorError {
    /// The server names a mesh asset this client does not have (not built
    /// in, not in the assets folder) and sent no mesh for it.
    #[error("unknown mesh asset {0:?}")]
    UnknownAsset(String),
    /// The local copy of the asset differs from the server's.
    #[error("mesh asset {0:?} differs from the server's (digest mismatch)")]
    AssetMismatch(String),
    /// The local copy of the asset could not be loaded.
    #[error("local asset: {0}")]
    Asset(#[from] AssetError),
    /// The mesh the server sent is not a valid mesh.
    #[error("mesh received for {asset:?}: {source}")]
    ReceivedMesh {
        /// The asset.
        asset: String,
        /// Why it is invalid.
        source: MeshError,
    },
    /// The mesh the server sent does not have the digest it announced.
    #[error("mesh received for {0:?} does not match its digest")]
    ReceivedMismatch(String),
    /// Skinning setup or update failed.
    #[error(transparent)]
    Skin(#[from] SkinError),
}

/// The render mesh and skin weights of one model (shared by its cars).
#[derive(Debug)]
struct ModelMesh {
    mesh: RenderMesh,
    weights: SkinWeights,
}

/// Every car's skinned mesh.
#[derive(Debug, Default)]
pub struct MeshMirror {
    with_normals: bool,
    assets: Option<PathBuf>,
    models: BTreeMap<u32, Arc<ModelMesh>>,
    cars: BTreeMap<u32, Skinner>,
    /// Vertices recomputed by incremental updates so far.
    pub vertices_updated: u64,
}

impl MeshMirror {
    /// An empty mirror; `with_normals` also keeps vertex normals.
    pub fn new(with_normals: bool) -> Self {
        Self {
            with_normals,
            ..Self::default()
        }
    }

    /// Looks assets up in `dir` (`None`: only built-in and received ones).
    pub fn with_assets(mut self, dir: Option<PathBuf>) -> Self {
        self.assets = dir;
        self
    }

    /// Makes the mesh of `car` (of model `info`) at zero damage (the mesh
    /// must be built in or in the assets folder).
    pub fn add_car(&mut self, car: u32, info: &ModelInfo) -> Result<(), MirrorError> {
        self.add_car_with(car, info, None)
    }

    /// [`Self::add_car`], falling back on `received`, the mesh the server
    /// sent for the model.
    pub fn add_car_with(
        &mut self,
        car: u32,
        info: &ModelInfo,
        received: Option<&MeshData>,
    ) -> Result<(), MirrorError> {
        let model = match self.models.get(&info.model) {
            Some(m) => m.clone(),
            None => {
                let mesh = resolve_mesh(info, self.assets.as_deref(), received)?;
                let m = Arc::new(model_mesh(info, mesh)?);
                self.models.insert(info.model, m.clone());
                m
            }
        };
        let skinner = if self.with_normals {
            Skinner::new(&model.mesh, model.weights.clone())?
        } else {
            Skinner::positions_only(&model.mesh, model.weights.clone())?
        };
        self.cars.insert(car, skinner);
        Ok(())
    }

    /// Brings `car`'s mesh to `points`, touching only the vertices that the
    /// changed control points influence.
    pub fn update(&mut self, car: u32, points: &[QDisp]) -> Result<(), MirrorError> {
        if let Some(s) = self.cars.get_mut(&car) {
            let st = s.update(points)?;
            self.vertices_updated += u64::from(st.vertices_moved);
        }
        Ok(())
    }

    /// Digest of `car`'s mesh.
    pub fn digest(&self, car: u32) -> Option<Digest> {
        self.cars.get(&car).map(Skinner::digest)
    }

    /// `car`'s deformed vertex positions.
    pub fn positions(&self, car: u32) -> Option<&[Vec3]> {
        self.cars.get(&car).map(Skinner::positions)
    }

    /// Cars with a mesh.
    pub fn len(&self) -> usize {
        self.cars.len()
    }

    /// Whether there is no mesh.
    pub fn is_empty(&self) -> bool {
        self.cars.is_empty()
    }
}

/// The render mesh of `info`'s asset (see the module docs), checked
/// against its digest.
pub fn resolve_mesh(
    info: &ModelInfo,
    assets: Option<&Path>,
    received: Option<&MeshData>,
) -> Result<RenderMesh, MirrorError> {
    if info.asset == DEFAULT_ASSET {
        let mesh = default_car();
        if mesh.digest() != info.mesh_digest {
            return Err(MirrorError::AssetMismatch(info.asset.clone()));
        }
        return Ok(mesh);
    }
    if let Some(path) = assets.and_then(|d| find_in_dir(d, &info.asset)) {
        let asset = load_car(&path, &Overrides::default())?;
        if asset.mesh.digest() != info.mesh_digest {
            return Err(MirrorError::AssetMismatch(info.asset.clone()));
        }
        return Ok(asset.mesh);
    }
    let Some(data) = received else {
        return Err(MirrorError::UnknownAsset(info.asset.clone()));
    };
    let mesh = data.to_mesh().map_err(|source| MirrorError::ReceivedMesh {
        asset: info.asset.clone(),
        source,
    })?;
    if mesh.digest() != info.mesh_digest {
        return Err(MirrorError::ReceivedMismatch(info.asset.clone()));
    }
    Ok(mesh)
}

fn model_mesh(info: &ModelInfo, mesh: RenderMesh) -> Result<ModelMesh, MirrorError> {
    let rest: Vec<Vec3> = info.rest.iter().map(|p| Vec3::from_array(*p)).collect();
    let params = SkinParams::new(info.skin_alpha, info.skin_k)?;
    let weights = SkinWeights::compute(&rest, &mesh.positions, &params)?;
    Ok(ModelMesh { mesh, weights })
}

/// Digest of the mesh that `info`'s model takes at `points` (on `mesh`,
/// which must be the model's), rebuilt from scratch.
pub fn reference_mesh_digest_on(
    info: &ModelInfo,
    mesh: RenderMesh,
    points: &[QDisp],
) -> Result<Digest, MirrorError> {
    if mesh.digest() != info.mesh_digest {
        return Err(MirrorError::AssetMismatch(info.asset.clone()));
    }
    let m = model_mesh(info, mesh)?;
    let mut s = Skinner::positions_only(&m.mesh, m.weights)?;
    s.rebuild_full(points)?;
    Ok(s.digest())
}

/// Digest of the mesh that `info`'s model takes at `points`, rebuilt from
/// scratch (the reference that incremental mirrors are checked against;
/// built-in assets only: see [`reference_mesh_digest_on`]).
pub fn reference_mesh_digest(
    info: &ModelInfo,
    points: &[QDisp],
    with_normals: bool,
) -> Result<Digest, MirrorError> {
    let m = model_mesh(info, resolve_mesh(info, None, None)?)?;
    let mut s = if with_normals {
        Skinner::new(&m.mesh, m.weights)?
    } else {
        Skinner::positions_only(&m.mesh, m.weights)?
    };
    s.rebuild_full(points)?;
    Ok(s.digest())
}
