//! The client's meshes: every mirrored car's high-detail mesh, rebuilt
//! incrementally from its quantised damage with `crumple-shared`'s skinning.
//!
//! A model's render mesh comes from, in order: the built-in default car
//! ([`DEFAULT_ASSET`]); the local assets folder (`--assets DIR`, searched
//! by [`crumple_shared::asset::find_in_dir`] and loaded with the shared
//! loader); the mesh the server sent ([`MeshData`]). Whatever the source,
//! its digest must equal the server's [`ModelInfo::mesh_digest`].

use std::collections::BTreeMap;
use std::ops::Range;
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
    /// Each car's model mesh (its triangles), by car.
    car_models: BTreeMap<u32, Arc<ModelMesh>>,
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
        self.car_models.insert(car, model);
        Ok(())
    }

    /// [`Self::update`], returning the render-mesh vertices whose position
    /// (or, with normals, normal) may have changed, as ascending, disjoint,
    /// non-adjacent ranges: every vertex a changed control point influences,
    /// and with normals also the other corners of their triangles. Empty if
    /// nothing changed or the car has no mesh.
    pub fn update_changed(
        &mut self,
        car: u32,
        points: &[QDisp],
    ) -> Result<Vec<Range<u32>>, MirrorError> {
        let (Some(s), Some(model)) = (self.cars.get(&car), self.car_models.get(&car)) else {
            return Ok(Vec::new());
        };
        let n = s.positions().len();
        let mut moved = vec![false; n];
        let mut any = false;
        for (i, (new, old)) in points.iter().zip(s.displacements()).enumerate() {
            if new != old {
                for &v in s.weights().influenced_by(i).0 {
                    if let Some(m) = moved.get_mut(v as usize) {
                        *m = true;
                        any = true;
                    }
                }
            }
        }
        if !any {
            self.update(car, points)?;
            return Ok(Vec::new());
        }
        let changed = if self.with_normals {
            let mut ring = moved.clone();
            for t in &model.mesh.triangles {
                if t.iter()
                    .any(|&v| moved.get(v as usize).copied().unwrap_or(false))
                {
                    for &v in t {
                        if let Some(r) = ring.get_mut(v as usize) {
                            *r = true;
                        }
                    }
                }
            }
            ring
        } else {
            moved
        };
        self.update(car, points)?;
        Ok(ranges_of(&changed))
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

    /// `car`'s deformed unit vertex normals (empty unless the mirror keeps
    /// normals, see [`Self::new`]).
    pub fn normals(&self, car: u32) -> Option<&[Vec3]> {
        self.cars.get(&car).map(Skinner::normals)
    }

    /// `car`'s triangles (vertex indices; its model's, never deformed).
    pub fn triangles(&self, car: u32) -> Option<&[[u32; 3]]> {
        self.car_models
            .get(&car)
            .map(|m| m.mesh.triangles.as_slice())
    }

    /// `car`'s undamaged render mesh (its model's).
    pub fn rest_mesh(&self, car: u32) -> Option<&RenderMesh> {
        self.car_models.get(&car).map(|m| &m.mesh)
    }

    /// Whether the mirror keeps normals.
    pub fn keeps_normals(&self) -> bool {
        self.with_normals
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

/// The runs of `true` in `flags` as index ranges.
fn ranges_of(flags: &[bool]) -> Vec<Range<u32>> {
    let mut out: Vec<Range<u32>> = Vec::new();
    for (i, &f) in flags.iter().enumerate() {
        if !f {
            continue;
        }
        let i = i as u32;
        match out.last_mut() {
            Some(r) if r.end == i => r.end = i + 1,
            _ => out.push(i..i + 1),
        }
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    fn info(points: u32) -> ModelInfo {
        let mesh = default_car();
        let model = crumple_shared::world::CarModel::new(&mesh, points, 1270.0)
            .unwrap_or_else(|e| panic!("{e}"));
        ModelInfo {
            model: 0,
            asset: DEFAULT_ASSET.to_owned(),
            mesh_digest: mesh.digest(),
            rest: model.control.rest.iter().map(|p| p.to_array()).collect(),
            skin_alpha: 4.0,
            skin_k: 8,
        }
    }

    #[test]
    fn runs_become_ranges() {
        assert_eq!(ranges_of(&[]), Vec::<Range<u32>>::new());
        assert_eq!(
            ranges_of(&[true, true, false, true, false, false, true]),
            vec![0..2, 3..4, 6..7]
        );
    }

    #[test]
    fn changed_ranges_hold_every_vertex_that_moved_and_only_those() {
        for normals in [false, true] {
            let info = info(24);
            let mut m = MeshMirror::new(normals);
            m.add_car(5, &info).unwrap_or_else(|e| panic!("{e}"));
            let before_p = m.positions(5).unwrap_or_default().to_vec();
            let before_n = m.normals(5).unwrap_or_default().to_vec();
            let mut points = vec![QDisp::ZERO; info.rest.len()];
            points[3] = QDisp([40, -20, 10]);
            let ranges = m
                .update_changed(5, &points)
                .unwrap_or_else(|e| panic!("{e}"));
            let inside = |v: usize| ranges.iter().any(|r| r.contains(&(v as u32)));
            let after_p = m.positions(5).unwrap_or_default();
            let after_n = m.normals(5).unwrap_or_default();
            let mut moved = 0;
            for v in 0..after_p.len() {
                let changed = after_p[v] != before_p[v] || (normals && after_n[v] != before_n[v]);
                if changed {
                    moved += 1;
                    assert!(inside(v), "vertex {v} changed outside the ranges");
                }
            }
            let covered: u32 = ranges.iter().map(|r| r.end - r.start).sum();
            assert!(moved > 100, "a dent of 4 cm moves many vertices: {moved}");
            // The ranges are what the influences say: not the whole mesh.
            assert!(
                (covered as usize) < after_p.len() / 2,
                "{covered} of {}",
                after_p.len()
            );
            assert!(covered as usize >= moved);
            // Nothing new: nothing changed.
            assert!(m
                .update_changed(5, &points)
                .unwrap_or_else(|e| panic!("{e}"))
                .is_empty());
        }
    }
}
