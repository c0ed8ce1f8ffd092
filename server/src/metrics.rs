//! Prometheus metrics: what the tick loop measures ([`Telemetry`]), a copy
//! of it published every tick, and a small HTTP endpoint that renders it in
//! the Prometheus text exposition format (`--metrics-bind ADDR`, path
//! `/metrics`).
//!
//! What it does not do: no push, no TLS on the endpoint (bind it to a
//! private address), no HTTP beyond `GET` with a bounded request head.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpListener;
use tracing::debug;

use crumple_shared::session::SharedDeltaStats;
use crumple_shared::wire::DisconnectReason;

use crate::admission::{AdmissionSizes, Refusal};
use crate::server::{PHASES, PHASE_NAMES};

/// Upper bounds of the tick time histogram buckets, seconds.
pub const TICK_BUCKETS_S: [f64; 12] = [
    0.000_01, 0.000_05, 0.000_1, 0.000_25, 0.000_5, 0.001, 0.002_5, 0.005, 0.01, 0.016_7, 0.025,
    0.05,
];

/// A fixed-bucket histogram of durations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Histogram {
    /// Observations per bucket (not cumulative); the last one is `+Inf`.
    pub counts: [u64; TICK_BUCKETS_S.len() + 1],
    /// Sum of the observations, seconds.
    pub sum_s: f64,
}

impl Histogram {
    /// Adds one observation of `ns` nanoseconds.
    pub fn observe_ns(&mut self, ns: u64) {
        let s = ns as f64 * 1e-9;
        let i = TICK_BUCKETS_S
            .iter()
            .position(|b| s <= *b)
            .unwrap_or(TICK_BUCKETS_S.len());
        if let Some(c) = self.counts.get_mut(i) {
            *c += 1;
        }
        self.sum_s += s;
    }

    /// Observations in all.
    pub fn count(&self) -> u64 {
        self.counts.iter().sum()
    }
}

/// Bytes sent to clients, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BytesByKind {
    /// Damage deltas.
    pub damage: u64,
    /// Transforms.
    pub transform: u64,
    /// Keyframes.
    pub keyframe: u64,
    /// Everything else.
    pub other: u64,
}

/// One connected, authenticated client.
#[derive(Clone, Debug, PartialEq)]
pub struct ClientMetric {
    /// Connection id.
    pub conn: u32,
    /// The token subject (`anon-<conn>` on an open server).
    pub subject: String,
    /// Seconds since its last datagram arrived.
    pub staleness_s: f64,
}

/// Everything the endpoint shows, as of one tick.
#[derive(Clone, Debug, Default)]
pub struct Telemetry {
    /// The tick.
    pub tick: u64,
    /// Tick time per phase ([`PHASE_NAMES`]) and, last, the whole tick.
    pub tick_time: [Histogram; PHASES + 1],
    /// Ticks that took longer than the tick period.
    pub overruns: u64,
    /// Authenticated sessions.
    pub clients: u32,
    /// Connections in the handshake (no hello accepted yet).
    pub pending: u32,
    /// Cars whose deformation is awake.
    pub cars_awake: u32,
    /// Cars whose deformation is asleep.
    pub cars_asleep: u32,
    /// Bytes sent, by kind (closed sessions included).
    pub bytes_sent: BytesByKind,
    /// Datagrams the transport would not take (too large or connection gone).
    pub datagrams_dropped: u64,
    /// Damage deltas encoded, and handed to a client already encoded for
    /// another with the same baseline.
    pub damage_deltas: SharedDeltaStats,
    /// Sessions closed, by reason ([`DisconnectReason::ALL`] order).
    pub closed: [u64; DisconnectReason::ALL.len()],
    /// Connections refused before the handshake, by [`Refusal::ALL`] order.
    pub refused: [u64; 3],
    /// Sessions accepted.
    pub accepted: u64,
    /// Log lines suppressed by the rate limits.
    pub log_lines_suppressed: u64,
    /// Every authenticated client.
    pub per_client: Vec<ClientMetric>,
}

impl Telemetry {
    /// Takes the admission counts.
    pub fn set_admission(&mut self, a: &AdmissionSizes) {
        self.pending = a.pending;
        self.refused = a.refused;
    }

    /// The Prometheus text exposition of these metrics.
    pub fn render(&self) -> String {
        let mut o = String::with_capacity(4096);
        let _ = self.render_into(&mut o);
        o
    }

    fn render_into(&self, o: &mut String) -> std::fmt::Result {
        writeln!(o, "# HELP crumple_tick Server tick number.")?;
        writeln!(o, "# TYPE crumple_tick gauge")?;
        writeln!(o, "crumple_tick {}", self.tick)?;
        writeln!(
            o,
            "# HELP crumple_tick_seconds Tick time by phase (phase=\"total\": the whole tick)."
        )?;
        writeln!(o, "# TYPE crumple_tick_seconds histogram")?;
        let names = PHASE_NAMES.iter().copied().chain(std::iter::once("total"));
        for (name, h) in names.zip(self.tick_time.iter()) {
            let mut cum = 0;
            for (b, c) in TICK_BUCKETS_S.iter().zip(h.counts) {
                cum += c;
                writeln!(
                    o,
                    "crumple_tick_seconds_bucket{{phase=\"{name}\",le=\"{b}\"}} {cum}"
                )?;
            }
            writeln!(
                o,
                "crumple_tick_seconds_bucket{{phase=\"{name}\",le=\"+Inf\"}} {}",
                h.count()
            )?;
            writeln!(
                o,
                "crumple_tick_seconds_sum{{phase=\"{name}\"}} {}",
                h.sum_s
            )?;
            writeln!(
                o,
                "crumple_tick_seconds_count{{phase=\"{name}\"}} {}",
                h.count()
            )?;
        }
        counter(
            o,
            "crumple_tick_overruns_total",
            "Ticks longer than the tick period.",
            self.overruns,
        )?;
        gauge(
            o,
            "crumple_clients",
            "Authenticated sessions.",
            self.clients,
        )?;
        gauge(
            o,
            "crumple_pending_connections",
            "Connections without an accepted hello.",
            self.pending,
        )?;
        writeln!(o, "# HELP crumple_cars Cars by deformation state.")?;
        writeln!(o, "# TYPE crumple_cars gauge")?;
        writeln!(o, "crumple_cars{{state=\"awake\"}} {}", self.cars_awake)?;
        writeln!(o, "crumple_cars{{state=\"asleep\"}} {}", self.cars_asleep)?;
        writeln!(
            o,
            "# HELP crumple_bytes_sent_total Bytes sent to clients, by kind."
        )?;
        writeln!(o, "# TYPE crumple_bytes_sent_total counter")?;
        let b = self.bytes_sent;
        for (kind, v) in [
            ("damage", b.damage),
            ("transform", b.transform),
            ("keyframe", b.keyframe),
            ("other", b.other),
        ] {
            writeln!(o, "crumple_bytes_sent_total{{kind=\"{kind}\"}} {v}")?;
        }
        counter(
            o,
            "crumple_datagrams_dropped_total",
            "Datagrams the transport refused.",
            self.datagrams_dropped,
        )?;
        writeln!(
            o,
            "# HELP crumple_damage_deltas_total Damage deltas encoded, or shared between clients with the same baseline."
        )?;
        writeln!(o, "# TYPE crumple_damage_deltas_total counter")?;
        let d = self.damage_deltas;
        for (how, n) in [("encoded", d.encoded), ("shared", d.shared)] {
            writeln!(o, "crumple_damage_deltas_total{{how=\"{how}\"}} {n}")?;
        }
        writeln!(
            o,
            "# HELP crumple_sessions_closed_total Sessions closed, by reason."
        )?;
        writeln!(o, "# TYPE crumple_sessions_closed_total counter")?;
        for (r, n) in DisconnectReason::ALL.iter().zip(self.closed) {
            writeln!(
                o,
                "crumple_sessions_closed_total{{reason=\"{}\"}} {n}",
                reason_label(*r)
            )?;
        }
        writeln!(
            o,
            "# HELP crumple_connections_refused_total Connections refused before the handshake."
        )?;
        writeln!(o, "# TYPE crumple_connections_refused_total counter")?;
        for (r, n) in Refusal::ALL.iter().zip(self.refused) {
            writeln!(
                o,
                "crumple_connections_refused_total{{reason=\"{}\"}} {n}",
                r.label()
            )?;
        }
        counter(
            o,
            "crumple_sessions_accepted_total",
            "Sessions accepted.",
            self.accepted,
        )?;
        counter(
            o,
            "crumple_log_lines_suppressed_total",
            "Log lines dropped by the rate limits.",
            self.log_lines_suppressed,
        )?;
        writeln!(
            o,
            "# HELP crumple_client_staleness_seconds Seconds since a client's last datagram."
        )?;
        writeln!(o, "# TYPE crumple_client_staleness_seconds gauge")?;
        for c in &self.per_client {
            writeln!(
                o,
                "crumple_client_staleness_seconds{{conn=\"{}\",subject=\"{}\"}} {:.3}",
                c.conn, c.subject, c.staleness_s
            )?;
        }
        Ok(())
    }
}

fn gauge(o: &mut String, name: &str, help: &str, v: impl std::fmt::Display) -> std::fmt::Result {
    writeln!(o, "# HELP {name} {help}")?;
    writeln!(o, "# TYPE {name} gauge")?;
    writeln!(o, "{name} {v}")
}

fn counter(o: &mut String, name: &str, help: &str, v: u64) -> std::fmt::Result {
    writeln!(o, "# HELP {name} {help}")?;
    writeln!(o, "# TYPE {name} counter")?;
    writeln!(o, "{name} {v}")
}

/// The snake-case label of a close reason.
pub fn reason_label(r: DisconnectReason) -> &'static str {
    match r {
        DisconnectReason::Shutdown => "shutdown",
        DisconnectReason::ClientLeft => "client_left",
        DisconnectReason::ServerFull => "server_full",
        DisconnectReason::BadToken => "bad_token",
        DisconnectReason::ProtocolVersion => "protocol_version",
        DisconnectReason::Malformed => "malformed",
        DisconnectReason::UnknownKind => "unknown_kind",
        DisconnectReason::TooLarge => "too_large",
        DisconnectReason::NotYourCar => "not_your_car",
        DisconnectReason::BadInput => "bad_input",
        DisconnectReason::OutOfOrder => "out_of_order",
        DisconnectReason::Flooding => "flooding",
        DisconnectReason::Timeout => "timeout",
        DisconnectReason::DuplicateIdentity => "duplicate_identity",
        DisconnectReason::AckTimeout => "ack_timeout",
    }
}

/// Where the tick loop puts the newest [`Telemetry`] for the endpoint.
pub type Published = Arc<Mutex<Telemetry>>;

/// Longest request head read, bytes.
const MAX_REQUEST: usize = 4096;

/// Serves `GET /metrics` (any other path: 404) until the listener fails.
pub async fn serve(listener: TcpListener, published: Published) {
    loop {
        let Ok((mut stream, peer)) = listener.accept().await else {
            return;
        };
        let published = published.clone();
        tokio::spawn(async move {
            let mut buf = Vec::with_capacity(512);
            let mut chunk = [0u8; 512];
            let read = tokio::time::timeout(Duration::from_secs(5), async {
                while !buf.windows(4).any(|w| w == b"\r\n\r\n") && buf.len() < MAX_REQUEST {
                    match stream.read(&mut chunk).await {
                        Ok(0) | Err(_) => return false,
                        Ok(n) => buf.extend_from_slice(chunk.get(..n).unwrap_or_default()),
                    }
                }
                true
            })
            .await;
            if !matches!(read, Ok(true)) {
                debug!(%peer, "metrics: incomplete request");
                return;
            }
            let line = buf.split(|b| *b == b'\r').next().unwrap_or_default();
            let ok = line.starts_with(b"GET /metrics ") || line.starts_with(b"GET /metrics?");
            let response = if ok {
                let body = published
                    .lock()
                    .map(|t| t.render())
                    .unwrap_or_else(|e| e.into_inner().render());
                format!(
                    "HTTP/1.1 200 OK\r\nContent-Type: text/plain; version=0.0.4\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                    body.len()
                )
            } else {
                "HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
                    .to_owned()
            };
            let _ = stream.write_all(response.as_bytes()).await;
            let _ = stream.shutdown().await;
        });
    }
}

/// Parses Prometheus text into `series -> value` (`name{labels}` as written);
/// comments skipped. For tests and tools.
pub fn parse_text(text: &str) -> Result<BTreeMap<String, f64>, String> {
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (series, value) = line
            .rsplit_once(' ')
            .ok_or_else(|| format!("line {}: no value: {line:?}", i + 1))?;
        let v: f64 = value
            .parse()
            .map_err(|e| format!("line {}: {value:?}: {e}", i + 1))?;
        if out.insert(series.to_owned(), v).is_some() {
            return Err(format!("line {}: {series} twice", i + 1));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn metrics_histogram_buckets_and_render_parse() {
        let mut t = Telemetry::default();
        t.tick_time[0].observe_ns(5_000); // 5 us: first bucket
        t.tick_time[0].observe_ns(2_000_000); // 2 ms: the 2.5 ms bucket
        t.tick_time[0].observe_ns(1_000_000_000); // 1 s: +Inf
        t.closed[DisconnectReason::Timeout.code() as usize - 1] = 7;
        t.per_client.push(ClientMetric {
            conn: 3,
            subject: "ann".into(),
            staleness_s: 0.25,
        });
        let m = parse_text(&t.render()).unwrap();
        let b =
            |le: &str| m[&format!("crumple_tick_seconds_bucket{{phase=\"network\",le=\"{le}\"}}")];
        assert_eq!(b("0.00001"), 1.0);
        assert_eq!(b("0.001"), 1.0);
        assert_eq!(b("0.0025"), 2.0);
        assert_eq!(b("0.05"), 2.0);
        assert_eq!(b("+Inf"), 3.0);
        assert_eq!(m["crumple_sessions_closed_total{reason=\"timeout\"}"], 7.0);
        assert_eq!(
            m["crumple_client_staleness_seconds{conn=\"3\",subject=\"ann\"}"],
            0.25
        );
    }
}
