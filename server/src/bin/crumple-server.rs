//! `crumple-server`: runs the embedded arena and serves it over QUIC.
//!
//! A start that fails prints its reason on stderr whatever `--log` says
//! (`crumple-server: cannot start: ...`) and exits with status 1; flags
//! that do not parse exit with clap's status 2.

use std::process::ExitCode;

use tracing::{info, warn};

use crumple_server::config::ConfigError;
use crumple_server::ServerArgs;

fn main() -> ExitCode {
    let args = match ServerArgs::load(std::env::args_os()) {
        Ok(a) => a,
        Err(ConfigError::Cli(e)) => e.exit(),
        Err(e) => {
            eprintln!("crumple-server: cannot start: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = crumple_server::logging::init(&args.log, args.log_format) {
        eprintln!("crumple-server: cannot start: {e}");
        return ExitCode::FAILURE;
    }
    if ServerArgs::secret_on_command_line(std::env::args_os()) {
        warn!("--token-secret on the command line is visible to every user in `ps`; use CRUMPLE_TOKEN_SECRET or --token-secret-file");
    }
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("crumple-server: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    rt.block_on(run(args))
}

async fn run(args: ServerArgs) -> ExitCode {
    let server = match crumple_server::start(args).await {
        Ok(s) => s,
        Err(e) => {
            eprintln!("crumple-server: cannot start: {e}");
            return ExitCode::FAILURE;
        }
    };
    let line = serde_json::json!({
        "listening": server.local_addr.to_string(),
        "cert_sha256": server.cert_sha256,
        "metrics": server.metrics_addr.map(|a| a.to_string()),
    });
    println!("{line}");
    tokio::select! {
        _ = shutdown_signal() => {
            info!("signal received");
            let s = server.shutdown().await;
            info!(ticks = s.ticks, clients = s.clients_seen, "stopped");
            println!("{}", s.stopped.line());
        }
        s = wait(&server) => {
            info!(ticks = s, "stopped (max ticks)");
            let s = server.shutdown().await;
            println!("{}", s.stopped.line());
        }
    }
    ExitCode::SUCCESS
}

/// Resolves when the tick loop has ended by itself.
async fn wait(server: &crumple_server::ServerHandle) -> u64 {
    loop {
        if server.is_finished() {
            return server.reference().tick;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}

async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
