//! End to end, issue 8 (Deliver 3 and 9): the bot harness cannot pass when
//! nothing happened. Refused bots (server full, bad token) fail the run; a
//! server shutting down under its bots closes them with the reason and they
//! fail; the server's stop line equals what bots that ran to the end hold.

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use crumple_client::{run_swarm, Expected, SwarmConfig, SwarmReport};
use crumple_server::ServerHandle;
use crumple_tests::{pin_of, test_args, TEST_TIMEOUT};

fn swarm(server: &ServerHandle, bots: u32, seconds: f64, token: &str) -> SwarmConfig {
    SwarmConfig {
        server: server.local_addr,
        pin: pin_of(server),
        token: token.to_owned(),
        bots,
        seconds,
        late_join_after: None,
        impair: None,
        seed: 5,
        settle_s: seconds,
        normals: false,
        assets: None,
    }
}

fn failed_with(report: &SwarmReport, what: &str) -> usize {
    assert!(!report.all_converged, "{:?}", report.problems);
    report.problems.iter().filter(|p| p.contains(what)).count()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_refused_bots_fail_the_run() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        // A full server: the third bot is refused.
        let mut args = test_args();
        args.max_clients = 2;
        let server = crumple_server::start(args).await.unwrap();
        let report = run_swarm(swarm(&server, 3, 1.5, "")).await.unwrap();
        assert_eq!(
            failed_with(&report, "never welcomed"),
            1,
            "{:?}",
            report.problems
        );
        assert_eq!(
            failed_with(&report, "saw no car"),
            1,
            "{:?}",
            report.problems
        );
        server.shutdown().await;
        // A server that wants tokens: every bot without one is refused.
        let mut args = test_args();
        args.token_secret = Some("s3cret".into());
        let server = crumple_server::start(args).await.unwrap();
        let report = run_swarm(swarm(&server, 2, 1.0, "")).await.unwrap();
        assert_eq!(
            failed_with(&report, "never welcomed"),
            2,
            "{:?}",
            report.problems
        );
        assert_eq!(
            failed_with(&report, "closed by the server"),
            2,
            "{:?}",
            report.problems
        );
        server.shutdown().await;
    })
    .await
    .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_graceful_shutdown_with_bots_connected_closes_them_with_the_reason() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let server = crumple_server::start(test_args()).await.unwrap();
        let cfg = swarm(&server, 2, 4.0, "");
        let bots = tokio::spawn(run_swarm(cfg));
        tokio::time::sleep(Duration::from_millis(1500)).await;
        let started = std::time::Instant::now();
        let summary = server.shutdown().await;
        assert!(
            started.elapsed() < Duration::from_secs(3),
            "shutdown took {:?}",
            started.elapsed()
        );
        assert_eq!(summary.stopped.cars.len(), 4);
        let report = bots.await.unwrap().unwrap();
        assert_eq!(
            failed_with(&report, "server shutting down"),
            2,
            "{:?}",
            report.problems
        );
    })
    .await
    .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_the_stop_line_equals_the_bots_final_state() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let mut args = test_args();
        // The AI crashes for 3 s, then rests; the server stops by itself.
        args.cars = 6;
        args.ai_seconds = 3.0;
        args.max_ticks = 8 * 60;
        let server = crumple_server::start(args).await.unwrap();
        let mut cfg = swarm(&server, 2, 6.5, "");
        cfg.settle_s = 3.5;
        let mut report = run_swarm(cfg).await.unwrap();
        assert!(report.all_converged, "{:?}", report.problems);
        let summary = server.wait().await;
        let line = summary.stopped.line();
        println!("{line}");
        let expected = Expected::parse(&format!("{{\"listening\":1}}\n{line}\n")).unwrap();
        assert_eq!(expected.tick, 8 * 60);
        assert!(
            expected.cars.iter().any(|c| c.last_changed_tick > 0),
            "nothing was damaged: the test would prove nothing"
        );
        assert!(expected.cars.iter().all(|c| !c.mesh_digest.is_empty()));
        expected.check(&mut report);
        assert!(report.all_converged, "{:?}", report.problems);
        // And a state that differs is caught.
        let mut wrong = expected.clone();
        wrong.cars[0].state_digest = "0000000000000000".into();
        wrong.check(&mut report);
        assert_eq!(
            failed_with(&report, "car 0 state"),
            2,
            "{:?}",
            report.problems
        );
    })
    .await
    .unwrap();
}
