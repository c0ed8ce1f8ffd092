//! Command-line, environment and config-file configuration of the server.
//!
//! Precedence: a flag beats its `CRUMPLE_*` variable, which beats the
//! `--config FILE.toml` entry, which beats the default. The file's keys are
//! the long flag names (`tick-hz = 30`, or `tick_hz`); a flag without a
//! value is a boolean (`open = true`); a repeatable flag takes an array
//! (`car = ["a.car.toml", "b.vehicle"]`).

use std::ffi::OsString;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches, Parser, ValueEnum};

use crumple_shared::auth::{AuthError, Keyring};

/// What to do when a second session presents a token of a subject that
/// already has one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DuplicatePolicy {
    /// The new session replaces the old one (closed with `DuplicateIdentity`).
    Replace,
    /// The new session is refused with `DuplicateIdentity`.
    Refuse,
    /// Any number of sessions per subject (load tests whose bots share a token).
    Allow,
}

/// The format of log lines on stderr.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines; ANSI colours only when stderr is a terminal.
    Text,
    /// One JSON object per line.
    Json,
}

/// Why the configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The flags or variables do not parse (also `--help` and `--version`).
    #[error("{0}")]
    Cli(#[from] clap::Error),
    /// A file could not be read.
    #[error("reading {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The config file is not TOML.
    #[error("{path}: {message}")]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A config-file key that is no flag.
    #[error("{path}: unknown key {key:?} (keys are the long flag names)")]
    UnknownKey {
        /// The file.
        path: PathBuf,
        /// The key.
        key: String,
    },
    /// A config-file value of the wrong type.
    #[error("{path}: {key}: {message}")]
    BadValue {
        /// The file.
        path: PathBuf,
        /// The key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The token secrets are unusable.
    #[error("token secret from {from}: {source}")]
    Secret {
        /// Where the secrets came from.
        from: String,
        /// What is wrong.
        source: AuthError,
    },
}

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
    /// Token secrets (normally from the environment: a flag's value is
    /// visible to every user in `ps`): `SECRET`, or `KID:SECRET` entries
    /// separated by commas for rotation (tokens name their key id). When
    /// set, clients must present a token signed with one of them.
    #[arg(
        long,
        env = "CRUMPLE_TOKEN_SECRET",
        hide_env_values = true,
        hide = true
    )]
    pub token_secret: Option<String>,
    /// A file of token secrets, one `SECRET` or `KID:SECRET` per line (`#`
    /// comments); together with `CRUMPLE_TOKEN_SECRET` if both are set.
    #[arg(long, env = "CRUMPLE_TOKEN_SECRET_FILE")]
    pub token_secret_file: Option<PathBuf>,
    /// Serve without token secrets on a non-loopback address (anyone may
    /// connect). Without it such a server refuses to start.
    #[arg(long, env = "CRUMPLE_OPEN")]
    pub open: bool,
    /// A second session of a token subject that already has one: replace
    /// the old session, refuse the new one, or allow both.
    #[arg(long, env = "CRUMPLE_DUPLICATE_SUBJECT", value_enum, default_value_t = DuplicatePolicy::Replace)]
    pub duplicate_subject: DuplicatePolicy,
    /// Time from a connection's accept by which its handshake, stream and
    /// hello must be done and accepted, ms; it holds no slot until then.
    #[arg(long, env = "CRUMPLE_HELLO_DEADLINE_MS", default_value_t = 5000, value_parser = clap::value_parser!(u64).range(100..=60_000))]
    pub hello_deadline_ms: u64,
    /// Most connections in the handshake (no hello accepted yet) at once;
    /// more are refused before their handshake.
    #[arg(long, env = "CRUMPLE_MAX_HANDSHAKES", default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..=65_536))]
    pub max_handshakes: u32,
    /// Most connections in the handshake from one IP address.
    #[arg(long, env = "CRUMPLE_MAX_HANDSHAKES_PER_ADDR", default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=65_536))]
    pub max_handshakes_per_addr: u32,
    /// Log filter for stderr: comma-separated `LEVEL` or `TARGET=LEVEL`
    /// (levels off, error, warn, info, debug, trace).
    #[arg(long, env = "CRUMPLE_LOG", default_value = "info", value_parser = parse_log_filter)]
    pub log: String,
    /// Log line format on stderr.
    #[arg(long, env = "CRUMPLE_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Serve Prometheus metrics over HTTP on this address (`GET /metrics`).
    #[arg(long, env = "CRUMPLE_METRICS_BIND")]
    pub metrics_bind: Option<SocketAddr>,
    /// Report to the Agones SDK sidecar (Ready, Health, players, Shutdown).
    #[arg(long, env = "CRUMPLE_AGONES")]
    pub agones: bool,
    /// Port of the Agones SDK's REST gateway on 127.0.0.1 (Agones sets
    /// `AGONES_SDK_HTTP_PORT`).
    #[arg(long, env = "AGONES_SDK_HTTP_PORT", default_value_t = 9358)]
    pub agones_sdk_port: u16,
    /// Milliseconds between Agones Health calls.
    #[arg(long, env = "CRUMPLE_AGONES_HEALTH_MS", default_value_t = 2000, value_parser = clap::value_parser!(u64).range(100..=60_000))]
    pub agones_health_ms: u64,
    /// A TOML file with any of these flags (long names as keys); flags and
    /// `CRUMPLE_*` variables override it.
    #[arg(long, env = "CRUMPLE_CONFIG")]
    pub config: Option<PathBuf>,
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
    /// Threads for the world's deformation (independent islands of cars in
    /// parallel; the same results on any count). Default: every core.
    #[arg(long, env = "CRUMPLE_THREADS", value_parser = clap::value_parser!(u32).range(1..=256))]
    pub threads: Option<u32>,
    /// Downstream budget per client for damage and transform datagrams,
    /// kbit/s (the cars that matter most to a client go first).
    #[arg(long, env = "CRUMPLE_BUDGET_KBIT", default_value_t = 256, value_parser = clap::value_parser!(u32).range(8..=100_000))]
    pub budget_kbit: u32,
    /// A client that leaves state unacknowledged this long, s, is dropped.
    #[arg(long, env = "CRUMPLE_ACK_TIMEOUT_S", default_value_t = 10.0)]
    pub ack_timeout_s: f64,
}

impl ServerArgs {
    /// `--threads`, or every core the process may use.
    pub fn world_threads(&self) -> usize {
        self.threads.map_or_else(
            || std::thread::available_parallelism().map_or(1, |n| n.get()),
            |t| t as usize,
        )
    }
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

/// Levels a log directive may name.
const LEVELS: [&str; 6] = ["off", "error", "warn", "info", "debug", "trace"];

/// A log filter: comma-separated directives, each a level or
/// `TARGET=LEVEL` (a bare word that is no level, like `garbage`, is refused:
/// tracing would read it as a target at every level).
pub fn parse_log_filter(s: &str) -> Result<String, String> {
    let level = |l: &str| LEVELS.contains(&l.trim().to_ascii_lowercase().as_str());
    for d in s.split(',') {
        let d = d.trim();
        let ok = match d.rsplit_once('=') {
            Some((target, l)) => !target.trim().is_empty() && level(l),
            None => level(d),
        };
        if !ok {
            return Err(format!(
                "{d:?}: expected a level ({}) or TARGET=LEVEL",
                LEVELS.join(", ")
            ));
        }
    }
    tracing_subscriber::EnvFilter::try_new(s).map_err(|e| e.to_string())?;
    Ok(s.to_owned())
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

    /// Parses flags and `CRUMPLE_*` variables, and the `--config` file if
    /// one is named (see the module docs for the precedence).
    pub fn load<I, T>(argv: I) -> Result<Self, ConfigError>
    where
        I: IntoIterator<Item = T>,
        T: Into<OsString>,
    {
        let argv: Vec<OsString> = argv.into_iter().map(Into::into).collect();
        let cmd = Self::command();
        let m = cmd.clone().try_get_matches_from(&argv)?;
        let Some(path) = m.get_one::<PathBuf>("config").cloned() else {
            return Ok(Self::from_arg_matches(&m)?);
        };
        let mut merged: Vec<OsString> = argv.first().cloned().into_iter().collect();
        merged.extend(file_args(&cmd, &m, &path)?);
        merged.extend(argv.iter().skip(1).cloned());
        let m = cmd.try_get_matches_from(merged)?;
        Ok(Self::from_arg_matches(&m)?)
    }

    /// Whether the token secret was given as a flag (visible in `ps`).
    pub fn secret_on_command_line<I, T>(argv: I) -> bool
    where
        I: IntoIterator<Item = T>,
        T: Into<OsString> + Clone,
    {
        Self::command()
            .try_get_matches_from(argv)
            .ok()
            .and_then(|m| m.value_source("token_secret"))
            == Some(ValueSource::CommandLine)
    }

    /// The token secrets from `CRUMPLE_TOKEN_SECRET` (or the hidden flag)
    /// and `--token-secret-file`; `None` when neither is set (an open server).
    pub fn keyring(&self) -> Result<Option<Keyring>, ConfigError> {
        let mut text = String::new();
        if let Some(s) = &self.token_secret {
            if s.trim().is_empty() {
                return Err(ConfigError::Secret {
                    from: "CRUMPLE_TOKEN_SECRET".into(),
                    source: AuthError::EmptySecret,
                });
            }
            Keyring::parse(s).map_err(|source| ConfigError::Secret {
                from: "CRUMPLE_TOKEN_SECRET".into(),
                source,
            })?;
            text.push_str(s);
            text.push('\n');
        }
        if let Some(path) = &self.token_secret_file {
            let file = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
                path: path.clone(),
                source,
            })?;
            let from = path.display().to_string();
            Keyring::parse(&file).map_err(|source| ConfigError::Secret {
                from: from.clone(),
                source: match source {
                    AuthError::NoSecret => AuthError::EmptySecret,
                    e => e,
                },
            })?;
            text.push_str(&file);
        }
        if text.is_empty() {
            return Ok(None);
        }
        Keyring::parse(&text)
            .map(Some)
            .map_err(|source| ConfigError::Secret {
                from: "CRUMPLE_TOKEN_SECRET and --token-secret-file together".into(),
                source,
            })
    }
}

/// The flags a config file stands for, leaving out those already given on
/// the command line or by a variable.
fn file_args(
    cmd: &clap::Command,
    given: &clap::ArgMatches,
    path: &Path,
) -> Result<Vec<OsString>, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_owned(),
        source,
    })?;
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Toml {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
    let bad = |key: &str, message: &str| ConfigError::BadValue {
        path: path.to_owned(),
        key: key.to_owned(),
        message: message.to_owned(),
    };
    let mut out = Vec::new();
    for (key, value) in &table {
        let long = key.replace('_', "-");
        let Some(arg) = cmd
            .get_arguments()
            .find(|a| a.get_long() == Some(long.as_str()) && long != "config")
        else {
            return Err(ConfigError::UnknownKey {
                path: path.to_owned(),
                key: key.clone(),
            });
        };
        if matches!(
            given.value_source(arg.get_id().as_str()),
            Some(ValueSource::CommandLine | ValueSource::EnvVariable)
        ) {
            continue;
        }
        let flag = format!("--{long}");
        if !arg.get_action().takes_values() {
            match value {
                toml::Value::Boolean(true) => out.push(OsString::from(&flag)),
                toml::Value::Boolean(false) => {}
                _ => return Err(bad(key, "expected true or false")),
            }
            continue;
        }
        let items: Vec<&toml::Value> = match value {
            toml::Value::Array(a) => a.iter().collect(),
            v => vec![v],
        };
        for item in items {
            let v = match item {
                toml::Value::String(s) => s.clone(),
                toml::Value::Integer(i) => i.to_string(),
                toml::Value::Float(f) => f.to_string(),
                toml::Value::Boolean(b) => b.to_string(),
                _ => {
                    return Err(bad(
                        key,
                        "expected a string, number, boolean or an array of them",
                    ))
                }
            };
            out.push(OsString::from(&flag));
            out.push(OsString::from(v));
        }
    }
    Ok(out)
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
        assert_eq!(a.cert_out.as_deref(), Some(Path::new("/tmp/x")));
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
            &["crumple-server", "--log", "garbage"],
            &["crumple-server", "--log", "info,garbage"],
            &["crumple-server", "--log", "crumple_server=loud"],
            &["crumple-server", "--log-format", "xml"],
            &["crumple-server", "--duplicate-subject", "sometimes"],
            &["crumple-server", "--hello-deadline-ms", "0"],
        ] {
            assert!(ServerArgs::try_parse_from(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn log_filters_that_parse() {
        for ok in ["info", "off", "warn,crumple_server=debug", "quinn=WARN"] {
            assert_eq!(parse_log_filter(ok).as_deref(), Ok(ok));
        }
    }

    #[test]
    fn config_file_fills_what_flags_do_not_give() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("server.toml");
        std::fs::write(
            &path,
            "tick-hz = 30\nmax_clients = 5\ncar = [\"a.car.toml\", \"b.vehicle\"]\nopen = true\nai-duty = \"3,12\"\nlog-format = \"json\"\n",
        )
        .unwrap();
        let p = path.to_str().unwrap();
        let a = ServerArgs::load(["crumple-server", "--config", p, "--tick-hz", "20"]).unwrap();
        // The flag wins over the file; the file over the defaults.
        assert_eq!(a.tick_hz, 20);
        assert_eq!(a.max_clients, 5);
        assert!(a.open);
        assert_eq!(a.log_format, LogFormat::Json);
        assert_eq!(
            a.car_files,
            [PathBuf::from("a.car.toml"), PathBuf::from("b.vehicle")]
        );
        assert_eq!(a.ai_duty.unwrap().rest_s, 12.0);
        // Unknown keys, wrong types, broken TOML are errors that name the file.
        for (text, want) in [
            ("tick-hertz = 30\n", "unknown key"),
            ("open = 3\n", "expected true or false"),
            ("tick-hz = [[1]]\n", "expected a string"),
            ("tick-hz = \n", "server.toml"),
            ("tick-hz = 0\n", "tick-hz"),
        ] {
            std::fs::write(&path, text).unwrap();
            let e = ServerArgs::load(["crumple-server", "--config", p]).unwrap_err();
            assert!(e.to_string().contains(want), "{text:?}: {e}");
        }
        let e =
            ServerArgs::load(["crumple-server", "--config", "/nonexistent/x.toml"]).unwrap_err();
        assert!(matches!(e, ConfigError::Read { .. }), "{e}");
    }

    #[test]
    fn secrets_from_a_file_with_rotation_and_empty_ones_refused() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("secrets");
        std::fs::write(&file, "# keys\nk1:alpha\nk2:beta\n").unwrap();
        let mut a = ServerArgs::try_parse_from(["crumple-server"]).unwrap();
        a.token_secret = None;
        assert_eq!(a.keyring().unwrap(), None);
        a.token_secret_file = Some(file.clone());
        let ring = a.keyring().unwrap().unwrap();
        assert_eq!(ring.key_ids(), [Some("k1"), Some("k2")]);
        std::fs::write(&file, "\n").unwrap();
        assert!(matches!(
            a.keyring(),
            Err(ConfigError::Secret {
                source: AuthError::EmptySecret,
                ..
            })
        ));
        a.token_secret_file = None;
        a.token_secret = Some(String::new());
        assert!(matches!(
            a.keyring(),
            Err(ConfigError::Secret {
                source: AuthError::EmptySecret,
                ..
            })
        ));
        a.token_secret = Some("k9:".into());
        assert!(a.keyring().is_err());
        assert!(ServerArgs::secret_on_command_line([
            "crumple-server",
            "--token-secret",
            "x"
        ]));
        assert!(!ServerArgs::secret_on_command_line(["crumple-server"]));
    }
}
