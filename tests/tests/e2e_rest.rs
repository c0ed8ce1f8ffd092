//! End to end, issue 8 (Deliver 2): in the arena, once the AI stops driving
//! and the cars come to rest, their quantised damage stops changing within
//! 2 s (so the damage stream falls to nothing).

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use crumple_tests::{test_args, TEST_TIMEOUT};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_the_arena_at_rest_stops_changing() {
    tokio::time::timeout(TEST_TIMEOUT, async {
        let mut args = test_args();
        args.cars = 6;
        args.ai_seconds = 3.0;
        args.max_ticks = 10 * 60;
        let server = crumple_server::start(args).await.unwrap();
        let mut changes_after = Vec::new();
        let mut last = 0;
        while !server.is_finished() {
            let r = server.reference();
            if r.last_change_tick != last {
                last = r.last_change_tick;
                changes_after.push(last);
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let r = server.reference();
        println!("last change at tick {} of {}", r.last_change_tick, r.tick);
        assert!(r.last_change_tick > 0, "nothing was damaged");
        // Braking from AI speeds takes about 2 s; then at most 2 s of settling.
        assert!(
            r.last_change_tick <= (3 + 2 + 2) * 60,
            "damage still changed at tick {} (AI stopped at tick 180); changes seen at {:?}",
            r.last_change_tick,
            changes_after.iter().rev().take(10).collect::<Vec<_>>()
        );
        server.shutdown().await;
    })
    .await
    .unwrap();
}
