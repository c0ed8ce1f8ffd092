//! Command-line and environment configuration of the server.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::Parser;

/// `crumple-server` flags; every flag also reads a `CRUMPLE_*` variable.
#[derive(Clone, Debug, Parser, PartialEq)]
#[command(
    name = "crumple-server",
    version,
    about = "Authoritative crumple vehicle-damage server (QUIC)"
)]
pub struct ServerArgs {
    /// UDP address to listen on (port 0 picks a free port; the JSON line says which).
    #[arg(long, env = "CRUMPLE_BIND", default_value = "127.0.0.1:4433")]
    pub bind: SocketAddr,
    /// Simulation ticks per second.
    #[arg(long, env = "CRUMPLE_TICK_HZ", default_value_t = 60, value_parser = clap::value_parser!(u32).range(1..=240))]
    pub tick_hz: u32,
    /// Most clients connected at once; more are refused with a reason.
    #[arg(long, env = "CRUMPLE_MAX_CLIENTS", default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub max_clients: u32,
    /// Cars in the arena (the AI drives those that no client drives).
    #[arg(long, env = "CRUMPLE_CARS", default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub cars: u32,
    /// A car file (description `*.car.toml`, Trigger Rally `.vehicle` file or
    /// mesh); repeatable, cars are assigned to the arena's slots in turn.
    /// Default: the embedded car.
    #[arg(long = "car", env = "CRUMPLE_CAR", value_delimiter = ',')]
    pub car_files: Vec<PathBuf>,
    /// Control points per car (level of detail).
    #[arg(long, env = "CRUMPLE_CONTROL_POINTS", default_value_t = 60, value_parser = clap::value_parser!(u32).range(8..=4096))]
    pub control_points: u32,
    /// Certificate chain, PEM (with `--key`); without it a self-signed one is generated.
    #[arg(long, env = "CRUMPLE_CERT", requires = "key")]
    pub cert: Option<PathBuf>,
    /// Private key, PEM (with `--cert`).
    #[arg(long, env = "CRUMPLE_KEY", requires = "cert")]
    pub key: Option<PathBuf>,
    /// Directory to write the generated certificate, key and `cert.sha256` into.
    #[arg(long, env = "CRUMPLE_CERT_OUT")]
    pub cert_out: Option<PathBuf>,
    /// When set, clients must present a token signed with this secret.
    #[arg(long, env = "CRUMPLE_TOKEN_SECRET", hide_env_values = true)]
    pub token_secret: Option<String>,
    /// Log filter for stderr (tracing EnvFilter syntax, e.g. `info` or `crumple_server=debug`).
    #[arg(long, env = "CRUMPLE_LOG", default_value = "info")]
    pub log: String,
    /// Seed of the built-in AI.
    #[arg(long, env = "CRUMPLE_SEED", default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many ticks (0: run until SIGINT/SIGTERM).
    #[arg(long, env = "CRUMPLE_MAX_TICKS", default_value_t = 0)]
    pub max_ticks: u64,
    /// The built-in AI drives for this long, then brakes (0: forever); for
    /// tests and measurements at rest.
    #[arg(long, env = "CRUMPLE_AI_SECONDS", default_value_t = 0.0)]
    pub ai_seconds: f64,
    /// AI duty cycle `DRIVE_S,REST_S`: the built-in AI drives DRIVE_S
    /// seconds, then brakes and rests REST_S seconds, repeating (long rests
    /// and re-hits on demand; within `--ai-seconds` when both are given).
    #[arg(long, env = "CRUMPLE_AI_DUTY", value_parser = parse_duty)]
    pub ai_duty: Option<AiDuty>,
    /// Seconds between metrics log lines.
    #[arg(long, env = "CRUMPLE_METRICS_EVERY_S", default_value_t = 10)]
    pub metrics_every_s: u32,
    /// Downstream budget per client for damage and transform datagrams,
    /// kbit/s (the cars that matter most to a client go first).
    #[arg(long, env = "CRUMPLE_BUDGET_KBIT", default_value_t = 256, value_parser = clap::value_parser!(u32).range(8..=100_000))]
    pub budget_kbit: u32,
    /// A client that leaves state unacknowledged this long, s, is dropped.
    #[arg(long, env = "CRUMPLE_ACK_TIMEOUT_S", default_value_t = 10.0)]
    pub ack_timeout_s: f64,
}

/// The AI's duty cycle (`--ai-duty`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AiDuty {
    /// Seconds of driving per cycle.
    pub drive_s: f64,
    /// Seconds of rest per cycle.
    pub rest_s: f64,
}

impl AiDuty {
    /// Whether the AI drives at `t_s` seconds into the run.
    pub fn drives_at(&self, t_s: f64) -> bool {
        t_s.rem_euclid(self.drive_s + self.rest_s) < self.drive_s
    }
}

fn parse_duty(s: &str) -> Result<AiDuty, String> {
    let (d, r) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: expected DRIVE_S,REST_S"))?;
    let num = |v: &str| -> Result<f64, String> {
        let x: f64 = v.trim().parse().map_err(|e| format!("{v:?}: {e}"))?;
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(format!("{v:?}: not a finite number of seconds >= 0"))
        }
    };
    let duty = AiDuty {
        drive_s: num(d)?,
        rest_s: num(r)?,
    };
    if duty.drive_s + duty.rest_s <= 0.0 {
        return Err("the cycle must be longer than 0 s".into());
    }
    Ok(duty)
}

impl ServerArgs {
    /// Defaults for an in-process server on a free loopback port (tests, tools).
    pub fn loopback() -> Self {
        Self::parse_from(["crumple-server", "--bind", "127.0.0.1:0"])
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn cli_defaults() {
        let a = ServerArgs::try_parse_from(["crumple-server"]).unwrap();
        assert_eq!(a.bind, "127.0.0.1:4433".parse().unwrap());
        assert_eq!(a.tick_hz, 60);
        assert_eq!(a.cars, 8);
        assert_eq!(a.control_points, 60);
        assert!(a.cert.is_none() && a.token_secret.is_none());
        assert!(a.car_files.is_empty());
    }

    #[test]
    fn car_flags_repeat() {
        let a = ServerArgs::try_parse_from([
            "crumple-server",
            "--car",
            "a.car.toml",
            "--car",
            "b.vehicle",
        ])
        .unwrap();
        assert_eq!(
            a.car_files,
            [PathBuf::from("a.car.toml"), PathBuf::from("b.vehicle")]
        );
    }

    #[test]
    fn cli_flags_parse() {
        let a = ServerArgs::try_parse_from([
            "crumple-server",
            "--bind",
            "0.0.0.0:0",
            "--tick-hz",
            "30",
            "--max-clients",
            "4",
            "--cars",
            "3",
            "--control-points",
            "24",
            "--cert-out",
            "/tmp/x",
            "--token-secret",
            "s3",
            "--log",
            "debug",
        ])
        .unwrap();
        assert_eq!(a.tick_hz, 30);
        assert_eq!(a.max_clients, 4);
        assert_eq!(a.cars, 3);
        assert_eq!(a.control_points, 24);
        assert_eq!(a.cert_out.as_deref(), Some(std::path::Path::new("/tmp/x")));
        assert_eq!(a.token_secret.as_deref(), Some("s3"));
    }

    #[test]
    fn ai_duty_cycles() {
        let a = ServerArgs::try_parse_from(["crumple-server", "--ai-duty", "3,12"]).unwrap();
        let d = a.ai_duty.unwrap();
        assert_eq!((d.drive_s, d.rest_s), (3.0, 12.0));
        assert!(d.drives_at(0.0) && d.drives_at(2.9) && !d.drives_at(3.0));
        assert!(!d.drives_at(14.9) && d.drives_at(15.0) && d.drives_at(17.5));
    }

    #[test]
    fn cli_rejects_bad_values() {
        for bad in [
            &["crumple-server", "--tick-hz", "0"][..],
            &["crumple-server", "--control-points", "3"],
            &["crumple-server", "--cars", "0"],
            &["crumple-server", "--bind", "nowhere"],
            &["crumple-server", "--cert", "c.pem"],
            &["crumple-server", "--ai-duty", "3"],
            &["crumple-server", "--ai-duty", "3,-1"],
            &["crumple-server", "--ai-duty", "inf,1"],
            &["crumple-server", "--ai-duty", "0,0"],
        ] {
            assert!(ServerArgs::try_parse_from(bad).is_err(), "{bad:?}");
        }
    }
}
