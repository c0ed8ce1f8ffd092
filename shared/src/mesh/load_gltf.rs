//! glTF 2.0 loading (`.gltf` with embedded or external buffers, `.glb`):
//! the default scene (else the first) is traversed from its root nodes,
//! node transforms are composed down the tree, and every triangle-mode
//! primitive's positions and indices are merged into one mesh (primitives
//! without indices use their vertices in order). Other primitive modes
//! (points, lines, strips, fans) are skipped. Under a mirroring transform
//! (negative determinant) triangle winding is reversed so that it stays
//! counter-clockwise seen from outside.
//!
//! Every accessor is bounds-checked here before gltf's readers touch it, and
//! the node tree's size and depth are bounded, so hostile files give errors.
//! Transforms are applied with scalar `f32` arithmetic in a fixed order so
//! that every build produces the same bits.

use std::path::Path;

use glam::Vec3;
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

use super::load::{check_memory_size, finish, guard, LoadOptions, Parsed};
use super::{MeshError, MeshLimits, MeshPart, RenderMesh};

/// Deepest node nesting accepted.
const MAX_NODE_DEPTH: usize = 256;

/// A column-major 4x4 matrix (`m[column][row]`), as glTF stores it.
type Mat = [[f32; 4]; 4];

const IDENTITY: Mat = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// Parses a `.glb` file or a `.gltf` JSON document held in memory (its
/// buffers must be embedded: a GLB binary chunk or `data:` URIs) and
/// validates it like [`super::load_mesh`] does, including
/// [`super::MeshLimits::max_file_bytes`] against `bytes.len()`. Errors name
/// the path `<memory>`.
pub fn load_gltf_bytes(bytes: &[u8], opts: &LoadOptions) -> Result<RenderMesh, MeshError> {
    let path = check_memory_size(bytes, opts)?;
    let parsed = parse(bytes, path, None, &opts.limits)?;
    finish(parsed.positions, parsed.triangles, opts)
}

/// Parses glTF data into merged positions and triangles (not yet
/// validated) and the part of each vertex (one part per primitive, named by
/// its node, mesh and material names). `base` is the directory for external
/// buffers (`None`: only embedded buffers are allowed).
pub(super) fn parse(
    bytes: &[u8],
    path: &Path,
    base: Option<&Path>,
    limits: &MeshLimits,
) -> Result<Parsed, MeshError> {
    guard(path, "glTF", || parse_unguarded(bytes, path, base, limits))
}

fn parse_unguarded(
    bytes: &[u8],
    path: &Path,
    base: Option<&Path>,
    limits: &MeshLimits,
) -> Result<Parsed, MeshError> {
    let gltf_err = |source| MeshError::Gltf {
        path: path.to_path_buf(),
        source,
    };
    let unsupported = |reason: String| MeshError::GltfUnsupported {
        path: path.to_path_buf(),
        reason,
    };
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(bytes).map_err(gltf_err)?;

    check_buffer_sizes(&document, path, base, bytes.len() as u64, limits)?;
    let buffers = gltf::import_buffers(&document, base, blob).map_err(gltf_err)?;

    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| unsupported("the document has no scene".into()))?;

    let mut out = Collected::default();
    let node_count = document.nodes().len();
    let mut visits = 0usize;
    let mut stack: Vec<(gltf::Node<'_>, Mat, usize)> =
        scene.nodes().map(|n| (n, IDENTITY, 0)).collect();
    // Pop in document order.
    stack.reverse();
    while let Some((node, parent, depth)) = stack.pop() {
        visits += 1;
        if visits > node_count {
            return Err(unsupported(
                "the node hierarchy is not a tree (a node is reached twice)".into(),
            ));
        }
        if depth > MAX_NODE_DEPTH {
            return Err(unsupported(format!(
                "nodes nested deeper than {MAX_NODE_DEPTH}"
            )));
        }
        let world = mul(&parent, &node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                if primitive.mode() == Mode::Triangles {
                    out.add_primitive(&primitive, &world, &buffers, limits)
                        .map_err(unsupported)?;
                    let names = [node.name(), mesh.name(), primitive.material().name()]
                        .into_iter()
                        .flatten()
                        .map(str::to_owned)
                        .collect();
                    out.parsed.add_part(MeshPart { names });
                }
            }
        }
        // Reverse so that children are visited in document order.
        let children: Vec<_> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world, depth + 1));
        }
    }
    Ok(out.parsed)
}

/// Refuses declared or external buffers that would take the total over the
/// file-size limit, before they are read.
fn check_buffer_sizes(
    document: &gltf::Document,
    path: &Path,
    base: Option<&Path>,
    file_bytes: u64,
    limits: &MeshLimits,
) -> Result<(), MeshError> {
    let mut total = file_bytes;
    for buffer in document.buffers() {
        let mut size = buffer.length() as u64;
        if let (gltf::buffer::Source::Uri(uri), Some(base)) = (buffer.source(), base) {
            if !uri.starts_with("data:") {
                // The real size of the external file, when it can be found
                // (an undecodable URI is left to gltf to report).
                if let Ok(meta) = std::fs::metadata(base.join(uri)) {
                    size = size.max(meta.len());
                }
            }
        }
        total = total.saturating_add(size);
        if total > limits.max_file_bytes {
            return Err(MeshError::FileTooLarge {
                path: path.to_path_buf(),
                size: total,
                limit: limits.max_file_bytes,
            });
        }
    }
    Ok(())
}

#[derive(Default)]
struct Collected {
    parsed: Parsed,
}

impl Collected {
    fn add_primitive(
        &mut self,
        primitive: &gltf::Primitive<'_>,
        world: &Mat,
        buffers: &[gltf::buffer::Data],
        limits: &MeshLimits,
    ) -> Result<(), String> {
        let Some(pos_acc) = primitive.get(&gltf::Semantic::Positions) else {
            return Err("a triangle primitive has no POSITION attribute".into());
        };
        check_accessor(&pos_acc, &[DataType::F32], Dimensions::Vec3, buffers)?;
        let count = pos_acc.count();
        let total = self.parsed.positions.len().saturating_add(count);
        if total > limits.max_vertices as usize {
            return Err(format!(
                "more than the limit of {} vertices",
                limits.max_vertices
            ));
        }
        let base = u32::try_from(self.parsed.positions.len())
            .map_err(|_| "too many vertices for 32-bit indices".to_string())?;
        let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));
        let positions = reader
            .read_positions()
            .ok_or_else(|| "POSITION data cannot be read".to_string())?;
        self.parsed
            .positions
            .extend(positions.map(|p| transform_point(world, p)));
        if self.parsed.positions.len() != total {
            return Err("POSITION accessor holds fewer items than its count".into());
        }

        let flip = determinant3(world) < 0.0;
        let vertex_count = count as u32; // fits: total fits in max_vertices (u32)
        let push = |t: [u32; 3], this: &mut Self| -> Result<(), String> {
            if let Some(&i) = t.iter().find(|&&i| i >= vertex_count) {
                return Err(format!(
                    "index {i} out of range for a primitive with {vertex_count} vertices"
                ));
            }
            let [a, b, c] = t.map(|i| base + i);
            this.parsed
                .triangles
                .push(if flip { [a, c, b] } else { [a, b, c] });
            Ok(())
        };
        match primitive.indices() {
            Some(idx_acc) => {
                check_accessor(
                    &idx_acc,
                    &[DataType::U8, DataType::U16, DataType::U32],
                    Dimensions::Scalar,
                    buffers,
                )?;
                let indices: Vec<u32> = reader
                    .read_indices()
                    .ok_or_else(|| "index data cannot be read".to_string())?
                    .into_u32()
                    .collect();
                for t in indices.chunks_exact(3) {
                    push([t[0], t[1], t[2]], self)?;
                }
            }
            None => {
                for i in (0..vertex_count / 3).map(|t| t * 3) {
                    push([i, i + 1, i + 2], self)?;
                }
            }
        }
        Ok(())
    }
}

/// Checks that an accessor has an allowed type and lies inside its buffer
/// view and buffer, so that gltf's readers cannot index out of bounds or
/// overflow.
fn check_accessor(
    acc: &gltf::Accessor<'_>,
    types: &[DataType],
    dims: Dimensions,
    buffers: &[gltf::buffer::Data],
) -> Result<(), String> {
    let name = || format!("accessor {}", acc.index());
    if acc.sparse().is_some() {
        return Err(format!("{}: sparse accessors are not supported", name()));
    }
    if !types.contains(&acc.data_type()) || acc.dimensions() != dims {
        return Err(format!(
            "{}: component type {:?} / {:?} not allowed here",
            name(),
            acc.data_type(),
            acc.dimensions()
        ));
    }
    if acc.count() == 0 {
        return Err(format!("{}: count is 0", name()));
    }
    let Some(view) = acc.view() else {
        return Err(format!("{}: has no buffer view", name()));
    };
    let buffer_len = buffers.get(view.buffer().index()).map_or(0, |d| d.0.len());
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|end| end > buffer_len) {
        return Err(format!("{}: buffer view runs past its buffer", name()));
    }
    let elem = acc.size();
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(format!("{}: stride {stride} < element size {elem}", name()));
    }
    let end = stride
        .checked_mul(acc.count() - 1)
        .and_then(|x| x.checked_add(elem))
        .and_then(|x| x.checked_add(acc.offset()));
    if end.is_none_or(|end| end > view.length()) {
        return Err(format!("{}: runs past its buffer view", name()));
    }
    Ok(())
}

/// `a * b` for column-major matrices, scalar `f32`, fixed order.
fn mul(a: &Mat, b: &Mat) -> Mat {
    let mut m = [[0.0f32; 4]; 4];
    for (c, col) in m.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = a[0][r] * b[c][0] + a[1][r] * b[c][1] + a[2][r] * b[c][2] + a[3][r] * b[c][3];
        }
    }
    m
}

/// The affine transform of point `p` (the projective row is ignored, as
/// glTF node matrices must be affine).
fn transform_point(m: &Mat, p: [f32; 3]) -> Vec3 {
    let row = |r: usize| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r];
    Vec3::new(row(0), row(1), row(2))
}

/// Determinant of the upper-left 3x3 block.
fn determinant3(m: &Mat) -> f32 {
    let (a, b, c) = (m[0], m[1], m[2]);
    a[0] * (b[1] * c[2] - b[2] * c[1]) - b[0] * (a[1] * c[2] - a[2] * c[1])
        + c[0] * (a[1] * b[2] - a[2] * b[1])
}
