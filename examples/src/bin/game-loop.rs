//! A headless game loop on the client's game API: connect, drive the own
//! car for `--seconds` with a fixed-step (60 Hz) loop, print damage events
//! and, twice a second, every car's interpolated transform; then leave and
//! print a summary. Exits 0 if it was welcomed and rendered cars.
//!
//! ```text
//! cargo run -p crumple-examples --bin game-loop -- --server 127.0.0.1:4433 --cert-sha256 HEX --seconds 5
//! ```

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use serde_json::json;

use crumple_client::game::{GameClient, GameConfig, GameEvent, PoseKind};
use crumple_examples::{event_json, kind_name, leave, wait_welcome, FixedStep, ServerFlags};
use crumple_shared::world::CarInput;

/// A headless game loop.
#[derive(Debug, Parser)]
struct Args {
    #[command(flatten)]
    server: ServerFlags,
    /// How long to drive, seconds.
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// Join as a spectator (no car).
    #[arg(long)]
    spectate: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("game-loop: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let pin = args.server.pin()?;
    let mut cfg = if args.spectate {
        GameConfig::spectator(args.server.server, pin)
    } else {
        GameConfig::driver(args.server.server, pin)
    };
    cfg.token = args.server.token.clone();
    let mut client = GameClient::connect(cfg).map_err(|e| e.to_string())?;
    let print = |ev: &GameEvent| {
        if let Some(j) = event_json(ev) {
            println!("{j}");
        }
    };
    let car = wait_welcome(&mut client, Duration::from_secs(10), print)?;
    let mut step = FixedStep::new(60);
    let frames = (args.seconds * 60.0).round() as u64;
    let (mut damage_events, mut poses) = (0u64, 0u64);
    let mut kinds = std::collections::BTreeMap::<&str, u64>::new();
    let mut own_first = None;
    let mut own_last = None;
    let mut ended = false;
    while step.steps < frames && !ended {
        step.wait();
        let t = step.steps as f32 * step.dt();
        // Weave at full throttle for the first two thirds, then brake.
        let input = if step.steps < frames * 2 / 3 {
            CarInput {
                throttle: 0.8,
                brake: 0.0,
                steer: (t * 0.8).sin() * 0.5,
            }
        } else {
            CarInput::BRAKE
        };
        client.send_input(input);
        while let Some(ev) = client.poll_event() {
            match &ev {
                GameEvent::DamageChanged { .. } => damage_events += 1,
                GameEvent::Disconnected { .. } => ended = true,
                _ => {}
            }
            print(&ev);
        }
        // Render: every car at the interpolated render tick.
        let cars: Vec<u32> = client.cars().collect();
        let mut shown = Vec::new();
        for &c in &cars {
            let Some(pose) = client.pose(c) else { continue };
            poses += 1;
            *kinds.entry(kind_name(pose.kind)).or_default() += 1;
            if Some(c) == car {
                own_first.get_or_insert(pose.position);
                own_last = Some(pose.position);
            }
            if step.steps % 30 == 0 {
                shown.push(json!({
                    "car": c,
                    "x": pose.position.x, "y": pose.position.y, "z": pose.position.z,
                    "kind": kind_name(pose.kind),
                    "extrapolated_ticks": match pose.kind {
                        PoseKind::Extrapolated { ticks, .. } => ticks,
                        _ => 0.0,
                    },
                }));
            }
        }
        if step.steps % 30 == 0 {
            println!(
                "{}",
                json!({"frame": step.steps, "render_tick": client.render_tick(), "cars": shown})
            );
        }
    }
    let cars = client.cars().count();
    let left = leave(&mut client);
    let driven_m = match (own_first, own_last) {
        (Some(a), Some(b)) => a.distance(b),
        _ => 0.0,
    };
    println!(
        "{}",
        json!({"summary": {
            "frames": step.steps,
            "car": car,
            "cars": cars,
            "damage_events": damage_events,
            "poses": poses,
            "kinds": kinds,
            "own_car_moved_m": driven_m,
            "left_cleanly": left,
        }})
    );
    if cars == 0 || poses == 0 {
        return Err("no car was rendered".into());
    }
    Ok(())
}
