//! Wavefront OBJ loading (tobj): every model/object merged into one mesh,
//! polygons triangulated (fan), one index per vertex. Materials, texture
//! coordinates and normals in the file are ignored (normals are recomputed).

use std::path::Path;

use glam::Vec3;

use super::load::{check_memory_size, finish, guard, LoadOptions, Parsed};
use super::{MeshError, MeshPart, RenderMesh};

/// Parses OBJ text held in memory (no `mtllib` is read) and validates it
/// like [`super::load_mesh`] does, including [`super::MeshLimits::max_file_bytes`]
/// against `bytes.len()`. Errors name the path `<memory>`.
pub fn load_obj_bytes(bytes: &[u8], opts: &LoadOptions) -> Result<RenderMesh, MeshError> {
    let path = check_memory_size(bytes, opts)?;
    let parsed = parse(bytes, path)?;
    finish(parsed.positions, parsed.triangles, opts)
}

/// Parses OBJ data into merged positions and triangles (not yet validated)
/// and the part of each vertex (one part per object/group and material,
/// named by the `o`/`g` name and the `usemtl` name).
pub(super) fn parse(bytes: &[u8], path: &Path) -> Result<Parsed, MeshError> {
    guard(path, "OBJ", || parse_unguarded(bytes, path))
}

/// The `usemtl` names of an OBJ file, in first-use order, as tobj
/// materials (only the names matter: the `.mtl` files are never read).
fn used_materials(
    bytes: &[u8],
) -> (
    Vec<tobj::Material>,
    std::collections::HashMap<String, usize>,
) {
    let mut materials: Vec<tobj::Material> = Vec::new();
    let mut map = std::collections::HashMap::new();
    for line in bytes.split(|&b| b == b'\n') {
        let Some(rest) = line.strip_prefix(b"usemtl") else {
            continue;
        };
        let name = String::from_utf8_lossy(rest).trim().to_owned();
        if !rest.first().is_some_and(u8::is_ascii_whitespace) || name.is_empty() {
            continue;
        }
        if !map.contains_key(&name) {
            map.insert(name.clone(), materials.len());
            materials.push(tobj::Material {
                name,
                ..Default::default()
            });
        }
    }
    (materials, map)
}

fn parse_unguarded(bytes: &[u8], path: &Path) -> Result<Parsed, MeshError> {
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
    // Only material *names* are needed (for material zones); never touch
    // the file system for them. tobj resolves `usemtl` names only through a
    // loaded library, so one synthetic `mtllib` line first gives it every
    // name the file uses (a real `mtllib` line merges the same names again).
    let (materials, map) = used_materials(bytes);
    let mut reader = std::io::Read::chain(&b"mtllib <names>\n"[..], bytes);
    let (models, loaded) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Ok((materials.clone(), map.clone().into_iter().collect()))
    })
    .map_err(|source| MeshError::Obj {
        path: path.to_path_buf(),
        source,
    })?;
    let loaded = loaded.unwrap_or_default();
    let vertex_total: usize = models.iter().map(|m| m.mesh.positions.len() / 3).sum();
    let triangle_total: usize = models.iter().map(|m| m.mesh.indices.len() / 3).sum();
    if u32::try_from(vertex_total).is_err() {
        return Err(MeshError::TooManyVertices {
            count: vertex_total,
            limit: u32::MAX,
        });
    }
    let mut parsed = Parsed {
        positions: Vec::with_capacity(vertex_total),
        triangles: Vec::with_capacity(triangle_total),
        ..Parsed::default()
    };
    for model in &models {
        // Fits: the total was checked above.
        let base = parsed.positions.len() as u32;
        parsed.positions.extend(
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
                    triangle: parsed.triangles.len(),
                    index,
                    vertex_count: count as usize,
                });
            }
            parsed
                .triangles
                .push([base + t[0], base + t[1], base + t[2]]);
        }
        let mut names = vec![model.name.clone()];
        if let Some(m) = model.mesh.material_id.and_then(|i| loaded.get(i)) {
            names.push(m.name.clone());
        }
        parsed.add_part(MeshPart { names });
    }
    Ok(parsed)
}
