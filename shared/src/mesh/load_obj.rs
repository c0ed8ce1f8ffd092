//! Wavefront OBJ loading (tobj): every model/object merged into one mesh,
//! polygons triangulated (fan), one index per vertex. Materials, texture
//! coordinates and normals in the file are ignored (normals are recomputed).

use std::path::Path;

use glam::Vec3;

use super::load::{check_memory_size, finish, guard, LoadOptions};
use super::{MeshError, RenderMesh};

/// Parses OBJ text held in memory (no `mtllib` is read) and validates it
/// like [`super::load_mesh`] does, including [`super::MeshLimits::max_file_bytes`]
/// against `bytes.len()`. Errors name the path `<memory>`.
pub fn load_obj_bytes(bytes: &[u8], opts: &LoadOptions) -> Result<RenderMesh, MeshError> {
    let path = check_memory_size(bytes, opts)?;
    let (positions, triangles) = parse(bytes, path)?;
    finish(positions, triangles, opts)
}

/// Parses OBJ data into merged positions and triangles (not yet validated).
pub(super) fn parse(bytes: &[u8], path: &Path) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), MeshError> {
    guard(path, "OBJ", || parse_unguarded(bytes, path))
}

fn parse_unguarded(bytes: &[u8], path: &Path) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), MeshError> {
    // tobj has more fields behind its `merging`/`reordering` features, which
    // feature unification may switch on: keep the struct update.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let mut reader = bytes;
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| {
        // Materials are not needed; never touch the file system for them.
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|source| MeshError::Obj {
        path: path.to_path_buf(),
        source,
    })?;
    let vertex_total: usize = models.iter().map(|m| m.mesh.positions.len() / 3).sum();
    let triangle_total: usize = models.iter().map(|m| m.mesh.indices.len() / 3).sum();
    if u32::try_from(vertex_total).is_err() {
        return Err(MeshError::TooManyVertices {
            count: vertex_total,
            limit: u32::MAX,
        });
    }
    let mut positions = Vec::with_capacity(vertex_total);
    let mut triangles = Vec::with_capacity(triangle_total);
    for model in &models {
        // Fits: the total was checked above.
        let base = positions.len() as u32;
        positions.extend(
            model
                .mesh
                .positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        // An index past this model's vertices is shifted past `base` too; it
        // stays out of range for the merged mesh only if it is past the
        // total, so refuse it here, naming the merged triangle.
        let count = (model.mesh.positions.len() / 3) as u32;
        for t in model.mesh.indices.chunks_exact(3) {
            if let Some(&index) = t.iter().find(|&&i| i >= count) {
                return Err(MeshError::IndexOutOfRange {
                    triangle: triangles.len(),
                    index,
                    vertex_count: count as usize,
                });
            }
            triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    Ok((positions, triangles))
}
