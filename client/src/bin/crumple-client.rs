//! `crumple-client`: headless bots, token minting, a ping (health check),
//! and glTF snapshots of every car's damage (joined as a spectator).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use clap::{Args, Parser, Subcommand};
use tracing_subscriber::EnvFilter;

use crumple_client::impair::ImpairConfig;
use crumple_client::snapshot::{snapshot, SnapshotConfig};
use crumple_client::{run_swarm, Expected, Pin, SwarmConfig};
use crumple_shared::export::HeatRange;

#[derive(Debug, Parser)]
#[command(
    name = "crumple-client",
    version,
    about = "crumple thin client: bots, tokens, ping, snapshots"
)]
struct Cli {
    /// Log filter for stderr.
    #[arg(long, env = "CRUMPLE_LOG", default_value = "warn", global = true)]
    log: String,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run K headless bots against a server and write a JSON report.
    Bot(BotArgs),
    /// Mint a token for a server started with --token-secret.
    Token {
        /// The server's secret.
        #[arg(long, env = "CRUMPLE_TOKEN_SECRET", hide_env_values = true)]
        secret: String,
        /// Validity from now, s.
        #[arg(long, default_value_t = 3600)]
        ttl_s: u64,
        /// Who the token is for.
        #[arg(long, default_value = "bot")]
        subject: String,
    },
    /// Join a server and serve a live viewer of every car's damage to the
    /// browser (WebGL2 page with a heat map, an orbit camera, a car picker).
    View(ViewArgs),
    /// Join as a spectator and write every car's deformed mesh as glTF
    /// binary with a displacement heat map (OUT/car-<id>-<asset>.glb); the
    /// JSON report goes to stdout.
    Snapshot(SnapshotArgs),
    /// Complete a handshake with a server and exit 0 (the container health check).
    Ping {
        #[command(flatten)]
        target: Target,
    },
}

#[derive(Debug, Args)]
struct Target {
    /// Server address, `HOST:PORT` (a name is resolved once, first address wins).
    #[arg(long, env = "CRUMPLE_SERVER")]
    server: String,
    /// Hex SHA-256 of the server certificate.
    #[arg(long, env = "CRUMPLE_CERT_SHA256", conflicts_with_all = ["cert_sha256_file", "insecure"])]
    cert_sha256: Option<String>,
    /// A file holding the fingerprint (the server's `cert.sha256`).
    #[arg(long, env = "CRUMPLE_CERT_SHA256_FILE", conflicts_with = "insecure")]
    cert_sha256_file: Option<PathBuf>,
    /// Accept any server certificate (testing only).
    #[arg(long)]
    insecure: bool,
}

impl Target {
    async fn addr(&self) -> Result<SocketAddr, String> {
        if let Ok(a) = self.server.parse() {
            return Ok(a);
        }
        tokio::net::lookup_host(&self.server)
            .await
            .map_err(|e| format!("{}: {e}", self.server))?
            .next()
            .ok_or_else(|| format!("{}: no address", self.server))
    }

    fn pin(&self) -> Result<Pin, String> {
        if self.insecure {
            return Ok(Pin::Insecure);
        }
        let hex = match (&self.cert_sha256, &self.cert_sha256_file) {
            (Some(h), _) => h.clone(),
            (None, Some(f)) => {
                std::fs::read_to_string(f).map_err(|e| format!("{}: {e}", f.display()))?
            }
            (None, None) => {
                return Err(
                    "one of --cert-sha256, --cert-sha256-file or --insecure is required".into(),
                )
            }
        };
        Pin::from_hex(&hex).map_err(|e| e.to_string())
    }
}

#[derive(Debug, Args)]
struct BotArgs {
    #[command(flatten)]
    target: Target,
    /// Bots connected from the start.
    #[arg(long, default_value_t = 4)]
    bots: u32,
    /// Length of the run, s (a positive finite number).
    #[arg(long, default_value_t = 10.0, value_parser = positive_seconds)]
    seconds: f64,
    /// One more bot connects this many seconds in.
    #[arg(long, value_parser = positive_seconds)]
    late_join_after: Option<f64>,
    /// The server's stop line (`{"stopped":...}`, its saved stdout will do;
    /// waited for up to 60 s after the run): fail unless every bot's final
    /// state and mesh equal the server's.
    #[arg(long)]
    expect: Option<PathBuf>,
    /// Seeded lossy relay, e.g. loss=0.1,reorder=0.05,duplicate=0.02,seed=7 (loopback servers only).
    #[arg(long)]
    impair: Option<ImpairConfig>,
    /// Token presented by every bot.
    #[arg(
        long,
        env = "CRUMPLE_TOKEN",
        default_value = "",
        hide_env_values = true
    )]
    token: String,
    /// Seed of the bots' driving.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Bots stop driving this long before the end, s.
    #[arg(long, default_value_t = 2.0)]
    settle_s: f64,
    /// Keep vertex normals in the bots' meshes.
    #[arg(long)]
    normals: bool,
    /// Folder of local car assets (descriptions, `.vehicle` files, meshes,
    /// looked up by the server's asset names and checked against its mesh
    /// digests); cars not found there use the mesh the server sends.
    #[arg(long, env = "CRUMPLE_ASSETS")]
    assets: Option<PathBuf>,
    /// Where to write the JSON report (stdout when absent).
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct ViewArgs {
    #[command(flatten)]
    target: Target,
    /// Where to serve the page (HTTP, no TLS: keep it on loopback or a trusted LAN).
    #[arg(long, env = "CRUMPLE_VIEW_HTTP", default_value = "127.0.0.1:8080")]
    http: SocketAddr,
    /// Token presented to the server.
    #[arg(
        long,
        env = "CRUMPLE_TOKEN",
        default_value = "",
        hide_env_values = true
    )]
    token: String,
    /// Folder of local car assets (as for `bot --assets`).
    #[arg(long, env = "CRUMPLE_ASSETS")]
    assets: Option<PathBuf>,
    /// Car poses sent to pages per second.
    #[arg(long, default_value_t = crumple_client::view::feed::DEFAULT_POSE_HZ, value_parser = positive_hz)]
    pose_hz: f64,
    /// Mesh updates sent to pages per second (changes in between coalesce).
    #[arg(long, default_value_t = crumple_client::view::feed::DEFAULT_MESH_HZ, value_parser = positive_hz)]
    mesh_hz: f64,
}

#[derive(Debug, Args)]
struct SnapshotArgs {
    #[command(flatten)]
    target: Target,
    /// Folder for the .glb files (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Token to present.
    #[arg(
        long,
        env = "CRUMPLE_TOKEN",
        default_value = "",
        hide_env_values = true
    )]
    token: String,
    /// Folder of local car assets (as for `bot`).
    #[arg(long, env = "CRUMPLE_ASSETS")]
    assets: Option<PathBuf>,
    /// Longest wait for the welcome and every car's state, s.
    #[arg(long, default_value_t = 10.0, value_parser = positive_seconds)]
    timeout_s: f64,
    /// Top of the colour scale (red) for every car, m; default: each car's
    /// largest displacement.
    #[arg(long, value_name = "M")]
    heat_max_m: Option<f32>,
    /// Also write each car's control points (a second node, POINTS).
    #[arg(long)]
    control_points: bool,
}

/// How long `--expect` waits for the server's stop line after the run, s.
const EXPECT_WAIT_S: u64 = 60;

fn positive_seconds(s: &str) -> Result<f64, String> {
    let x: f64 = s.parse().map_err(|e| format!("{s:?}: {e}"))?;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(format!(
            "{s:?}: must be a positive finite number of seconds"
        ))
    }
}

fn positive_hz(s: &str) -> Result<f64, String> {
    let x: f64 = s.parse().map_err(|e| format!("{s:?}: {e}"))?;
    if x.is_finite() && x > 0.0 && x <= 120.0 {
        Ok(x)
    } else {
        Err(format!("{s:?}: must be a rate in (0, 120] per second"))
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = EnvFilter::try_new(&cli.log).unwrap_or_else(|_| EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match rt.block_on(run(cli.cmd)) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("crumple-client: {e}");
            ExitCode::FAILURE
        }
    }
}

async fn run(cmd: Cmd) -> Result<ExitCode, String> {
    match cmd {
        Cmd::Token {
            secret,
            ttl_s,
            subject,
        } => {
            let now = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_err(|e| e.to_string())?
                .as_secs();
            let t =
                crumple_shared::auth::mint(secret.as_bytes(), &subject, now.saturating_add(ttl_s))
                    .map_err(|e| e.to_string())?;
            println!("{t}");
            Ok(ExitCode::SUCCESS)
        }
        Cmd::View(a) => {
            let feed = crumple_client::view::FeedConfig {
                server: a.target.addr().await?,
                pin: a.target.pin()?,
                token: a.token,
                assets: a.assets,
                pose_hz: a.pose_hz,
                mesh_hz: a.mesh_hz,
            };
            let viewer = crumple_client::view::start(a.http, feed)
                .await
                .map_err(|e| e.to_string())?;
            println!("{}", serde_json::json!({ "viewer": viewer.url() }));
            let stop = viewer.stopper();
            tokio::spawn(async move {
                if tokio::signal::ctrl_c().await.is_ok() {
                    let _ = stop.send(true);
                }
            });
            match viewer.wait().await.map_err(|e| e.to_string())? {
                crumple_client::view::FeedEnd::Stopped => Ok(ExitCode::SUCCESS),
                end => Err(format!("viewer: {end:?}")),
            }
        }
        Cmd::Snapshot(a) => {
            let cfg = SnapshotConfig {
                server: a.target.addr().await?,
                pin: a.target.pin()?,
                token: a.token,
                out: a.out,
                assets: a.assets,
                timeout: Duration::from_secs_f64(a.timeout_s),
                heat: a.heat_max_m.map_or(HeatRange::Largest, HeatRange::Fixed),
                control_points: a.control_points,
            };
            let report = snapshot(&cfg).await.map_err(|e| e.to_string())?;
            let json = serde_json::to_string(&report).map_err(|e| e.to_string())?;
            println!("{json}");
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Ping { target } => {
            let pin = target.pin()?;
            let addr = target.addr().await?;
            let ep = crumple_client::client_endpoint(addr).map_err(|e| e.to_string())?;
            let conn = crumple_client::connect(&ep, addr, pin)
                .await
                .map_err(|e| e.to_string())?;
            conn.close(0u32.into(), b"ping");
            let _ = tokio::time::timeout(Duration::from_secs(1), ep.wait_idle()).await;
            println!("ok");
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Bot(a) => {
            let cfg = SwarmConfig {
                server: a.target.addr().await?,
                pin: a.target.pin()?,
                token: a.token,
                bots: a.bots,
                seconds: a.seconds,
                late_join_after: a.late_join_after,
                impair: a.impair,
                seed: a.seed,
                settle_s: a.settle_s,
                normals: a.normals,
                assets: a.assets,
            };
            let mut report = run_swarm(cfg).await.map_err(|e| e.to_string())?;
            if let Some(p) = &a.expect {
                // The server prints its stop line when it stops, which may be
                // after the bots: wait for it a while.
                let deadline = std::time::Instant::now() + Duration::from_secs(EXPECT_WAIT_S);
                let expected = loop {
                    let parsed = std::fs::read_to_string(p)
                        .map_err(|e| e.to_string())
                        .and_then(|t| Expected::parse(&t).map_err(|e| e.to_string()));
                    match parsed {
                        Ok(e) => break Ok(e),
                        Err(e) if std::time::Instant::now() >= deadline => break Err(e),
                        Err(_) => tokio::time::sleep(Duration::from_millis(200)).await,
                    }
                };
                match expected {
                    Ok(e) => e.check(&mut report),
                    // The report is still written; the run fails.
                    Err(e) => {
                        report.all_converged = false;
                        report
                            .problems
                            .push(format!("--expect {}: {e}", p.display()));
                    }
                }
            }
            let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
            match &a.report {
                Some(p) => std::fs::write(p, json).map_err(|e| format!("{}: {e}", p.display()))?,
                None => println!("{json}"),
            }
            eprintln!(
                "all_converged={} damage_bits/car/s={:.1} transform_bits/car/s={:.1}",
                report.all_converged,
                report.downstream_bits_per_car_second.damage,
                report.downstream_bits_per_car_second.transforms
            );
            Ok(if report.all_converged {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            })
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn seconds_must_be_positive_and_finite() {
        for bad in ["0", "-1", "nan", "inf", "-inf", "x", ""] {
            assert!(positive_seconds(bad).is_err(), "{bad:?}");
        }
        assert_eq!(positive_seconds("2.5").unwrap(), 2.5);
        for bad in ["0", "nan", "inf"] {
            let r = Cli::try_parse_from([
                "crumple-client",
                "bot",
                "--server",
                "x:1",
                "--insecure",
                "--seconds",
                bad,
            ]);
            assert!(r.is_err(), "--seconds {bad}");
        }
    }

    #[test]
    fn view_takes_its_flags() {
        let cli = Cli::try_parse_from([
            "crumple-client",
            "view",
            "--server",
            "127.0.0.1:4433",
            "--insecure",
            "--http",
            "127.0.0.1:0",
            "--pose-hz",
            "10",
        ])
        .unwrap();
        let Cmd::View(v) = cli.cmd else {
            panic!("not view")
        };
        assert_eq!(v.http, "127.0.0.1:0".parse::<SocketAddr>().unwrap());
        assert_eq!((v.pose_hz, v.mesh_hz), (10.0, 10.0));
        for bad in [
            &["--http", "nowhere"][..],
            &["--pose-hz", "0"],
            &["--mesh-hz", "nan"],
            &["--mesh-hz", "1000"],
        ] {
            let mut args = vec!["crumple-client", "view", "--server", "x:1", "--insecure"];
            args.extend_from_slice(bad);
            assert!(Cli::try_parse_from(args).is_err(), "{bad:?}");
        }
    }
}
