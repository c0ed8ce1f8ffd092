//! Loading OBJ, glTF and GLB files: merging, triangulation, node
//! transforms, axis conversion, recentring.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;

use crumple_shared::mesh::{
    load_gltf_bytes, load_mesh, load_obj_bytes, LoadOptions, MeshError, RenderMesh, UpAxis,
};
use glam::Vec3;

fn no_recentre() -> LoadOptions {
    LoadOptions {
        recentre: false,
        ..LoadOptions::default()
    }
}

fn assert_outward(m: &RenderMesh) {
    let (lo, hi) = m.bounds();
    let c = (lo + hi) * 0.5;
    for (p, n) in m.positions.iter().zip(&m.normals) {
        assert!(n.dot(*p - c) > 0.0, "normal {n} at {p} points inwards");
    }
}

/// Two cubes as two objects, quads (one face written as a pentagon-free quad
/// fan), offset along X.
const TWO_CUBES_OBJ: &str = "\
# two objects
o first
v 0 0 0
v 1 0 0
v 0 1 0
v 1 1 0
v 0 0 1
v 1 0 1
v 0 1 1
v 1 1 1
f 1 3 4 2
f 5 6 8 7
f 1 2 6 5
f 3 7 8 4
f 1 5 7 3
f 2 4 8 6
o second
v 3 0 0
v 4 0 0
v 3 1 0
v 4 1 0
v 3 0 1
v 4 0 1
v 3 1 1
v 4 1 1
f 9 11 12 10
f 13 14 16 15
f 9 10 14 13
f 11 15 16 12
f 9 13 15 11
f 10 12 16 14
";

#[test]
fn mesh_obj_two_objects_merged_and_triangulated() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.obj");
    std::fs::write(&path, TWO_CUBES_OBJ).unwrap();
    let m = load_mesh(&path, &no_recentre()).unwrap();
    assert_eq!(m.positions.len(), 16);
    assert_eq!(m.triangles.len(), 24, "12 quads -> 24 triangles");
    let (lo, hi) = m.bounds();
    assert_eq!(lo, Vec3::ZERO);
    assert_eq!(hi, Vec3::new(4.0, 1.0, 1.0));
    // Both objects are present: triangles use vertices of each.
    assert!(m.triangles.iter().any(|t| t.iter().all(|&i| i < 8)));
    assert!(m.triangles.iter().any(|t| t.iter().all(|&i| i >= 8)));
    // In memory, the same.
    let b = load_obj_bytes(TWO_CUBES_OBJ.as_bytes(), &no_recentre()).unwrap();
    assert_eq!(b, m);
}

#[test]
fn mesh_obj_recentred_by_default() {
    let m = load_obj_bytes(TWO_CUBES_OBJ.as_bytes(), &LoadOptions::default()).unwrap();
    let (lo, hi) = m.bounds();
    assert_eq!(lo, Vec3::new(-2.0, -0.5, -0.5));
    assert_eq!(hi, Vec3::new(2.0, 0.5, 0.5));
}

#[test]
fn mesh_z_up_conversion() {
    // A box 4 long (X), 2 wide (Y in the Z-up source), 1 high (Z).
    let obj = "v 0 0 0\nv 4 0 0\nv 0 2 0\nv 4 2 0\nv 0 0 1\nv 4 0 1\nv 0 2 1\nv 4 2 1\n\
f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
    let y_up = load_obj_bytes(obj.as_bytes(), &no_recentre()).unwrap();
    let z_up = load_obj_bytes(
        obj.as_bytes(),
        &LoadOptions {
            up_axis: UpAxis::Z,
            ..no_recentre()
        },
    )
    .unwrap();
    for (a, b) in y_up.positions.iter().zip(&z_up.positions) {
        assert_eq!(*b, Vec3::new(a.x, a.z, -a.y));
    }
    let (lo, hi) = z_up.bounds();
    assert_eq!(
        hi - lo,
        Vec3::new(4.0, 1.0, 2.0),
        "height is now Y, width Z"
    );
    // A proper rotation: winding is kept, normals still point outwards.
    assert_outward(&z_up);
    assert_eq!(z_up.triangles, y_up.triangles);
}

// ---- glTF ----------------------------------------------------------------

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Unit cube positions (8) and u16 indices (36) for the first primitive,
/// then a non-indexed tetrahedron (12 vertices) for the second.
fn buffer() -> (Vec<u8>, usize, usize, usize) {
    let mut b = Vec::new();
    for i in 0..8u32 {
        for bit in [1, 2, 4] {
            b.extend_from_slice(&(if i & bit != 0 { 1.0f32 } else { 0.0 }).to_le_bytes());
        }
    }
    let idx: [u16; 36] = [
        0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2,
        1, 3, 7, 1, 7, 5,
    ];
    let idx_off = b.len();
    for i in idx {
        b.extend_from_slice(&i.to_le_bytes());
    }
    let tet_off = b.len();
    let v = [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    for t in [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] {
        for i in t {
            for c in v[i] {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    let len = b.len();
    (b, idx_off, tet_off, len)
}

/// The JSON document; `uri` is the buffer's URI (None for a GLB's BIN chunk).
fn gltf_json(uri: Option<String>, len: usize, idx_off: usize, tet_off: usize) -> String {
    let uri = uri.map_or(String::new(), |u| format!(r#""uri":"{u}","#));
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 2]}}],
  "nodes": [
    {{"translation": [10, 0, 0], "children": [1]}},
    {{"mesh": 0, "scale": [2, 2, 2]}},
    {{"mesh": 1, "translation": [0, 0, -5]}}
  ],
  "meshes": [
    {{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}},
    {{"primitives": [{{"attributes": {{"POSITION": 2}}}},
                     {{"attributes": {{"POSITION": 0}}, "mode": 1}}]}}
  ],
  "buffers": [{{{uri}"byteLength": {len}}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 96}},
    {{"buffer": 0, "byteOffset": {idx_off}, "byteLength": 72}},
    {{"buffer": 0, "byteOffset": {tet_off}, "byteLength": 144}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 1]}},
    {{"bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR"}},
    {{"bufferView": 2, "componentType": 5126, "count": 12, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 1]}}
  ]
}}"#
    )
}

fn check_scene(m: &RenderMesh) {
    // Cube scaled by 2 then translated by +10 in X; tetrahedron at z -5;
    // the line primitive is skipped.
    assert_eq!(m.positions.len(), 8 + 12);
    assert_eq!(m.triangles.len(), 12 + 4);
    assert_eq!(m.positions[7], Vec3::new(12.0, 2.0, 2.0));
    assert_eq!(m.positions[0], Vec3::new(10.0, 0.0, 0.0));
    assert_eq!(m.positions[8], Vec3::new(0.0, 0.0, -5.0));
    let (lo, hi) = m.bounds();
    assert_eq!(lo, Vec3::new(0.0, 0.0, -5.0));
    assert_eq!(hi, Vec3::new(12.0, 2.0, 2.0));
    // Non-indexed primitive: consecutive vertices, offset after the cube.
    assert_eq!(m.triangles[12], [8, 9, 10]);
}

#[test]
fn mesh_gltf_with_data_uri_and_node_transforms() {
    let (b, idx_off, tet_off, len) = buffer();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&b));
    let json = gltf_json(Some(uri), len, idx_off, tet_off);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.gltf");
    std::fs::write(&path, &json).unwrap();
    let m = load_mesh(&path, &no_recentre()).unwrap();
    check_scene(&m);
    assert_eq!(load_gltf_bytes(json.as_bytes(), &no_recentre()).unwrap(), m);
}

#[test]
fn mesh_gltf_with_external_buffer() {
    let (b, idx_off, tet_off, len) = buffer();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.bin"), &b).unwrap();
    let json = gltf_json(Some("scene.bin".into()), len, idx_off, tet_off);
    let path = dir.path().join("scene.gltf");
    std::fs::write(&path, &json).unwrap();
    check_scene(&load_mesh(&path, &no_recentre()).unwrap());
    // In memory there is no directory to resolve it against.
    let e = load_gltf_bytes(json.as_bytes(), &no_recentre());
    assert!(matches!(e, Err(MeshError::Gltf { .. })), "{e:?}");
    // The external buffer counts against the size limit.
    let mut opts = no_recentre();
    opts.limits.max_file_bytes = json.len() as u64 + 100;
    let e = load_mesh(&path, &opts);
    assert!(matches!(e, Err(MeshError::FileTooLarge { .. })), "{e:?}");
}

fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut bin = bin.to_vec();
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&j);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&bin);
    out
}

#[test]
fn mesh_glb_loads() {
    let (b, idx_off, tet_off, len) = buffer();
    let bytes = glb(&gltf_json(None, len, idx_off, tet_off), &b);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.glb");
    std::fs::write(&path, &bytes).unwrap();
    let m = load_mesh(&path, &no_recentre()).unwrap();
    check_scene(&m);
    // Recentred by default.
    let c = load_mesh(&path, &LoadOptions::default()).unwrap();
    let (lo, hi) = c.bounds();
    assert_eq!(lo + hi, Vec3::ZERO);
    assert_eq!(load_gltf_bytes(&bytes, &LoadOptions::default()).unwrap(), c);
}

#[test]
fn mesh_gltf_accessor_past_buffer_is_refused() {
    let (b, idx_off, tet_off, len) = buffer();
    let json = gltf_json(None, len, idx_off, tet_off).replace(r#""count": 36"#, r#""count": 3600"#);
    let e = load_gltf_bytes(&glb(&json, &b), &no_recentre());
    assert!(matches!(e, Err(MeshError::GltfUnsupported { .. })), "{e:?}");
    // Wrong component type for positions (u16 VEC3).
    let json = gltf_json(None, len, idx_off, tet_off).replacen(
        r#""componentType": 5126, "count": 8"#,
        r#""componentType": 5123, "count": 8"#,
        1,
    );
    let e = load_gltf_bytes(&glb(&json, &b), &no_recentre());
    assert!(e.is_err(), "{e:?}");
}

#[test]
fn mesh_gltf_mirrored_node_keeps_outward_winding() {
    let (b, idx_off, tet_off, len) = buffer();
    let json = gltf_json(None, len, idx_off, tet_off)
        .replace(r#""scale": [2, 2, 2]"#, r#""scale": [-2, 2, 2]"#)
        .replace(r#""nodes": [0, 2]"#, r#""nodes": [0]"#);
    let m = load_gltf_bytes(&glb(&json, &b), &LoadOptions::default()).unwrap();
    assert_eq!(m.triangles.len(), 12);
    assert_outward(&m);
}

#[test]
fn mesh_loaded_files_need_no_network_path() {
    // Sanity: Path-based and byte-based loaders agree for OBJ.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.obj");
    std::fs::write(&p, TWO_CUBES_OBJ).unwrap();
    assert_eq!(
        load_mesh(Path::new(&p), &LoadOptions::default()).unwrap(),
        load_obj_bytes(TWO_CUBES_OBJ.as_bytes(), &LoadOptions::default()).unwrap()
    );
}

#[test]
fn mesh_parts_name_each_vertex_by_object_and_material() {
    use crumple_shared::mesh::{load_mesh_raw, MeshLimits};
    let dir = tempfile::tempdir().unwrap();
    // The second object switches material half-way: two parts. A real
    // mtllib line (never read) must not disturb the names.
    let text = TWO_CUBES_OBJ
        .replace("o first\n", "mtllib nowhere.mtl\no first\nusemtl paint\n")
        .replace("o second\n", "o second\nusemtl chrome\n")
        .replace("f 9 13 15 11\n", "usemtl rubber\nf 9 13 15 11\n");
    let path = dir.path().join("parts.obj");
    std::fs::write(&path, text).unwrap();
    let raw = load_mesh_raw(&path, &MeshLimits::default()).unwrap();
    assert_eq!(raw.parts.vertex_part.len(), raw.positions.len());
    assert_eq!(
        raw.parts.names(),
        ["chrome", "first", "paint", "rubber", "second"]
    );
    let first = (0..raw.positions.len())
        .filter(|&v| raw.parts.vertex_has_name(v, "first"))
        .count();
    assert_eq!(first, 8);
    assert!((0..8).all(|v| raw.parts.vertex_has_name(v, "paint")));
    assert!(!raw.parts.vertex_has_name(0, "second"));
    // A material switch splits the object: its two faces under "rubber"
    // touch all 8 corners, which get their own copies (8 + 8 + 8).
    let count = |name: &str| {
        (0..raw.positions.len())
            .filter(|&v| raw.parts.vertex_has_name(v, name))
            .count()
    };
    assert_eq!(raw.positions.len(), 24);
    assert_eq!(
        (count("chrome"), count("rubber"), count("second")),
        (8, 8, 16)
    );
    // The validated mesh is unchanged by the names.
    let m = load_mesh(&path, &no_recentre()).unwrap();
    assert_eq!(m.positions, raw.positions);

    // glTF: node, mesh and material names.
    let (b, idx_off, tet_off, len) = buffer();
    let json = gltf_json(None, len, idx_off, tet_off)
        .replace(
            r#"{"mesh": 0, "scale": [2, 2, 2]}"#,
            r#"{"mesh": 0, "scale": [2, 2, 2], "name": "hood"}"#,
        )
        .replace(
            r#"{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}"#,
            r#"{"name": "box", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}"#,
        )
        .replace(
            r#""buffers""#,
            r#""materials": [{"name": "bumper_plastic"}], "buffers""#,
        );
    let path = dir.path().join("parts.glb");
    std::fs::write(&path, glb(&json, &b)).unwrap();
    let raw = load_mesh_raw(&path, &MeshLimits::default()).unwrap();
    assert_eq!(raw.parts.parts.len(), 2, "{:?}", raw.parts.parts);
    assert_eq!(raw.parts.parts[0].names, ["hood", "box", "bumper_plastic"]);
    assert!((0..8).all(|v| raw.parts.vertex_has_name(v, "bumper_plastic")));
    assert!(!raw.parts.vertex_has_name(8, "hood"));
}
