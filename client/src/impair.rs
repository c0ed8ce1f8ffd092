//! A seeded lossy UDP relay for tests and bots: it sits between local
//! clients and a loopback server and drops, duplicates and reorders
//! datagrams with given probabilities.
//!
//! Each flow (client address) gets its own upstream socket and a generator
//! per direction, seeded from the relay seed, the flow's number and the
//! direction, so the fate of the n-th datagram of a flow is reproducible.
//! Only loopback servers are relayed.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crumple_shared::rng::SplitMix64;
use tokio::net::UdpSocket;
use tokio::task::JoinHandle;

/// Impairment probabilities and seed, e.g. `loss=0.1,reorder=0.05,duplicate=0.02,seed=7`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImpairConfig {
    /// Probability that a datagram is dropped.
    pub loss: f64,
    /// Probability that a delivered datagram is held back and sent late.
    pub reorder: f64,
    /// Probability that a delivered datagram is sent twice.
    pub duplicate: f64,
    /// Seed of every decision.
    pub seed: u64,
    /// How long a reordered datagram is held, ms.
    pub delay_ms: u64,
}

impl Default for ImpairConfig {
    fn default() -> Self {
        Self {
            loss: 0.0,
            reorder: 0.0,
            duplicate: 0.0,
            seed: 0,
            delay_ms: 15,
        }
    }
}

/// Why an impairment spec or the relay is invalid.
#[derive(Debug, thiserror::Error)]
pub enum ImpairError {
    /// A `key=value` item is not understood.
    #[error("bad impairment item {0:?} (expected loss=, reorder=, duplicate=, seed=, delay_ms=)")]
    BadItem(String),
    /// A probability outside 0..=1.
    #[error("probability {0} outside 0..=1")]
    BadProbability(f64),
    /// The server is not on a loopback address.
    #[error("the relay only forwards to loopback addresses, not {0}")]
    NotLoopback(SocketAddr),
    /// A socket could not be opened.
    #[error("relay socket: {0}")]
    Io(#[from] std::io::Error),
}

impl FromStr for ImpairConfig {
    type Err = ImpairError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut cfg = Self::default();
        for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
            let bad = || ImpairError::BadItem(item.to_owned());
            let (k, v) = item.split_once('=').ok_or_else(bad)?;
            let prob = |v: &str| -> Result<f64, ImpairError> {
                let p: f64 = v.parse().map_err(|_| bad())?;
                if (0.0..=1.0).contains(&p) {
                    Ok(p)
                } else {
                    Err(ImpairError::BadProbability(p))
                }
            };
            match k.trim() {
                "loss" => cfg.loss = prob(v)?,
                "reorder" => cfg.reorder = prob(v)?,
                "duplicate" => cfg.duplicate = prob(v)?,
                "seed" => cfg.seed = v.parse().map_err(|_| bad())?,
                "delay_ms" => cfg.delay_ms = v.parse().map_err(|_| bad())?,
                _ => return Err(bad()),
            }
        }
        Ok(cfg)
    }
}

/// What happens to one datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// Dropped.
    Drop,
    /// Delivered `copies` times (1 or 2), now or after the reorder delay.
    Deliver {
        /// 1, or 2 when duplicated.
        copies: u8,
        /// Held back (arrives after later datagrams).
        late: bool,
    },
}

/// The seeded decision maker of one direction of one flow.
#[derive(Clone, Debug)]
pub struct Impairer {
    state: SplitMix64,
    cfg: ImpairConfig,
}

impl Impairer {
    /// A generator for `cfg`, further keyed by `stream` (flow and direction).
    pub fn new(cfg: ImpairConfig, stream: u64) -> Self {
        Self {
            state: SplitMix64::new(cfg.seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03)),
            cfg,
        }
    }

    fn unit(&mut self) -> f64 {
        self.state.unit_f64()
    }

    /// The fate of the next datagram.
    pub fn fate(&mut self) -> Fate {
        // Always draw three numbers so one probability does not shift the others.
        let (l, d, r) = (self.unit(), self.unit(), self.unit());
        if l < self.cfg.loss {
            return Fate::Drop;
        }
        Fate::Deliver {
            copies: if d < self.cfg.duplicate { 2 } else { 1 },
            late: r < self.cfg.reorder,
        }
    }
}

/// Counts of one direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct DirStats {
    /// Datagrams that arrived at the relay.
    pub packets: u64,
    /// Dropped.
    pub dropped: u64,
    /// Sent twice.
    pub duplicated: u64,
    /// Held back.
    pub reordered: u64,
    /// Datagrams sent on (duplicates counted twice).
    pub sent: u64,
}

impl DirStats {
    fn count(&mut self, fate: Fate) {
        self.packets += 1;
        match fate {
            Fate::Drop => self.dropped += 1,
            Fate::Deliver { copies, late } => {
                self.duplicated += u64::from(copies == 2);
                self.reordered += u64::from(late);
                self.sent += u64::from(copies);
            }
        }
    }
}

/// Counts of both directions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RelayStats {
    /// Client to server.
    pub up: DirStats,
    /// Server to client.
    pub down: DirStats,
    /// Flows (client addresses) seen.
    pub flows: u64,
}

/// Most flows one relay serves.
const MAX_FLOWS: usize = 256;

/// A running relay; dropping it stops it.
#[derive(Debug)]
pub struct Relay {
    local: SocketAddr,
    stats: Arc<Mutex<RelayStats>>,
    blackout: Arc<AtomicBool>,
    task: JoinHandle<()>,
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl Relay {
    /// Starts a relay on `127.0.0.1:0` in front of the loopback `server`.
    pub async fn start(server: SocketAddr, cfg: ImpairConfig) -> Result<Self, ImpairError> {
        if !server.ip().is_loopback() {
            return Err(ImpairError::NotLoopback(server));
        }
        let front = Arc::new(UdpSocket::bind("127.0.0.1:0").await?);
        let local = front.local_addr()?;
        let stats = Arc::new(Mutex::new(RelayStats::default()));
        let blackout = Arc::new(AtomicBool::new(false));
        let task = tokio::spawn(run_front(
            front,
            server,
            cfg,
            stats.clone(),
            blackout.clone(),
        ));
        Ok(Self {
            local,
            stats,
            blackout,
            task,
        })
    }

    /// While on, every datagram of every flow in both directions is
    /// dropped (a path that goes dark; tests of drops and reconnects).
    pub fn set_blackout(&self, on: bool) {
        self.blackout.store(on, Ordering::Relaxed);
    }

    /// Where clients send to.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The counts so far.
    pub fn stats(&self) -> RelayStats {
        self.stats.lock().map(|s| *s).unwrap_or_default()
    }
}

fn count(stats: &Mutex<RelayStats>, f: impl FnOnce(&mut RelayStats)) {
    if let Ok(mut s) = stats.lock() {
        f(&mut s);
    }
}

/// Sends `bytes` to `to` (or on a connected socket when `to` is None) per `fate`.
fn deliver(
    sock: Arc<UdpSocket>,
    to: Option<SocketAddr>,
    bytes: Vec<u8>,
    fate: Fate,
    delay: Duration,
) {
    let Fate::Deliver { copies, late } = fate else {
        return;
    };
    let send = async move {
        for _ in 0..copies {
            let _ = match to {
                Some(addr) => sock.send_to(&bytes, addr).await,
                None => sock.send(&bytes).await,
            };
        }
    };
    if late {
        tokio::spawn(async move {
            tokio::time::sleep(delay).await;
            send.await;
        });
    } else {
        tokio::spawn(send);
    }
}

struct Flow {
    upstream: Arc<UdpSocket>,
    impair: Impairer,
    task: JoinHandle<()>,
}

impl Drop for Flow {
    fn drop(&mut self) {
        self.task.abort();
    }
}

async fn run_front(
    front: Arc<UdpSocket>,
    server: SocketAddr,
    cfg: ImpairConfig,
    stats: Arc<Mutex<RelayStats>>,
    blackout: Arc<AtomicBool>,
) {
    let delay = Duration::from_millis(cfg.delay_ms);
    let mut flows: BTreeMap<SocketAddr, Flow> = BTreeMap::new();
    let mut buf = vec![0u8; 65_536];
    loop {
        let Ok((n, from)) = front.recv_from(&mut buf).await else {
            continue;
        };
        if !flows.contains_key(&from) {
            if flows.len() >= MAX_FLOWS {
                continue;
            }
            let Ok(up) = UdpSocket::bind("127.0.0.1:0").await else {
                continue;
            };
            if up.connect(server).await.is_err() {
                continue;
            }
            let index = flows.len() as u64;
            let upstream = Arc::new(up);
            let task = tokio::spawn(run_back(
                upstream.clone(),
                front.clone(),
                from,
                Impairer::new(cfg, 2 * index + 1),
                stats.clone(),
                delay,
                blackout.clone(),
            ));
            count(&stats, |s| s.flows += 1);
            flows.insert(
                from,
                Flow {
                    upstream,
                    impair: Impairer::new(cfg, 2 * index),
                    task,
                },
            );
        }
        if let Some(flow) = flows.get_mut(&from) {
            let mut fate = flow.impair.fate();
            if blackout.load(Ordering::Relaxed) {
                fate = Fate::Drop;
            }
            count(&stats, |s| s.up.count(fate));
            deliver(flow.upstream.clone(), None, buf[..n].to_vec(), fate, delay);
        }
    }
}

async fn run_back(
    upstream: Arc<UdpSocket>,
    front: Arc<UdpSocket>,
    client: SocketAddr,
    mut impair: Impairer,
    stats: Arc<Mutex<RelayStats>>,
    delay: Duration,
    blackout: Arc<AtomicBool>,
) {
    let mut buf = vec![0u8; 65_536];
    loop {
        let Ok(n) = upstream.recv(&mut buf).await else {
            continue;
        };
        let mut fate = impair.fate();
        if blackout.load(Ordering::Relaxed) {
            fate = Fate::Drop;
        }
        count(&stats, |s| s.down.count(fate));
        deliver(front.clone(), Some(client), buf[..n].to_vec(), fate, delay);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn impair_spec_parses() {
        let c: ImpairConfig = "loss=0.1,reorder=0.05,duplicate=0.02,seed=7"
            .parse()
            .unwrap();
        assert_eq!(
            (c.loss, c.reorder, c.duplicate, c.seed),
            (0.1, 0.05, 0.02, 7)
        );
        assert!("loss=2".parse::<ImpairConfig>().is_err());
        assert!("lost=0.1".parse::<ImpairConfig>().is_err());
        assert!("loss".parse::<ImpairConfig>().is_err());
        assert_eq!("".parse::<ImpairConfig>().unwrap(), ImpairConfig::default());
    }

    #[test]
    fn impair_fates_are_seeded_and_near_their_rates() {
        let cfg: ImpairConfig = "loss=0.1,reorder=0.05,duplicate=0.02,seed=7"
            .parse()
            .unwrap();
        let run = |cfg| {
            let mut i = Impairer::new(cfg, 0);
            let mut s = DirStats::default();
            for _ in 0..100_000 {
                s.count(i.fate());
            }
            s
        };
        let a = run(cfg);
        assert_eq!(a, run(cfg), "same seed, same fates");
        let other = run(ImpairConfig { seed: 8, ..cfg });
        assert_ne!(a, other);
        assert!((9_000..11_000).contains(&a.dropped), "{a:?}");
        // Duplicates and reorders are drawn for delivered datagrams only.
        assert!((1_500..2_100).contains(&a.duplicated), "{a:?}");
        assert!((4_000..5_000).contains(&a.reordered), "{a:?}");
        assert_eq!(a.sent, a.packets - a.dropped + a.duplicated);
    }
}
