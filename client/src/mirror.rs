//! The client's meshes: every mirrored car's high-detail mesh, rebuilt
//! incrementally from its quantised damage with `crumple-shared`'s skinning.

use std::collections::BTreeMap;
use std::sync::Arc;

use glam::Vec3;

use crumple_shared::digest::Digest;
use crumple_shared::mesh::{default_car, RenderMesh};
use crumple_shared::quant::QDisp;
use crumple_shared::skin::{SkinError, SkinParams, SkinWeights, Skinner};
use crumple_shared::wire::ModelInfo;

pub use crumple_shared::world::DEFAULT_ASSET;

/// Why a car's mesh cannot be rebuilt.
#[derive(Debug, thiserror::Error)]
pub enum MirrorError {
    /// The server names a mesh asset this client does not have.
    #[error("unknown mesh asset {0:?}")]
    UnknownAsset(String),
    /// The local copy of the asset differs from the server's.
    #[error("mesh asset {0:?} differs from the server's (digest mismatch)")]
    AssetMismatch(String),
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

    /// Makes the mesh of `car` (of model `info`) at zero damage.
    pub fn add_car(&mut self, car: u32, info: &ModelInfo) -> Result<(), MirrorError> {
        let model = match self.models.get(&info.model) {
            Some(m) => m.clone(),
            None => {
                let m = Arc::new(model_mesh(info)?);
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

fn model_mesh(info: &ModelInfo) -> Result<ModelMesh, MirrorError> {
    let mesh = if info.asset == DEFAULT_ASSET {
        default_car()
    } else {
        return Err(MirrorError::UnknownAsset(info.asset.clone()));
    };
    if mesh.digest() != info.mesh_digest {
        return Err(MirrorError::AssetMismatch(info.asset.clone()));
    }
    let rest: Vec<Vec3> = info.rest.iter().map(|p| Vec3::from_array(*p)).collect();
    let params = SkinParams::new(info.skin_alpha, info.skin_k)?;
    let weights = SkinWeights::compute(&rest, &mesh.positions, &params)?;
    Ok(ModelMesh { mesh, weights })
}

/// Digest of the mesh that `info`'s model takes at `points`, rebuilt from
/// scratch (the reference that incremental mirrors are checked against).
pub fn reference_mesh_digest(
    info: &ModelInfo,
    points: &[QDisp],
    with_normals: bool,
) -> Result<Digest, MirrorError> {
    let m = model_mesh(info)?;
    let mut s = if with_normals {
        Skinner::new(&m.mesh, m.weights)?
    } else {
        Skinner::positions_only(&m.mesh, m.weights)?
    };
    s.rebuild_full(points)?;
    Ok(s.digest())
}
