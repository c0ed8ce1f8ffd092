//! End to end, issue 8 (Deliver 1, 4 and 9): the AI's duty cycle crashes
//! cars, rests longer than the ack window, and crashes them again; a bot
//! connected throughout and a late joiner that joined during the long rest
//! both end with exactly the server's stop line, and never hold a state
//! older than one the server has sent them for more than a second.

#![allow(clippy::unwrap_used)]

use crumple_client::{run_swarm, Expected, SwarmConfig};
use crumple_server::config::AiDuty;
use crumple_shared::session::SessionParams;
use crumple_tests::{pin_of, test_args, TEST_TIMEOUT};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_rehit_after_a_rest_longer_than_the_ack_window_and_a_late_join_during_it() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let mut args = test_args();
        // At 120 Hz the ack window (600 ticks) is 5 s; the AI rests 5.5 s.
        args.tick_hz = 120;
        args.cars = 8;
        args.ai_duty = Some(AiDuty {
            drive_s: 3.0,
            rest_s: 5.5,
        });
        args.ai_seconds = 11.5;
        args.max_ticks = 15 * 120;
        let window_s = SessionParams::default().keyframe_after_ticks as f64 / 120.0;
        assert!(window_s < 5.5);
        let server = crumple_server::start(args).await.unwrap();
        let cfg = SwarmConfig {
            server: server.local_addr,
            pin: pin_of(&server),
            token: String::new(),
            bots: 1,
            seconds: 14.5,
            late_join_after: Some(5.0),
            impair: None,
            seed: 9,
            // The bots never drive: the AI's crashes are the test.
            settle_s: 14.5,
            normals: false,
            assets: None,
        };
        let mut report = run_swarm(cfg).await.unwrap();
        let summary = server.wait().await;
        let expected = Expected::parse(&summary.stopped.line()).unwrap();
        let rehit = expected
            .cars
            .iter()
            .filter(|c| c.last_changed_tick > 8 * 120 + 60)
            .count();
        println!("{}", summary.stopped.line());
        assert!(
            rehit > 0,
            "no car was hit after the long rest: the test proves nothing"
        );
        expected.check(&mut report);
        assert!(report.all_converged, "{:?}", report.problems);
        let staleness: Vec<f64> = report.bots.iter().map(|b| b.max_staleness_s).collect();
        println!("max_staleness_s per bot {staleness:?}");
        assert!(staleness.iter().all(|&s| s <= 1.0), "{staleness:?}");
    })
    .await
    .unwrap();
}
