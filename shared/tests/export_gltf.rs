//! glTF export (`crumple_shared::export`): the GLB parsed back with the
//! `gltf` crate holds the mesh's vertices, triangles and normals in glTF's
//! frame, the heat map is red exactly at the most displaced vertex and blue
//! exactly where nothing moved, and colours follow the displacement; the
//! file's layout is aligned; bad inputs are typed errors.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use crumple_shared::control::{ControlMesh, ControlParams};
use crumple_shared::export::{
    heat_color, write_glb, ControlPoints, DeformedMesh, ExportError, GlbOptions, HeatRange,
};
use crumple_shared::mesh::{default_car, load_gltf_bytes, LoadOptions, RenderMesh};
use crumple_shared::quant::QDisp;
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use glam::Vec3;

/// The default car with its front three control points pushed back 0.25 m
/// (and one of them 0.1 m down): positions move only where those points
/// reach (k = 8), so the rear stays exactly at rest.
struct Dented {
    mesh: RenderMesh,
    rest_points: Vec<Vec3>,
    damage: Vec<QDisp>,
    skinner: Skinner,
}

fn dented() -> Dented {
    let mesh = default_car();
    let cm = ControlMesh::build(&mesh.positions, &ControlParams::default()).unwrap();
    let rest_points = cm.rest.clone();
    let mut order: Vec<usize> = (0..rest_points.len()).collect();
    order.sort_by(|&a, &b| rest_points[b].x.total_cmp(&rest_points[a].x));
    let mut damage = vec![QDisp::ZERO; rest_points.len()];
    for (n, &i) in order.iter().take(3).enumerate() {
        let down = if n == 0 { -0.1 } else { 0.0 };
        damage[i] = QDisp::from_metres(Vec3::new(-0.25, down, 0.0));
    }
    let weights = SkinWeights::compute(
        &rest_points,
        &mesh.positions,
        &SkinParams::new(4.0, 8).unwrap(),
    )
    .unwrap();
    let mut skinner = Skinner::new(&mesh, weights).unwrap();
    skinner.rebuild_full(&damage).unwrap();
    Dented {
        mesh,
        rest_points,
        damage,
        skinner,
    }
}

/// Positions and colours of the control points' node.
type Points = (Vec<[f32; 3]>, Vec<[f32; 3]>);

/// What the gltf crate reads back.
struct Read {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    colours: Vec<[f32; 3]>,
    indices: Vec<u32>,
    points: Option<Points>,
    min: Vec<f64>,
    max: Vec<f64>,
}

fn read(bytes: &[u8]) -> Read {
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(bytes).unwrap();
    let buffers = gltf::import_buffers(&document, None, blob).unwrap();
    let get = |b: gltf::Buffer<'_>| Some(buffers[b.index()].0.as_slice());
    let meshes: Vec<_> = document.meshes().collect();
    assert!(meshes.len() == 1 || meshes.len() == 2);
    let prim = meshes[0].primitives().next().unwrap();
    assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles);
    let r = prim.reader(get);
    let pos_acc = prim.get(&gltf::Semantic::Positions).unwrap();
    let min = pos_acc
        .min()
        .unwrap()
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let max = pos_acc
        .max()
        .unwrap()
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let points = meshes.get(1).map(|m| {
        let p = m.primitives().next().unwrap();
        assert_eq!(p.mode(), gltf::mesh::Mode::Points);
        let r = p.reader(get);
        (
            r.read_positions().unwrap().collect(),
            r.read_colors(0).unwrap().into_rgb_f32().collect(),
        )
    });
    Read {
        positions: r.read_positions().unwrap().collect(),
        normals: r.read_normals().unwrap().collect(),
        colours: r.read_colors(0).unwrap().into_rgb_f32().collect(),
        indices: r.read_indices().unwrap().into_u32().collect(),
        points,
        min,
        max,
    }
}

/// Ours (+X forward, +Y up, +Z right) to glTF (+Z front, +Y up).
fn gltf_frame(v: Vec3) -> [f32; 3] {
    [-v.z, v.y, v.x]
}

/// The scale's `t` back from a colour on it.
fn t_of(c: [f32; 3]) -> f32 {
    if c[2] > 0.0 {
        c[1] / 3.0
    } else if c[0] < 1.0 {
        (1.0 + c[0]) / 3.0
    } else {
        (3.0 - c[1]) / 3.0
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

#[test]
fn export_crashed_mesh_reads_back_with_red_at_the_largest_and_blue_at_rest() {
    let d = dented();
    let mesh = DeformedMesh::skinned(&d.mesh, &d.skinner).unwrap();
    let glb = write_glb(&mesh, None, &GlbOptions::default()).unwrap();
    let r = read(&glb.bytes);

    let nv = d.mesh.positions.len();
    assert_eq!(nv, 10_954);
    assert_eq!(glb.vertices as usize, nv);
    assert_eq!(r.positions.len(), nv);
    assert_eq!(r.normals.len(), nv);
    assert_eq!(r.colours.len(), nv);
    assert_eq!(r.indices.len(), 3 * d.mesh.triangles.len());
    let flat: Vec<u32> = d.mesh.triangles.iter().flatten().copied().collect();
    assert_eq!(r.indices, flat);
    for j in 0..nv {
        assert_eq!(
            r.positions[j],
            gltf_frame(d.skinner.positions()[j]),
            "vertex {j}"
        );
        assert_eq!(
            r.normals[j],
            gltf_frame(d.skinner.normals()[j]),
            "normal {j}"
        );
    }
    // min/max are the data's bounds, exactly.
    for k in 0..3 {
        let lo = r
            .positions
            .iter()
            .map(|p| p[k])
            .fold(f32::INFINITY, f32::min);
        let hi = r
            .positions
            .iter()
            .map(|p| p[k])
            .fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(r.min[k], f64::from(lo));
        assert_eq!(r.max[k], f64::from(hi));
    }

    // Displacements computed here, independently of the exporter.
    let disp: Vec<f32> = d
        .mesh
        .positions
        .iter()
        .zip(d.skinner.positions())
        .map(|(a, b)| (*b - *a).length())
        .collect();
    let (jmax, &largest) = disp
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap();
    assert!(largest > 0.2 && largest < 0.3, "largest {largest}");
    assert!((glb.largest_displacement_m - largest).abs() < 1e-6);
    assert_eq!(glb.heat_top_m, glb.largest_displacement_m);
    assert_eq!(
        r.colours[jmax],
        [1.0, 0.0, 0.0],
        "red at the most displaced vertex"
    );
    let at_rest: Vec<usize> = (0..nv).filter(|&j| disp[j] == 0.0).collect();
    assert!(
        at_rest.len() > nv / 4,
        "{} of {nv} vertices at rest",
        at_rest.len()
    );
    for &j in &at_rest {
        assert_eq!(r.colours[j], [0.0, 0.0, 1.0], "blue at rest, vertex {j}");
    }
    // Every colour is on the scale at its displacement's share of the largest.
    let mut mid = 0;
    for (j, (&dj, &c)) in disp.iter().zip(&r.colours).enumerate() {
        let t = dj / largest;
        assert!((t_of(c) - t).abs() < 1e-5, "vertex {j}: t {t}, {c:?}");
        mid += usize::from(t > 0.2 && t < 0.8);
    }
    assert!(mid > 100, "only {mid} vertices between blue and red");
    // Rest is behind, the dent at the front (glTF +Z is our +X).
    assert!(r.positions[jmax][2] > 0.0);
}

#[test]
fn export_fixed_range_and_control_points() {
    let d = dented();
    let mesh = DeformedMesh::skinned(&d.mesh, &d.skinner).unwrap();
    let points = ControlPoints::from_damage(&d.rest_points, &d.damage).unwrap();
    let opts = GlbOptions {
        name: "dented".into(),
        heat: HeatRange::Fixed(0.5),
    };
    let glb = write_glb(&mesh, Some(&points), &opts).unwrap();
    assert_eq!(glb.heat_top_m, 0.5);
    assert_eq!(glb.control_points, 60);
    let r = read(&glb.bytes);
    let (jmax, largest) = d
        .mesh
        .positions
        .iter()
        .zip(d.skinner.positions())
        .map(|(a, b)| (*b - *a).length())
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    assert_eq!(r.colours[jmax], heat_color(largest / 0.5));
    assert!(t_of(r.colours[jmax]) < 0.6, "not red on a 0.5 m scale");

    let (pp, pc) = r.points.unwrap();
    assert_eq!(pp.len(), 60);
    for i in 0..60 {
        assert_eq!(pp[i], gltf_frame(points.positions[i]));
        let moved = (points.positions[i] - d.rest_points[i]).length();
        assert_eq!(pc[i], heat_color(moved / 0.5), "point {i}");
    }
    let dented = pc.iter().filter(|c| c[2] == 0.0).count();
    assert_eq!(dented, 3, "three dented points off blue");
    // crumple's own loader reads the triangles back and skips the points.
    let back = load_gltf_bytes(&glb.bytes, &LoadOptions::default()).unwrap();
    assert_eq!(back.positions.len(), d.mesh.positions.len());
    assert_eq!(back.triangles.len(), d.mesh.triangles.len());
}

#[test]
fn export_at_rest_is_all_blue_and_aligned() {
    let car = default_car();
    let glb = write_glb(&DeformedMesh::at_rest(&car), None, &GlbOptions::default()).unwrap();
    assert_eq!(glb.largest_displacement_m, 0.0);
    assert_eq!(glb.heat_top_m, 0.0);
    let r = read(&glb.bytes);
    assert!(r.colours.iter().all(|c| *c == [0.0, 0.0, 1.0]));

    // GLB layout: header, JSON chunk, BIN chunk, all 4-byte aligned.
    let b = &glb.bytes;
    assert_eq!(&b[0..4], b"glTF");
    assert_eq!(u32_at(b, 4), 2);
    assert_eq!(u32_at(b, 8) as usize, b.len());
    let json_len = u32_at(b, 12) as usize;
    assert_eq!(&b[16..20], b"JSON");
    assert_eq!(json_len % 4, 0);
    let bin_at = 20 + json_len;
    let bin_len = u32_at(b, bin_at) as usize;
    assert_eq!(&b[bin_at + 4..bin_at + 8], b"BIN\0");
    assert_eq!(bin_len % 4, 0);
    assert_eq!(bin_at + 8 + bin_len, b.len());
    let json: serde_json::Value = serde_json::from_slice(&b[20..bin_at]).unwrap();
    for v in json["bufferViews"].as_array().unwrap() {
        assert_eq!(v["byteOffset"].as_u64().unwrap() % 4, 0);
    }
    assert_eq!(
        json["buffers"][0]["byteLength"].as_u64().unwrap() as usize,
        bin_len
    );
    assert_eq!(json["asset"]["version"], "2.0");
}

#[test]
fn export_errors_are_typed() {
    let car = default_car();
    let short = &car.positions[..10];
    let bad = DeformedMesh {
        positions: short,
        ..DeformedMesh::at_rest(&car)
    };
    assert!(matches!(
        write_glb(&bad, None, &GlbOptions::default()),
        Err(ExportError::LengthMismatch {
            expected: 10_954,
            found: 10,
            ..
        })
    ));
    let mut nan = car.positions.clone();
    nan[7].y = f32::NAN;
    let bad = DeformedMesh {
        positions: &nan,
        ..DeformedMesh::at_rest(&car)
    };
    assert!(matches!(
        write_glb(&bad, None, &GlbOptions::default()),
        Err(ExportError::NonFinite { index: 7, .. })
    ));
    let tris = [[0, 1, 99_999]];
    let bad = DeformedMesh {
        triangles: &tris,
        ..DeformedMesh::at_rest(&car)
    };
    assert!(matches!(
        write_glb(&bad, None, &GlbOptions::default()),
        Err(ExportError::IndexOutOfRange { index: 99_999, .. })
    ));
    let opts = GlbOptions {
        heat: HeatRange::Fixed(-1.0),
        ..GlbOptions::default()
    };
    assert!(matches!(
        write_glb(&DeformedMesh::at_rest(&car), None, &opts),
        Err(ExportError::BadHeatRange { .. })
    ));
    assert!(matches!(
        ControlPoints::from_damage(&[Vec3::ZERO], &[]),
        Err(ExportError::LengthMismatch { .. })
    ));
}
