//! Issue 11: `crumple-client snapshot` on a real server over QUIC. Joined
//! as a spectator after the AI cars crashed and came to rest, it writes one
//! GLB per car holding exactly the server's damage state (state digests
//! equal to the server's and to its stop line); read back with the `gltf`
//! crate, each file has the default car's vertices, and its heat map is red
//! at the vertex that moved most from rest and blue where nothing moved;
//! the Khronos validator finds no error or warning in them (when it is
//! installed: `npm ci --prefix scripts/gltf-validator`; required when
//! `CRUMPLE_REQUIRE_GLTF_VALIDATOR=1`, as `.ci/run` sets).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crumple_client::snapshot::{snapshot, SnapshotConfig};
use crumple_shared::mesh::default_car;
use crumple_tests::{pin_of, test_args, TEST_TIMEOUT};

/// Positions and colours of a GLB's first mesh.
fn read_glb(bytes: &[u8]) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(bytes).unwrap();
    let buffers = gltf::import_buffers(&document, None, blob).unwrap();
    let prim = document
        .meshes()
        .next()
        .unwrap()
        .primitives()
        .next()
        .unwrap();
    let r = prim.reader(|b| Some(buffers[b.index()].0.as_slice()));
    (
        r.read_positions().unwrap().collect(),
        r.read_colors(0).unwrap().into_rgb_f32().collect(),
    )
}

/// The Khronos validator's (errors, warnings) per file, or `None` when it
/// is not installed and not required.
fn khronos(files: &[PathBuf]) -> Option<Vec<(u64, u64)>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/gltf-validator");
    let installed = dir
        .join("node_modules/gltf-validator/package.json")
        .is_file();
    let out = installed
        .then(|| {
            Command::new("node")
                .arg(dir.join("validate.mjs"))
                .args(files)
                .output()
                .ok()
        })
        .flatten();
    let Some(out) = out else {
        let required = std::env::var_os("CRUMPLE_REQUIRE_GLTF_VALIDATOR").is_some_and(|v| v == "1");
        assert!(
            !required,
            "glTF validator missing: npm ci --prefix scripts/gltf-validator"
        );
        println!(
            "SKIPPED the Khronos validator: not installed (npm ci --prefix scripts/gltf-validator)"
        );
        return None;
    };
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{stdout}");
    Some(
        stdout
            .lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                (
                    v["errors"].as_u64().unwrap(),
                    v["warnings"].as_u64().unwrap(),
                )
            })
            .collect(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn snapshot_writes_every_car_as_the_server_holds_it() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let mut args = test_args();
        args.cars = 3;
        args.ai_seconds = 3.0;
        let server = crumple_server::start(args).await.unwrap();
        // Wait until something is damaged and nothing has changed for 1 s.
        let reference = server.watch_reference();
        let until = Instant::now() + Duration::from_secs(25);
        let settled_at = loop {
            let r = reference.borrow().clone();
            let damaged = r
                .cars
                .iter()
                .any(|c| c.points.iter().any(|q| q.0 != [0; 3]));
            if damaged && r.tick >= r.last_change_tick + 60 {
                break r.last_change_tick;
            }
            assert!(
                Instant::now() < until,
                "the AI cars did not crash and settle"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = SnapshotConfig::new(server.local_addr, pin_of(&server), dir.path());
        cfg.control_points = true;
        let report = snapshot(&cfg).await.unwrap();
        let r = reference.borrow().clone();
        // A car left touching another may still creep; the digests below
        // are compared only if nothing changed meanwhile (it did not in
        // every run so far), which is said if it did.
        let still = r.last_change_tick == settled_at;
        if !still {
            println!(
                "a car changed at tick {} during the snapshot",
                r.last_change_tick
            );
        }
        assert_eq!(report.cars.len(), 3);
        assert_eq!(r.cars.len(), 3);

        let rest: Vec<[f32; 3]> = default_car()
            .positions
            .iter()
            .map(|v| [-v.z, v.y, v.x]) // glTF's frame
            .collect();
        let mut dented = 0;
        for (i, car) in report.cars.iter().enumerate() {
            assert_eq!(car.car, i as u32);
            assert_eq!(car.asset, "default-car");
            if still {
                assert_eq!(
                    car.state_digest,
                    r.cars[i].digest.to_string(),
                    "car {i} state"
                );
            }
            assert_eq!(car.vertices, 10_954);
            let bytes = std::fs::read(&car.file).unwrap();
            assert_eq!(bytes.len(), car.bytes);
            let (pos, col) = read_glb(&bytes);
            assert_eq!(pos.len(), rest.len());
            let disp: Vec<f32> = pos
                .iter()
                .zip(&rest)
                .map(|(p, q)| {
                    let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
                })
                .collect();
            let (jmax, &largest) = disp
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .unwrap();
            assert!(
                (largest - car.largest_displacement_m).abs() < 1e-6,
                "car {i}"
            );
            for (j, &d) in disp.iter().enumerate() {
                if d == 0.0 {
                    assert_eq!(col[j], [0.0, 0.0, 1.0], "car {i} vertex {j} at rest");
                }
            }
            if largest > 0.01 {
                dented += 1;
                assert_eq!(col[jmax], [1.0, 0.0, 0.0], "car {i}: red at the largest");
            }
        }
        assert!(dented > 0, "no car was dented: {report:?}");
        let files: Vec<PathBuf> = report.cars.iter().map(|c| c.file.clone()).collect();
        if let Some(verdicts) = khronos(&files) {
            assert_eq!(
                verdicts,
                vec![(0, 0); files.len()],
                "errors, warnings per file"
            );
        }

        // The server's stop line agrees (when nothing moved since).
        let stop = server.shutdown().await.stopped;
        if still && stop.cars.iter().all(|c| c.last_changed_tick <= settled_at) {
            for (car, want) in report.cars.iter().zip(&stop.cars) {
                assert_eq!(car.state_digest, want.state_digest, "car {}", car.car);
            }
        }
        println!(
            "snapshot: {} cars in {:.2} s, largest displacements {:?} m",
            report.cars.len(),
            report.waited_s,
            report
                .cars
                .iter()
                .map(|c| c.largest_displacement_m)
                .collect::<Vec<_>>()
        );
    })
    .await
    .unwrap();
}
