//! End to end with real cars: a server running a Trigger Rally car (its
//! `.vehicle` file) and the example box van (its description); two bots and
//! a late joiner whose assets folder is the Trigger Rally cache, so they load
//! the Cordo locally (checking its digest) and get the van's mesh on the
//! stream; every client's state and mesh digests equal the server's. Skipped, saying so, only when the Trigger Rally cache
//! is missing (CI fetches it with scripts/fetch-cars.sh).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use crumple_client::mirror::{resolve_mesh, MirrorError};
use crumple_client::{run_swarm, SwarmConfig};
use crumple_shared::asset::{load_car, Overrides};
use crumple_shared::digest::Digest;
use crumple_shared::wire::{MeshData, ModelInfo};
use crumple_tests::{cars_cache, pin_of, reference_mesh_digest_of, test_args, TEST_TIMEOUT};

fn van() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../cars/box-van/box-van.car.toml")
}

fn cordo() -> Option<PathBuf> {
    let p = cars_cache().join("vehicles/cordo_wrc/cordo_wrc.vehicle");
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "SKIPPED: {} missing: run scripts/fetch-cars.sh",
            p.display()
        );
        None
    }
}

async fn real_cars(cordo: PathBuf) {
    let mut args = test_args();
    args.cars = 4;
    args.ai_seconds = 3.0;
    args.car_files = vec![cordo.clone(), van()];
    let cp = args.control_points;
    let server = crumple_server::start(args).await.unwrap();
    // The Cordo comes from the bots' assets folder, the van (not there)
    // from the stream.
    let cfg = SwarmConfig {
        server: server.local_addr,
        pin: pin_of(&server),
        token: String::new(),
        bots: 2,
        seconds: 7.0,
        late_join_after: Some(2.0),
        impair: None,
        seed: 5,
        settle_s: 4.0,
        normals: false,
        assets: Some(cars_cache()),
    };
    let report = run_swarm(cfg).await.unwrap();
    let reference = server.reference();
    assert!(report.all_converged, "{:?}", report.problems);
    assert_eq!(report.bots.len(), 3);
    for b in &report.bots {
        assert!(b.error.is_none(), "{}: {:?}", b.name, b.error);
    }
    assert!(reference.last_change_tick > 0, "nothing was damaged");
    let assets = [
        load_car(&cordo, &Overrides::default()).unwrap(),
        load_car(&van(), &Overrides::default()).unwrap(),
    ];
    for (id, car) in reference.cars.iter().enumerate() {
        // Cars alternate between the two files.
        let asset = &assets[id % 2];
        let mesh = reference_mesh_digest_of(asset, cp, &car.points)
            .unwrap()
            .to_string();
        for b in &report.bots {
            let (_, digest) = &b.final_state[&(id as u32)];
            assert_eq!(digest, &car.digest.to_string(), "{} car {id} state", b.name);
            assert_eq!(
                b.final_mesh[&(id as u32)],
                mesh,
                "{} car {id} ({}) mesh",
                b.name,
                asset.name
            );
        }
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_server_with_a_trigger_rally_car_and_a_description() {
    let Some(cordo) = cordo() else { return };
    tokio::time::timeout(TEST_TIMEOUT, real_cars(cordo))
        .await
        .unwrap();
}

#[test]
fn client_meshes_come_from_assets_or_the_stream_and_are_checked() {
    let Some(cordo) = cordo() else { return };
    let asset = load_car(&cordo, &Overrides::default()).unwrap();
    let info = ModelInfo {
        model: 0,
        asset: asset.name.clone(),
        mesh_digest: asset.mesh.digest(),
        rest: vec![[0.0; 3]],
        skin_alpha: 4.0,
        skin_k: 8,
    };
    // From the local cache (its vehicles/NAME/NAME.vehicle layout).
    let local = resolve_mesh(&info, Some(&cars_cache()), None).unwrap();
    assert_eq!(local.digest(), asset.mesh.digest());
    // From the stream.
    let sent = MeshData::new(0, &asset.mesh).unwrap();
    let got = resolve_mesh(&info, None, Some(&sent)).unwrap();
    assert_eq!(got, asset.mesh);
    // Neither: unknown.
    assert!(matches!(
        resolve_mesh(&info, None, None),
        Err(MirrorError::UnknownAsset(a)) if a == "cordo_wrc"
    ));
    // A local copy that differs from the server's: typed mismatch.
    let other = ModelInfo {
        mesh_digest: Digest(1),
        ..info.clone()
    };
    assert!(matches!(
        resolve_mesh(&other, Some(&cars_cache()), None),
        Err(MirrorError::AssetMismatch(a)) if a == "cordo_wrc"
    ));
    // A corrupted mesh on the stream: typed mismatch.
    let mut bad = sent.clone();
    bad.positions[0][0] += 0.01;
    assert!(matches!(
        resolve_mesh(&info, None, Some(&bad)),
        Err(MirrorError::ReceivedMismatch(_))
    ));
}
