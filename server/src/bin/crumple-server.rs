//! `crumple-server`: runs the embedded arena and serves it over QUIC.

use std::process::ExitCode;

use clap::Parser;
use tracing::{error, info};
use tracing_subscriber::EnvFilter;

use crumple_server::ServerArgs;

fn main() -> ExitCode {
    let args = ServerArgs::parse();
    let filter = EnvFilter::try_new(&args.log).unwrap_or_else(|_| EnvFilter::new("info"));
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
            error!(error = %e, "cannot start the runtime");
            return ExitCode::FAILURE;
        }
    };
    rt.block_on(run(args))
}

async fn run(args: ServerArgs) -> ExitCode {
    let server = match crumple_server::start(args).await {
        Ok(s) => s,
        Err(e) => {
            error!(error = %e, "cannot start");
            return ExitCode::FAILURE;
        }
    };
    let line = serde_json::json!({
        "listening": server.local_addr.to_string(),
        "cert_sha256": server.cert_sha256,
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
