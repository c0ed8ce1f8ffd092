//! The impair relay over real UDP on 127.0.0.1: seeded fates, counts that
//! add up, loopback only.

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use crumple_client::impair::{ImpairConfig, Relay};
use tokio::net::UdpSocket;

/// Sends `n` numbered datagrams through a relay to an echo-less sink and
/// returns (relay stats, datagrams the sink got, in arrival order).
async fn run(cfg: ImpairConfig, n: u32) -> (crumple_client::impair::RelayStats, Vec<u32>) {
    let sink = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let relay = Relay::start(sink.local_addr().unwrap(), cfg).await.unwrap();
    // Read while sending, so the sink's socket buffer never overflows.
    let reader = tokio::spawn(async move {
        let mut got = Vec::new();
        let mut buf = [0u8; 16];
        while let Ok(Ok(len)) =
            tokio::time::timeout(Duration::from_millis(300), sink.recv(&mut buf)).await
        {
            if len == 4 {
                got.push(u32::from_le_bytes([buf[0], buf[1], buf[2], buf[3]]));
            }
        }
        got
    });
    let client = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    client.connect(relay.local_addr()).await.unwrap();
    for i in 0..n {
        client.send(&i.to_le_bytes()).await.unwrap();
        if i % 20 == 0 {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }
    let got = reader.await.unwrap();
    (relay.stats(), got)
}

#[tokio::test]
async fn relay_counts_add_up_and_are_seeded() {
    tokio::time::timeout(Duration::from_secs(20), async {
        let cfg: ImpairConfig = "loss=0.2,reorder=0.1,duplicate=0.1,seed=7".parse().unwrap();
        let (a, got) = run(cfg, 1000).await;
        assert_eq!(a.flows, 1);
        assert_eq!(a.up.packets, 1000);
        assert_eq!(a.up.sent, a.up.packets - a.up.dropped + a.up.duplicated);
        assert_eq!(
            got.len() as u64,
            a.up.sent,
            "every datagram sent arrives on loopback"
        );
        assert!((150..250).contains(&a.up.dropped), "{a:?}");
        assert!(a.up.duplicated > 40 && a.up.reordered > 40, "{a:?}");
        assert!(
            got.windows(2).any(|w| w[1] < w[0]),
            "some arrive out of order"
        );
        // Same seed, same fates.
        let (b, _) = run(cfg, 1000).await;
        assert_eq!(a.up, b.up);
        let (c, _) = run(ImpairConfig { seed: 8, ..cfg }, 1000).await;
        assert_ne!(a.up, c.up);
    })
    .await
    .unwrap();
}

#[tokio::test]
async fn relay_refuses_non_loopback_targets() {
    let cfg = ImpairConfig::default();
    assert!(Relay::start("192.0.2.1:4433".parse().unwrap(), cfg)
        .await
        .is_err());
}
