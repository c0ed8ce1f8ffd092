//! End to end: a real server on 127.0.0.1:0, four bots and a late joiner,
//! directly and through the seeded lossy relay; every client's state and
//! mesh digests equal the server's reference at least 1 s after the last
//! change of any car's damage.

#![allow(clippy::unwrap_used)]

use crumple_client::impair::ImpairConfig;
use crumple_client::{run_swarm, SwarmConfig};
use crumple_tests::{pin_of, reference_mesh_digest, test_args, TEST_TIMEOUT};

async fn converge(impair: Option<ImpairConfig>) {
    let mut args = test_args();
    args.cars = 6;
    // The AI crashes for 3 s, then brakes; the bots drive 3 s, then brake
    // (8 s of settling: under the tetrahedral model some cars still change
    // 4 s after braking, and a loaded machine runs the server's ticks late).
    args.ai_seconds = 3.0;
    let cp = args.control_points;
    let server = crumple_server::start(args).await.unwrap();
    let cfg = SwarmConfig {
        server: server.local_addr,
        pin: pin_of(&server),
        token: String::new(),
        bots: 4,
        seconds: 9.0,
        late_join_after: Some(2.0),
        impair,
        seed: 3,
        settle_s: 8.0,
        normals: false,
        assets: None,
    };
    let report = run_swarm(cfg).await.unwrap();
    let reference = server.reference();
    assert!(report.all_converged, "{:?}", report.problems);
    assert_eq!(report.bots.len(), 5);
    assert!(
        reference.last_change_tick > 0,
        "nothing was damaged: the test would prove nothing"
    );
    assert!(
        reference.tick >= reference.last_change_tick + 60,
        "compared within 1 s of the last change (tick {}, last change {})",
        reference.tick,
        reference.last_change_tick
    );
    let damaged = reference
        .cars
        .iter()
        .filter(|c| c.points.iter().any(|q| q.0 != [0; 3]))
        .count();
    assert!(damaged >= 2, "only {damaged} cars damaged");
    for (id, car) in reference.cars.iter().enumerate() {
        let id = id as u32;
        let mesh = reference_mesh_digest(cp, &car.points).unwrap().to_string();
        for b in &report.bots {
            let (_, digest) = &b.final_state[&id];
            assert_eq!(digest, &car.digest.to_string(), "{} car {id} state", b.name);
            assert_eq!(b.final_mesh[&id], mesh, "{} car {id} mesh", b.name);
            assert_eq!(b.digest_checks_failed, 0);
        }
    }
    let staleness: Vec<f64> = report.bots.iter().map(|b| b.max_staleness_s).collect();
    println!("impair {impair:?}: max_staleness_s per bot {staleness:?}");
    assert!(
        staleness.iter().all(|&s| s <= 1.0),
        "a bot held a state older than one the server had sent: {staleness:?}"
    );
    let late = report
        .bots
        .iter()
        .find(|b| b.name == "late-joiner")
        .unwrap();
    assert!(late.keyframe_bytes > 0);
    if impair.is_some() {
        let r = report.relay.unwrap();
        assert!(r.up.dropped > 0 && r.down.dropped > 0, "{r:?}");
        assert!(r.down.reordered > 0 && r.down.duplicated > 0, "{r:?}");
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_four_bots_and_a_late_joiner_converge() {
    tokio::time::timeout(TEST_TIMEOUT, converge(None))
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_converge_through_lossy_relay() {
    let impair = "loss=0.1,reorder=0.05,duplicate=0.02,seed=7"
        .parse()
        .unwrap();
    tokio::time::timeout(TEST_TIMEOUT, converge(Some(impair)))
        .await
        .unwrap();
}
