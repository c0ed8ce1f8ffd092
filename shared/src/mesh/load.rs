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
    let parsed = parse_file(path, &opts.limits)?;
    finish(parsed.positions, parsed.triangles, opts)
}

/// Reads a mesh file like [`load_mesh`] but returns the source data as it
/// is (source axes and units, not recentred, not yet validated) with the
/// part each vertex comes from, for callers that convert the frame
/// themselves ([`crate::asset`]) and then validate with [`RenderMesh::new`].
pub fn load_mesh_raw(path: &Path, limits: &MeshLimits) -> Result<RawMesh, MeshError> {
    let parsed = parse_file(path, limits)?;
    if parsed.positions.len() > limits.max_vertices as usize {
        return Err(MeshError::TooManyVertices {
            count: parsed.positions.len(),
            limit: limits.max_vertices,
        });
    }
    Ok(RawMesh {
        positions: parsed.positions,
        triangles: parsed.triangles,
        parts: MeshParts {
            parts: parsed.parts,
            vertex_part: parsed.vertex_part,
        },
    })
}

fn parse_file(path: &Path, limits: &MeshLimits) -> Result<Parsed, MeshError> {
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
    let bytes = read_limited(path, limits.max_file_bytes)?;
    match format {
        Format::Obj => load_obj::parse(&bytes, path),
        Format::Gltf => load_gltf::parse(&bytes, path, path.parent(), limits),
    }
}

/// Mesh data as read from a file, before frame conversion and validation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawMesh {
    /// Vertex positions in the source frame and units.
    pub positions: Vec<Vec3>,
    /// Triangles (indices not yet checked against `positions`).
    pub triangles: Vec<[u32; 3]>,
    /// Which part each vertex belongs to.
    pub parts: MeshParts,
}

/// One part of a source mesh: an OBJ object/group with one material, or a
/// glTF primitive.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MeshPart {
    /// Its names: for OBJ the `o`/`g` name and the `usemtl` material name;
    /// for glTF the node, mesh and material names (those that are set).
    pub names: Vec<String>,
}

/// The parts of a mesh and the part of each vertex.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MeshParts {
    /// The parts, in file order.
    pub parts: Vec<MeshPart>,
    /// Index into `parts` of each vertex.
    pub vertex_part: Vec<u32>,
}

impl MeshParts {
    /// Whether vertex `v` belongs to a part with the name `name`.
    pub fn vertex_has_name(&self, v: usize, name: &str) -> bool {
        self.vertex_part
            .get(v)
            .and_then(|&p| self.parts.get(p as usize))
            .is_some_and(|p| p.names.iter().any(|n| n == name))
    }

    /// Whether any part has the name `name`.
    pub fn has_name(&self, name: &str) -> bool {
        self.parts.iter().any(|p| p.names.iter().any(|n| n == name))
    }

    /// Every distinct part name, sorted.
    pub fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .parts
            .iter()
            .flat_map(|p| p.names.iter().cloned())
            .collect();
        v.sort();
        v.dedup();
        v
    }
}

/// What a format parser returns: merged positions and triangles and the
/// part of each vertex.
#[derive(Debug, Default)]
pub(super) struct Parsed {
    pub(super) positions: Vec<Vec3>,
    pub(super) triangles: Vec<[u32; 3]>,
    pub(super) parts: Vec<MeshPart>,
    pub(super) vertex_part: Vec<u32>,
}

impl Parsed {
    /// Records that the vertices added since the last part belong to `part`.
    pub(super) fn add_part(&mut self, part: MeshPart) {
        let index = self.parts.len() as u32;
        self.parts.push(part);
        self.vertex_part.resize(self.positions.len(), index);
    }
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
    if opts.recentre {
        super::recentre(&mut positions);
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
