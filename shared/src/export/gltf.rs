//! The GLB writer: a deformed render mesh (and optionally its control
//! points) as one glTF 2.0 binary file, written by hand (a JSON chunk from
//! `serde_json` and one BIN chunk).
//!
//! Layout of what [`write_glb`] writes:
//!
//! - a 12-byte header (`glTF`, version 2, total length), a JSON chunk padded
//!   with spaces and a BIN chunk padded with zeros, each to a multiple of 4
//!   bytes;
//! - one buffer (the BIN chunk) with one buffer view per attribute, every
//!   view 4-byte aligned (all data are `f32` or `u32`);
//! - mesh 0, node 0 (`opts.name`): one triangle primitive with `POSITION`
//!   (with its `min`/`max`, which glTF requires), `NORMAL`, `COLOR_0` (the
//!   heat map, [`super::heat`], `FLOAT` `VEC3`) and `u32` indices, and one
//!   material (white, not metallic, so the vertex colours show);
//! - with control points, mesh 1, node 1 (`control points`): one `POINTS`
//!   primitive with `POSITION` and `COLOR_0` (each point's displacement on
//!   the same scale as the mesh);
//! - one scene holding the nodes; `extras` on node 0 say the scale's top and
//!   the largest displacement (`heat_top_m`, `largest_displacement_m`).
//!
//! Frames: ours is +X forward, +Y up, +Z right; glTF's is +Y up with the
//! front facing +Z (and so +X left). Positions and normals are written as
//! `(-z, y, x)`, a rotation (exact: a permutation and a sign), so a glTF
//! viewer shows the car upright facing +Z, and
//! [`crate::asset::load_car`] guesses the right axes for the file.

use glam::Vec3;
use serde_json::{json, Value};

use super::heat::{displacements, heat_colors, HeatRange};
use super::ExportError;
use crate::mesh::RenderMesh;
use crate::quant::QDisp;
use crate::skin::Skinner;

/// `ARRAY_BUFFER`: a buffer view of vertex attributes.
const ARRAY_BUFFER: u32 = 34962;
/// `ELEMENT_ARRAY_BUFFER`: a buffer view of indices.
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
/// Component type `FLOAT`.
const FLOAT: u32 = 5126;
/// Component type `UNSIGNED_INT`.
const UNSIGNED_INT: u32 = 5125;
/// Primitive mode `POINTS`.
const MODE_POINTS: u32 = 0;
/// Primitive mode `TRIANGLES`.
const MODE_TRIANGLES: u32 = 4;
/// GLB magic, `glTF` little-endian.
const GLB_MAGIC: u32 = 0x4654_6C67;
/// Chunk type `JSON`.
const CHUNK_JSON: u32 = 0x4E4F_534A;
/// Chunk type `BIN\0`.
const CHUNK_BIN: u32 = 0x004E_4942;

/// A render mesh in a deformed state: its rest positions and triangles and
/// the deformed positions and normals (all in the car frame).
#[derive(Clone, Copy, Debug)]
pub struct DeformedMesh<'a> {
    /// Rest positions (the heat map's zero).
    pub rest: &'a [Vec3],
    /// Deformed positions, one per rest position.
    pub positions: &'a [Vec3],
    /// Unit normals of the deformed mesh, one per position.
    pub normals: &'a [Vec3],
    /// Triangles (counter-clockwise seen from outside).
    pub triangles: &'a [[u32; 3]],
}

impl<'a> DeformedMesh<'a> {
    /// The mesh at rest (every vertex blue).
    pub fn at_rest(mesh: &'a RenderMesh) -> Self {
        Self {
            rest: &mesh.positions,
            positions: &mesh.positions,
            normals: &mesh.normals,
            triangles: &mesh.triangles,
        }
    }

    /// The mesh as `skinner` last built it (`skinner` must have been made
    /// for `mesh` with normals, [`Skinner::new`]).
    ///
    /// # Errors
    /// [`ExportError::LengthMismatch`] if the skinner holds another mesh or
    /// no normals.
    pub fn skinned(mesh: &'a RenderMesh, skinner: &'a Skinner) -> Result<Self, ExportError> {
        let s = Self {
            rest: &mesh.positions,
            positions: skinner.positions(),
            normals: skinner.normals(),
            triangles: &mesh.triangles,
        };
        s.check()?;
        Ok(s)
    }

    fn check(&self) -> Result<(), ExportError> {
        let n = self.rest.len();
        for (what, found) in [
            ("deformed positions", self.positions.len()),
            ("normals", self.normals.len()),
        ] {
            if found != n {
                return Err(ExportError::LengthMismatch {
                    what,
                    expected: n,
                    found,
                });
            }
        }
        if self.triangles.is_empty() {
            return Err(ExportError::NoTriangles);
        }
        check_finite("rest positions", self.rest)?;
        check_finite("deformed positions", self.positions)?;
        check_finite("normals", self.normals)?;
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&v| v as usize >= n) {
                return Err(ExportError::IndexOutOfRange {
                    triangle: t,
                    index,
                    vertex_count: n,
                });
            }
        }
        Ok(())
    }
}

/// A car's control points: rest and current positions (car frame).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ControlPoints {
    /// Rest positions.
    pub rest: Vec<Vec3>,
    /// Current positions, one per rest position.
    pub positions: Vec<Vec3>,
}

impl ControlPoints {
    /// The points at `rest + damage` (the quantised displacements, exact in
    /// metres).
    ///
    /// # Errors
    /// [`ExportError::LengthMismatch`] if the lengths differ.
    pub fn from_damage(rest: &[Vec3], damage: &[QDisp]) -> Result<Self, ExportError> {
        if rest.len() != damage.len() {
            return Err(ExportError::LengthMismatch {
                what: "control-point displacements",
                expected: rest.len(),
                found: damage.len(),
            });
        }
        Ok(Self {
            rest: rest.to_vec(),
            positions: rest
                .iter()
                .zip(damage)
                .map(|(r, d)| *r + d.to_metres())
                .collect(),
        })
    }
}

/// What to write.
#[derive(Clone, Debug, PartialEq)]
pub struct GlbOptions {
    /// Name of the car's node and mesh.
    pub name: String,
    /// The heat map's range.
    pub heat: HeatRange,
}

impl Default for GlbOptions {
    fn default() -> Self {
        Self {
            name: "car".into(),
            heat: HeatRange::Largest,
        }
    }
}

/// A written GLB file and what it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Glb {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Render vertices written.
    pub vertices: u32,
    /// Triangles written.
    pub triangles: u32,
    /// Control points written (0: none).
    pub control_points: u32,
    /// The largest vertex displacement, m.
    pub largest_displacement_m: f32,
    /// The heat scale's top (red), m; 0 for a mesh at rest with
    /// [`HeatRange::Largest`].
    pub heat_top_m: f32,
}

/// Writes `mesh` (and `points`, if given and not empty) as a GLB file; see
/// the module docs for what it holds.
///
/// # Errors
/// Mismatched lengths, no triangles, an index out of range, a non-finite
/// coordinate, a bad fixed heat range, or more than 4 GiB of data.
pub fn write_glb(
    mesh: &DeformedMesh<'_>,
    points: Option<&ControlPoints>,
    opts: &GlbOptions,
) -> Result<Glb, ExportError> {
    mesh.check()?;
    let points = points.filter(|p| !p.rest.is_empty());
    let disp = displacements(mesh.rest, mesh.positions)?;
    let largest = disp.iter().copied().fold(0.0f32, f32::max);
    let top = opts.heat.top_m(largest)?;
    let colours = heat_colors(&disp, top);

    let mut bin = Bin::default();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let pos = bin.vec3s(&mesh.positions.iter().map(to_gltf).collect::<Vec<_>>());
    let attr_pos = bin.accessor_vec3(&mut views, &mut accessors, pos, true);
    let nor = bin.vec3s(&mesh.normals.iter().map(to_gltf).collect::<Vec<_>>());
    let attr_nor = bin.accessor_vec3(&mut views, &mut accessors, nor, false);
    let col = bin.vec3s(&colours);
    let attr_col = bin.accessor_vec3(&mut views, &mut accessors, col, false);
    let attr_idx = bin.indices(&mut views, &mut accessors, mesh.triangles);

    let mut meshes = vec![json!({
        "name": opts.name,
        "primitives": [{
            "attributes": { "POSITION": attr_pos, "NORMAL": attr_nor, "COLOR_0": attr_col },
            "indices": attr_idx,
            "material": 0,
            "mode": MODE_TRIANGLES,
        }],
    })];
    let mut nodes = vec![json!({
        "name": opts.name,
        "mesh": 0,
        "extras": {
            "heat_scale": "blue-green-yellow-red, crumple_shared::export::heat_color",
            "heat_top_m": f64::from(top),
            "largest_displacement_m": f64::from(largest),
        },
    })];
    let mut control_points = 0;
    if let Some(p) = points {
        if p.positions.len() != p.rest.len() {
            return Err(ExportError::LengthMismatch {
                what: "control points",
                expected: p.rest.len(),
                found: p.positions.len(),
            });
        }
        check_finite("control points", &p.rest)?;
        check_finite("control points", &p.positions)?;
        let d = displacements(&p.rest, &p.positions)?;
        let pos = bin.vec3s(&p.positions.iter().map(to_gltf).collect::<Vec<_>>());
        let attr_pos = bin.accessor_vec3(&mut views, &mut accessors, pos, true);
        let col = bin.vec3s(&heat_colors(&d, top));
        let attr_col = bin.accessor_vec3(&mut views, &mut accessors, col, false);
        meshes.push(json!({
            "name": "control points",
            "primitives": [{
                "attributes": { "POSITION": attr_pos, "COLOR_0": attr_col },
                "mode": MODE_POINTS,
            }],
        }));
        nodes.push(json!({ "name": "control points", "mesh": 1 }));
        control_points = p.rest.len() as u32;
    }
    let scene_nodes: Vec<usize> = (0..nodes.len()).collect();
    let bin_len = bin.bytes.len();
    let doc = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("crumple-shared ", env!("CARGO_PKG_VERSION")),
        },
        "scene": 0,
        "scenes": [{ "nodes": scene_nodes }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [{
            "name": "heat map",
            "pbrMetallicRoughness": {
                "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.7,
            },
            "doubleSided": true,
        }],
        "buffers": [{ "byteLength": bin_len }],
        "bufferViews": views,
        "accessors": accessors,
    });
    let json = serde_json::to_vec(&doc)?;
    let bytes = glb(json, bin.bytes)?;
    Ok(Glb {
        bytes,
        vertices: mesh.positions.len() as u32,
        triangles: mesh.triangles.len() as u32,
        control_points,
        largest_displacement_m: largest,
        heat_top_m: top,
    })
}

/// Our frame (+X forward, +Y up, +Z right) to glTF's (+Y up, +Z front).
fn to_gltf(v: &Vec3) -> [f32; 3] {
    [-v.z, v.y, v.x]
}

fn check_finite(what: &'static str, v: &[Vec3]) -> Result<(), ExportError> {
    match v.iter().position(|p| !p.is_finite()) {
        Some(index) => Err(ExportError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// Assembles header, JSON chunk (space-padded) and BIN chunk (zero-padded).
fn glb(mut json: Vec<u8>, mut bin: Vec<u8>) -> Result<Vec<u8>, ExportError> {
    pad_to_4(&mut json, b' ');
    pad_to_4(&mut bin, 0);
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let total32 = u32::try_from(total).map_err(|_| ExportError::TooLarge { bytes: total })?;
    let mut out = Vec::with_capacity(total);
    for word in [GLB_MAGIC, 2, total32, json.len() as u32, CHUNK_JSON] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&json);
    for word in [bin.len() as u32, CHUNK_BIN] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&bin);
    Ok(out)
}

fn pad_to_4(v: &mut Vec<u8>, with: u8) {
    while v.len() % 4 != 0 {
        v.push(with);
    }
}

/// The BIN chunk being filled.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
}

/// A run of `VEC3` floats just appended: where, how many, bounds.
struct Run {
    offset: usize,
    count: usize,
    min: [f32; 3],
    max: [f32; 3],
}

impl Bin {
    fn vec3s(&mut self, v: &[[f32; 3]]) -> Run {
        pad_to_4(&mut self.bytes, 0);
        let offset = self.bytes.len();
        let (mut min, mut max) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in v {
            for k in 0..3 {
                self.bytes.extend_from_slice(&p[k].to_le_bytes());
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        Run {
            offset,
            count: v.len(),
            min,
            max,
        }
    }

    /// A buffer view and accessor for `run`; its accessor index.
    fn accessor_vec3(
        &self,
        views: &mut Vec<Value>,
        accessors: &mut Vec<Value>,
        run: Run,
        bounds: bool,
    ) -> usize {
        views.push(json!({
            "buffer": 0,
            "byteOffset": run.offset,
            "byteLength": run.count * 12,
            "target": ARRAY_BUFFER,
        }));
        let mut a = json!({
            "bufferView": views.len() - 1,
            "componentType": FLOAT,
            "count": run.count,
            "type": "VEC3",
        });
        if bounds {
            // As f64 so that the JSON numbers are the f32 values exactly
            // (glTF validators compare them with the data bit for bit).
            a["min"] = json!(run.min.map(f64::from));
            a["max"] = json!(run.max.map(f64::from));
        }
        accessors.push(a);
        accessors.len() - 1
    }

    fn indices(
        &mut self,
        views: &mut Vec<Value>,
        accessors: &mut Vec<Value>,
        triangles: &[[u32; 3]],
    ) -> usize {
        pad_to_4(&mut self.bytes, 0);
        let offset = self.bytes.len();
        for i in triangles.iter().flatten() {
            self.bytes.extend_from_slice(&i.to_le_bytes());
        }
        views.push(json!({
            "buffer": 0,
            "byteOffset": offset,
            "byteLength": triangles.len() * 12,
            "target": ELEMENT_ARRAY_BUFFER,
        }));
        accessors.push(json!({
            "bufferView": views.len() - 1,
            "componentType": UNSIGNED_INT,
            "count": triangles.len() * 3,
            "type": "SCALAR",
        }));
        accessors.len() - 1
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn chunks_are_padded_to_four_bytes() {
        let out = glb(b"{}".to_vec(), vec![1, 2, 3, 4, 5]).unwrap();
        assert_eq!(out.len(), 12 + 8 + 4 + 8 + 8);
        assert_eq!(&out[0..4], b"glTF");
        assert_eq!(u32::from_le_bytes(out[8..12].try_into().unwrap()), 40);
        assert_eq!(&out[20..24], b"{}  ");
        assert_eq!(u32::from_le_bytes(out[24..28].try_into().unwrap()), 8);
        assert_eq!(&out[28..32], b"BIN\0");
        assert_eq!(&out[32..40], &[1, 2, 3, 4, 5, 0, 0, 0]);
    }

    #[test]
    fn frame_is_a_rotation() {
        // forward, up, right -> glTF +Z, +Y, -X
        assert_eq!(to_gltf(&Vec3::X), [0.0, 0.0, 1.0]);
        assert_eq!(to_gltf(&Vec3::Y), [0.0, 1.0, 0.0]);
        assert_eq!(to_gltf(&Vec3::Z), [-1.0, 0.0, 0.0]);
    }
}
