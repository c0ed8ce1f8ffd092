//! Loading a mesh file: dispatch on the extension, size limit, axis
//! conversion and recentring.

use std::io::Read;
use std::path::Path;

use glam::Vec3;

use super::{load_gltf, load_obj, MeshError, MeshLimits, RenderMesh};

/// Which axis is "up" in the source data.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum UpAxis {
    /// Already in our frame: +Y up, +X forward (glTF's convention).
    #[default]
    Y,
    /// +Z up (Blender, many CAD and OBJ exports), +X forward. Converted by
    /// the proper rotation `(x, y, z) -> (x, z, -y)` (-90 degrees about X,
    /// what Blender's glTF exporter does), so winding and handedness are
    /// kept: source +Z becomes +Y, source +Y becomes -Z.
    Z,
}

/// How to load a mesh file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadOptions {
    /// Size limits.
    pub limits: MeshLimits,
    /// Up axis of the source data.
    pub up_axis: UpAxis,
    /// Translate so that the bounding-box centre is at the origin.
    pub recentre: bool,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            limits: MeshLimits::default(),
            up_axis: UpAxis::Y,
            recentre: true,
        }
    }
}

/// The path reported for in-memory data.
pub(super) const MEMORY_PATH: &str = "<memory>";

/// Refuses in-memory input larger than the file-size limit.
pub(super) fn check_memory_size(
    bytes: &[u8],
    opts: &LoadOptions,
) -> Result<&'static Path, MeshError> {
    let path = Path::new(MEMORY_PATH);
    if bytes.len() as u64 > opts.limits.max_file_bytes {
        return Err(MeshError::FileTooLarge {
            path: path.to_path_buf(),
            size: bytes.len() as u64,
            limit: opts.limits.max_file_bytes,
        });
    }
    Ok(path)
}

/// Loads a mesh file: `.obj` (Wavefront, every object merged, polygons
/// triangulated), `.gltf` or `.glb` (glTF 2.0: the default scene's node tree
/// with its transforms, every triangle primitive merged). The extension is
/// matched case-insensitively. Files larger than
/// [`MeshLimits::max_file_bytes`] are refused before reading.
pub fn load_mesh(path: &Path, opts: &LoadOptions) -> Result<RenderMesh, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let format = match ext.as_deref() {
        Some("obj") => Format::Obj,
        Some("gltf") | Some("glb") => Format::Gltf,
        _ => {
            return Err(MeshError::UnknownFormat {
                path: path.to_path_buf(),
            })
        }
    };
    let bytes = read_limited(path, opts.limits.max_file_bytes)?;
    let (positions, triangles) = match format {
        Format::Obj => load_obj::parse(&bytes, path)?,
        Format::Gltf => load_gltf::parse(&bytes, path, path.parent(), &opts.limits)?,
    };
    finish(positions, triangles, opts)
}

enum Format {
    Obj,
    Gltf,
}

/// Reads a whole file, refusing it (before reading) if it is larger than
/// `limit` bytes; also stops reading at `limit + 1` bytes in case the file
/// grows meanwhile.
pub(super) fn read_limited(path: &Path, limit: u64) -> Result<Vec<u8>, MeshError> {
    let io = |source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    let too_large = |size| MeshError::FileTooLarge {
        path: path.to_path_buf(),
        size,
        limit,
    };
    if size > limit {
        return Err(too_large(size));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(size).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Applies the axis conversion and recentring, then validates.
pub(super) fn finish(
    mut positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    opts: &LoadOptions,
) -> Result<RenderMesh, MeshError> {
    // Refuse early, before any per-vertex work.
    if positions.len() > opts.limits.max_vertices as usize {
        return Err(MeshError::TooManyVertices {
            count: positions.len(),
            limit: opts.limits.max_vertices,
        });
    }
    if opts.up_axis == UpAxis::Z {
        for p in &mut positions {
            *p = Vec3::new(p.x, p.z, -p.y);
        }
    }
    if opts.recentre && positions.iter().all(|p| p.is_finite()) {
        let (lo, hi) = positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let centre = (lo + hi) * 0.5;
        if centre.is_finite() {
            for p in &mut positions {
                *p -= centre;
            }
        }
    }
    RenderMesh::new(positions, triangles, &opts.limits)
}

/// Runs a third-party parser, turning a panic into
/// [`MeshError::ParserPanicked`] (defence in depth: tobj and gltf have
/// arithmetic that can overflow on hostile input).
pub(super) fn guard<T>(
    path: &Path,
    format: &'static str,
    f: impl FnOnce() -> Result<T, MeshError>,
) -> Result<T, MeshError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(MeshError::ParserPanicked {
            path: path.to_path_buf(),
            format,
        })
    })
}
