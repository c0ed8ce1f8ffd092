//! Issue 8, Deliver 7, end to end: a bot's path goes dark for 2.5 s; the
//! server drops it for not acknowledging (1 s limit here); the bot notices,
//! reconnects with backoff and converges again from a keyframe: its final
//! state and mesh digests equal the server's.

#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use crumple_client::bot::{run_bot, BotConfig, BotCtl};
use crumple_client::impair::{ImpairConfig, Relay};
use crumple_tests::{pin_of, reference_mesh_digest, test_args, TEST_TIMEOUT};
use tokio::sync::watch;
use tokio::time::sleep;

async fn dropped_and_back() {
    let mut args = test_args();
    args.cars = 3;
    args.ai_seconds = 3.0;
    args.ack_timeout_s = 1.0;
    let cp = args.control_points;
    let server = crumple_server::start(args).await.unwrap();
    let relay = Relay::start(server.local_addr, ImpairConfig::default())
        .await
        .unwrap();
    let (ctl, ctl_rx) = watch::channel(BotCtl::Run);
    let cfg = BotConfig {
        name: "bot".into(),
        server: relay.local_addr(),
        pin: pin_of(&server),
        token: String::new(),
        seed: 1,
        drive_for: Duration::from_secs(2),
        normals: false,
        assets: None,
    };
    let bot = tokio::spawn(run_bot(cfg, Instant::now(), ctl_rx));
    sleep(Duration::from_millis(1500)).await;
    relay.set_blackout(true);
    sleep(Duration::from_millis(2500)).await;
    relay.set_blackout(false);
    // Back on the path: the bot learns its connection is gone (a stateless
    // reset, at worst its 10 s idle timeout), reconnects, and the cars settle.
    sleep(Duration::from_secs(13)).await;
    let _ = ctl.send(BotCtl::Finish); // a bot that gave up has gone already
    let report = bot.await.unwrap();
    let reference = server.reference();
    println!(
        "reconnects {}, drops {:?}, handshake retries {}, keyframe bytes {}",
        report.reconnects, report.drops, report.handshake_retries, report.keyframe_bytes
    );
    assert!(report.reconnects >= 1, "never reconnected: {report:?}");
    assert_eq!(report.error, None);
    assert_eq!(report.closed, None);
    assert!(reference.last_change_tick > 0, "nothing was damaged");
    assert!(
        reference.tick >= reference.last_change_tick + 60,
        "compared within 1 s of the last change"
    );
    assert_eq!(report.final_state.len(), reference.cars.len());
    for (id, car) in reference.cars.iter().enumerate() {
        let id = id as u32;
        let (_, digest) = &report.final_state[&id];
        assert_eq!(digest, &car.digest.to_string(), "car {id} state");
        let mesh = reference_mesh_digest(cp, &car.points).unwrap().to_string();
        assert_eq!(report.final_mesh[&id], mesh, "car {id} mesh");
    }
    assert_eq!(report.digest_checks_failed, 0);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn e2e_a_dropped_bot_reconnects_and_converges() {
    tokio::time::timeout(TEST_TIMEOUT, dropped_and_back())
        .await
        .unwrap();
}
