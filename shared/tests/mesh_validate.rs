//! Bad-input cases: every one returns its typed error, none panics.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;

use crumple_shared::mesh::{
    load_mesh, load_obj_bytes, Degeneracy, LoadOptions, MeshError, MeshLimits, RenderMesh,
};
use glam::Vec3;

fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let p = (0..8)
        .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
        .collect();
    let t = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    (p, t)
}

const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn mesh_cube_is_valid_with_outward_normals() {
    let (p, t) = cube();
    let m = RenderMesh::new(p, t, &MeshLimits::default()).unwrap();
    for (p, n) in m.positions.iter().zip(&m.normals) {
        assert!(n.dot(*p - Vec3::splat(0.5)) > 0.0);
    }
}

#[test]
fn mesh_no_triangles() {
    let (p, _) = cube();
    assert!(matches!(
        RenderMesh::new(p, vec![], &MeshLimits::default()),
        Err(MeshError::NoTriangles)
    ));
    let e = load_obj_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::NoTriangles)), "{e:?}");
}

#[test]
fn mesh_nan_and_inf_coordinates() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let (mut p, t) = cube();
        p[5].y = bad;
        assert!(matches!(
            RenderMesh::new(p, t, &MeshLimits::default()),
            Err(MeshError::NonFinite { vertex: 5 })
        ));
    }
    let nan_obj = CUBE_OBJ.replace("v 1 1 1", "v 1 nan 1");
    let e = load_obj_bytes(nan_obj.as_bytes(), &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::NonFinite { .. })), "{e:?}");
    let inf_obj = CUBE_OBJ.replace("v 1 1 1", "v 1 inf 1");
    let e = load_obj_bytes(inf_obj.as_bytes(), &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::NonFinite { .. })), "{e:?}");
}

#[test]
fn mesh_index_out_of_range() {
    let (p, mut t) = cube();
    t[3] = [0, 1, 8];
    assert!(matches!(
        RenderMesh::new(p, t, &MeshLimits::default()),
        Err(MeshError::IndexOutOfRange {
            triangle: 3,
            index: 8,
            vertex_count: 8
        })
    ));
    // In an OBJ file tobj reports it as a parse error.
    let obj = format!("{CUBE_OBJ}f 1 2 99\n");
    let e = load_obj_bytes(obj.as_bytes(), &LoadOptions::default());
    assert!(
        matches!(
            e,
            Err(MeshError::Obj {
                source: tobj::LoadError::FaceVertexOutOfBounds,
                ..
            })
        ),
        "{e:?}"
    );
}

#[test]
fn mesh_too_many_vertices() {
    let (p, t) = cube();
    let limits = MeshLimits {
        max_vertices: 7,
        ..MeshLimits::default()
    };
    assert!(matches!(
        RenderMesh::new(p, t, &limits),
        Err(MeshError::TooManyVertices { count: 8, limit: 7 })
    ));
    let opts = LoadOptions {
        limits,
        ..LoadOptions::default()
    };
    let e = load_obj_bytes(CUBE_OBJ.as_bytes(), &opts);
    assert!(matches!(e, Err(MeshError::TooManyVertices { .. })), "{e:?}");
}

#[test]
fn flat_mesh_is_degenerate() {
    // A 10x10 grid in a tilted plane, with noise far below the tolerance.
    let n = 10;
    let mut p = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (u, v) = (i as f32 * 0.1, j as f32 * 0.1);
            p.push(Vec3::new(
                u,
                0.3 * u + 0.2 * v + 1e-6 * ((i * j) % 3) as f32,
                v,
            ));
        }
    }
    let mut t = Vec::new();
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let a = (i * n + j) as u32;
            t.push([a, a + 1, a + n as u32 + 1]);
            t.push([a, a + n as u32 + 1, a + n as u32]);
        }
    }
    let e = RenderMesh::new(p, t, &MeshLimits::default());
    assert!(
        matches!(
            e,
            Err(MeshError::Degenerate {
                reason: Degeneracy::Flat { .. }
            })
        ),
        "{e:?}"
    );
    // The flat OBJ quad too.
    let e = load_obj_bytes(
        b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",
        &LoadOptions::default(),
    );
    assert!(matches!(e, Err(MeshError::Degenerate { .. })), "{e:?}");
}

#[test]
fn collinear_and_point_meshes_are_degenerate() {
    let point = vec![
        Vec3::ONE,
        Vec3::ONE + Vec3::splat(1e-6),
        Vec3::ONE - Vec3::X * 1e-5,
    ];
    let e = RenderMesh::new(point, vec![[0, 1, 2]], &MeshLimits::default());
    assert!(
        matches!(
            e,
            Err(MeshError::Degenerate {
                reason: Degeneracy::Point { .. } | Degeneracy::ZeroAreaTriangles
            })
        ),
        "{e:?}"
    );
    let line = vec![
        Vec3::ZERO,
        Vec3::X,
        Vec3::X * 2.0,
        Vec3::new(3.0, 1e-6, 0.0),
    ];
    let e = RenderMesh::new(line, vec![[0, 1, 3], [1, 2, 3]], &MeshLimits::default());
    assert!(
        matches!(
            e,
            Err(MeshError::Degenerate {
                reason: Degeneracy::Collinear { .. }
            })
        ),
        "{e:?}"
    );
}

#[test]
fn mesh_zero_area_triangles_are_dropped() {
    let (mut p, mut t) = cube();
    p.push(Vec3::new(0.5, 0.0, 0.0)); // 8: on edge 0-1
    t.push([0, 1, 8]); // collinear: zero area
    t.push([2, 2, 3]); // repeated index
    let m = RenderMesh::new(p, t.clone(), &MeshLimits::default()).unwrap();
    assert_eq!(m.triangles, t[..12].to_vec());
    assert_eq!(m.positions.len(), 9, "vertices are kept");
    // Only zero-area triangles: refused.
    let (p, _) = cube();
    let e = RenderMesh::new(p, vec![[0, 0, 1], [1, 2, 2]], &MeshLimits::default());
    assert!(
        matches!(
            e,
            Err(MeshError::Degenerate {
                reason: Degeneracy::ZeroAreaTriangles
            })
        ),
        "{e:?}"
    );
}

#[test]
fn mesh_missing_file_is_io_error_with_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.obj");
    match load_mesh(&path, &LoadOptions::default()) {
        Err(MeshError::Io { path: p, .. }) => assert_eq!(p, path),
        other => panic!("{other:?}"),
    }
    // A directory with a mesh name cannot be read either.
    let sub = dir.path().join("dir.gltf");
    std::fs::create_dir(&sub).unwrap();
    let e = load_mesh(&sub, &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::Io { .. })), "{e:?}");
}

#[test]
fn mesh_garbage_files_are_parse_errors() {
    let dir = tempfile::tempdir().unwrap();
    let garbage: Vec<u8> = (0u32..4096)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    let obj = write(dir.path(), "garbage.obj", &garbage);
    let e = load_mesh(&obj, &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::Obj { .. })), "{e:?}");
    let gltf = write(dir.path(), "garbage.gltf", &garbage);
    let e = load_mesh(&gltf, &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::Gltf { .. })), "{e:?}");
    let glb = write(
        dir.path(),
        "garbage.glb",
        b"glTF\x02\0\0\0\xff\xff\0\0garbage",
    );
    let e = load_mesh(&glb, &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::Gltf { .. })), "{e:?}");
    let json = write(dir.path(), "empty.gltf", br#"{"asset":{"version":"2.0"}}"#);
    let e = load_mesh(&json, &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::GltfUnsupported { .. })), "{e:?}");
    // Text that is not OBJ at all has no faces.
    let text = write(dir.path(), "text.obj", b"hello world\nthis is not a mesh\n");
    let e = load_mesh(&text, &LoadOptions::default());
    assert!(matches!(e, Err(MeshError::NoTriangles)), "{e:?}");
}

#[test]
fn mesh_hostile_obj_indices_do_not_panic() {
    // tobj computes `vt * 2 + 1` unchecked; must come back as an error.
    let obj = format!("{CUBE_OBJ}vt 0 0\nf 1/9223372036854775807 2/1 3/1\n");
    let e = load_obj_bytes(obj.as_bytes(), &LoadOptions::default());
    assert!(e.is_err(), "{e:?}");
    let obj = format!("{CUBE_OBJ}f -9223372036854775808 1 2\n");
    let e = load_obj_bytes(obj.as_bytes(), &LoadOptions::default());
    assert!(e.is_err(), "{e:?}");
}

#[test]
fn mesh_unknown_extension() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["car.stl", "car", "car.obj.bak"] {
        let p = write(dir.path(), name, CUBE_OBJ.as_bytes());
        match load_mesh(&p, &LoadOptions::default()) {
            Err(MeshError::UnknownFormat { path }) => assert_eq!(path, p),
            other => panic!("{name}: {other:?}"),
        }
    }
    // The extension is case-insensitive.
    let p = write(dir.path(), "CAR.OBJ", CUBE_OBJ.as_bytes());
    load_mesh(&p, &LoadOptions::default()).unwrap();
}

#[test]
fn mesh_file_too_large() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "cube.obj", CUBE_OBJ.as_bytes());
    let opts = LoadOptions {
        limits: MeshLimits {
            max_file_bytes: 64,
            ..MeshLimits::default()
        },
        ..LoadOptions::default()
    };
    match load_mesh(&p, &opts) {
        Err(MeshError::FileTooLarge { size, limit, .. }) => {
            assert_eq!(size, CUBE_OBJ.len() as u64);
            assert_eq!(limit, 64);
        }
        other => panic!("{other:?}"),
    }
    let e = load_obj_bytes(CUBE_OBJ.as_bytes(), &opts);
    assert!(matches!(e, Err(MeshError::FileTooLarge { .. })), "{e:?}");
    // Within the limit it loads.
    load_mesh(&p, &LoadOptions::default()).unwrap();
}

#[test]
fn mesh_every_error_has_a_message() {
    let (p, t) = cube();
    let e = RenderMesh::new(
        p,
        t,
        &MeshLimits {
            max_vertices: 1,
            ..MeshLimits::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("limit of 1"));
}

#[test]
fn mesh_error_is_send_sync_static() {
    fn check<T: std::error::Error + Send + Sync + 'static>() {}
    check::<MeshError>();
}
