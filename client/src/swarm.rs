//! Many bots on one runtime (the load and convergence harness behind
//! `crumple-client bot`), optionally behind the seeded lossy relay, and
//! their joint report.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use serde::Serialize;
use tokio::sync::watch;

use crate::bot::{run_bot, BotConfig, BotCtl, BotReport};
use crate::impair::{ImpairConfig, ImpairError, Relay, RelayStats};
use crate::tls::Pin;

/// What a swarm does.
#[derive(Clone, Debug)]
pub struct SwarmConfig {
    /// The server.
    pub server: SocketAddr,
    /// Its certificate pin.
    pub pin: Pin,
    /// Token for every bot (empty: none).
    pub token: String,
    /// Bots that connect at the start.
    pub bots: u32,
    /// Length of the run, s.
    pub seconds: f64,
    /// One more bot connects this many seconds in.
    pub late_join_after: Option<f64>,
    /// Put the lossy relay between the bots and the server.
    pub impair: Option<ImpairConfig>,
    /// Seed of the bots' policies.
    pub seed: u64,
    /// Every bot stops driving this long before the end of the run, s
    /// (however late it connected).
    pub settle_s: f64,
    /// Keep vertex normals in the meshes.
    pub normals: bool,
    /// Folder of local car assets (`None`: built-in and received meshes).
    pub assets: Option<std::path::PathBuf>,
}

/// Downstream bits per car per second per receiver, by kind.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct BitsPerCarSecond {
    /// Damage deltas (datagrams).
    pub damage: f64,
    /// Transforms (datagrams).
    pub transforms: f64,
    /// Keyframes (stream; once per late joiner).
    pub keyframes: f64,
    /// All UDP bytes received (QUIC overhead included).
    pub total_udp: f64,
}

/// The swarm's report (written as JSON by `crumple-client bot --report`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct SwarmReport {
    /// Per bot.
    pub bots: Vec<BotReport>,
    /// Every bot was welcomed, saw cars, was not closed by the server, ended
    /// without error or failed check and holds, for every car, the same
    /// state digest and mesh digest as all others (and as the server's, with
    /// `--expect`).
    pub all_converged: bool,
    /// Cars seen (the most any bot saw).
    pub cars: u64,
    /// Length of the run, s.
    pub seconds: f64,
    /// Mean over bots.
    pub downstream_bits_per_car_second: BitsPerCarSecond,
    /// The relay's counts, when impaired.
    pub relay: Option<RelayStats>,
    /// Why not converged (empty when converged).
    pub problems: Vec<String>,
}

/// Runs the swarm to its end.
pub async fn run_swarm(cfg: SwarmConfig) -> Result<SwarmReport, ImpairError> {
    let relay = match cfg.impair {
        Some(i) => Some(Relay::start(cfg.server, i).await?),
        None => None,
    };
    let target = relay.as_ref().map_or(cfg.server, Relay::local_addr);
    let started = Instant::now();
    let (ctl_tx, ctl) = watch::channel(BotCtl::Run);
    let drive_for = Duration::from_secs_f64((cfg.seconds - cfg.settle_s).max(0.0));
    let bot = |i: u32, name: String| BotConfig {
        name,
        server: target,
        pin: cfg.pin,
        token: cfg.token.clone(),
        seed: cfg.seed.wrapping_mul(1000).wrapping_add(u64::from(i)),
        drive_for,
        normals: cfg.normals,
        assets: cfg.assets.clone(),
    };
    let mut tasks = Vec::new();
    for i in 0..cfg.bots {
        let c = bot(i, format!("bot-{i}"));
        tasks.push(tokio::spawn(run_bot(c, started, ctl.clone())));
    }
    if let Some(t) = cfg.late_join_after.filter(|t| *t < cfg.seconds) {
        tokio::time::sleep(Duration::from_secs_f64(t)).await;
        let c = bot(cfg.bots, "late-joiner".to_owned());
        tasks.push(tokio::spawn(run_bot(c, started, ctl.clone())));
    }
    let left = cfg.seconds - started.elapsed().as_secs_f64();
    if left > 0.0 {
        tokio::time::sleep(Duration::from_secs_f64(left)).await;
    }
    let _ = ctl_tx.send(BotCtl::Finish);
    let mut bots = Vec::new();
    let mut panicked = Vec::new();
    for (i, t) in tasks.into_iter().enumerate() {
        match t.await {
            Ok(r) => bots.push(r),
            Err(e) => panicked.push(format!("bot {i}: task failed: {e}")),
        }
    }
    let mut report = summarise(bots, cfg.seconds);
    if !panicked.is_empty() {
        report.all_converged = false;
        report.problems.extend(panicked);
    }
    report.relay = relay.as_ref().map(Relay::stats);
    Ok(report)
}

/// Convergence and bandwidth figures of finished bots.
pub fn summarise(bots: Vec<BotReport>, seconds: f64) -> SwarmReport {
    let mut problems = Vec::new();
    let cars = bots.iter().map(|b| b.cars_seen).max().unwrap_or(0);
    // Keyed by (state digest, mesh digest): a late joiner holds a car that
    // has not changed since at its keyframe's tick, the others at the tick
    // of the last change, with the same state.
    let mut states: BTreeMap<u32, BTreeMap<(String, String), Vec<String>>> = BTreeMap::new();
    for b in &bots {
        if let Some(e) = &b.error {
            problems.push(format!("{}: error {e}", b.name));
        }
        if b.digest_checks_failed > 0 {
            problems.push(format!(
                "{}: {} failed digest checks",
                b.name, b.digest_checks_failed
            ));
        }
        if b.client.is_none() {
            problems.push(format!(
                "{}: never welcomed (refused or no handshake)",
                b.name
            ));
        }
        if let Some(c) = &b.closed {
            problems.push(format!("{}: closed by the server: {c}", b.name));
        }
        if b.cars_seen == 0 {
            problems.push(format!("{}: saw no car", b.name));
        } else if b.cars_seen != cars {
            problems.push(format!("{}: saw {} of {cars} cars", b.name, b.cars_seen));
        }
        for (car, (_tick, digest)) in &b.final_state {
            let mesh = b.final_mesh.get(car).cloned().unwrap_or_default();
            states
                .entry(*car)
                .or_default()
                .entry((digest.clone(), mesh))
                .or_default()
                .push(b.name.clone());
        }
    }
    for (car, variants) in &states {
        if variants.len() > 1 {
            problems.push(format!("car {car}: bots disagree: {variants:?}"));
        }
    }
    if bots.is_empty() {
        problems.push("no bot finished".to_owned());
    }
    let mut bits = BitsPerCarSecond::default();
    let mut n = 0.0;
    for b in &bots {
        let denom = b.cars_seen as f64 * b.connected_s;
        if denom > 0.0 {
            bits.damage += b.damage_bytes as f64 * 8.0 / denom;
            bits.transforms += b.transform_bytes as f64 * 8.0 / denom;
            bits.keyframes += b.keyframe_bytes as f64 * 8.0 / denom;
            bits.total_udp += b.bytes_down as f64 * 8.0 / denom;
            n += 1.0;
        }
    }
    if n > 0.0 {
        bits.damage /= n;
        bits.transforms /= n;
        bits.keyframes /= n;
        bits.total_udp /= n;
    }
    SwarmReport {
        all_converged: problems.is_empty(),
        bots,
        cars,
        seconds,
        downstream_bits_per_car_second: bits,
        relay: None,
        problems,
    }
}
