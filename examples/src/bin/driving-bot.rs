//! A bot that drives: it steers its car toward `--target X,Z` (the arena's
//! ground plane; +X east, +Z south), slows down as it gets close, brakes
//! to a stop within `--radius`, and exits 0 once it has stood there for
//! half a second (1 if it has not arrived within `--limit` seconds). It
//! reads its own car's interpolated pose, as a game would render it.
//!
//! ```text
//! cargo run -p crumple-examples --bin driving-bot -- --server 127.0.0.1:4433 --cert-sha256 HEX --target 14,16
//! ```

use std::f32::consts::PI;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use glam::Vec3;
use serde_json::json;

use crumple_client::game::{GameClient, GameConfig, GameEvent};
use crumple_examples::{event_json, leave, wait_welcome, FixedStep, ServerFlags};
use crumple_shared::world::CarInput;

/// A bot that drives to a target and stops there.
#[derive(Debug, Parser)]
struct Args {
    #[command(flatten)]
    server: ServerFlags,
    /// The target on the ground, `X,Z` metres.
    #[arg(long, default_value = "14,16", value_parser = parse_xz)]
    target: Vec3,
    /// Arrived within this distance, m.
    #[arg(long, default_value_t = 3.0)]
    radius: f32,
    /// Give up after this long, s.
    #[arg(long, default_value_t = 30.0)]
    limit: f64,
}

fn parse_xz(s: &str) -> Result<Vec3, String> {
    let (x, z) = s.split_once(',').ok_or("want X,Z")?;
    let f = |v: &str| v.trim().parse::<f32>().map_err(|e| e.to_string());
    Ok(Vec3::new(f(x)?, 0.0, f(z)?))
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("driving-bot: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Heading angle of a ground vector (positive: turned left of +X).
fn yaw_of(v: Vec3) -> f32 {
    (-v.z).atan2(v.x)
}

/// Braking deceleration assumed, m/s², and the latency it allows for, s
/// (the render delay and a round trip).
const DECEL: f32 = 4.0;
const LATENCY_S: f32 = 0.2;

fn run(args: &Args) -> Result<(), String> {
    let pin = args.server.pin()?;
    let mut cfg = GameConfig::driver(args.server.server, pin).with_token(args.server.token.clone());
    cfg.normals = false;
    let mut client = GameClient::connect(cfg).map_err(|e| e.to_string())?;
    let print = |ev: &GameEvent| {
        if let Some(j) = event_json(ev) {
            println!("{j}");
        }
    };
    let car = wait_welcome(&mut client, Duration::from_secs(10), print)?
        .ok_or("welcomed without a car (every car is driven)")?;
    let hz = 60;
    let mut step = FixedStep::new(hz);
    let limit = (args.limit * f64::from(hz)) as u64;
    let mut prev: Option<(f64, Vec3)> = None;
    let mut speed = 0.0f32;
    let mut stopped_frames = 0;
    let mut start = None;
    while step.steps < limit {
        step.wait();
        while let Some(ev) = client.poll_event() {
            if matches!(ev, GameEvent::DamageChanged { .. }) {
                print(&ev);
            }
            if let GameEvent::Disconnected { reason, error } = ev {
                return Err(format!("disconnected: {reason:?} {error:?}"));
            }
        }
        let (Some(pose), Some(rt)) = (client.pose(car), client.render_tick()) else {
            continue;
        };
        start.get_or_insert(pose.position);
        if let Some((t0, p0)) = prev {
            let dt = ((rt - t0) / f64::from(hz)) as f32;
            if dt > 1e-4 {
                let v =
                    Vec3::new(pose.position.x - p0.x, 0.0, pose.position.z - p0.z).length() / dt;
                speed += (v - speed) * 0.3; // smoothed over a few frames
            }
        }
        prev = Some((rt, pose.position));
        let to = args.target - pose.position;
        let to = Vec3::new(to.x, 0.0, to.z);
        let dist = to.length();
        let forward = pose.rotation * Vec3::X;
        let mut d = yaw_of(to) - yaw_of(forward);
        while d > PI {
            d -= 2.0 * PI;
        }
        while d < -PI {
            d += 2.0 * PI;
        }
        let steer = (2.0 * d).clamp(-1.0, 1.0);
        let braking_m = args.radius * 0.5 + speed * LATENCY_S + speed * speed / (2.0 * DECEL);
        let input = if dist > braking_m.max(args.radius * 0.5) {
            CarInput {
                throttle: 0.7 * (1.0 - 0.5 * steer.abs()),
                brake: 0.0,
                steer,
            }
        } else {
            CarInput::BRAKE
        };
        client.send_input(input);
        if step.steps % 30 == 0 {
            println!(
                "{}",
                json!({"t": step.steps as f64 / f64::from(hz), "x": pose.position.x, "z": pose.position.z,
                       "dist_m": dist, "speed_m_s": speed, "steer": steer, "brake": input.brake})
            );
        }
        stopped_frames = if speed < 0.3 && dist <= args.radius && input.brake > 0.0 {
            stopped_frames + 1
        } else {
            0
        };
        if stopped_frames >= hz / 2 {
            let travelled = start.map_or(0.0, |s| s.distance(pose.position));
            println!(
                "{}",
                json!({"arrived": {"car": car, "dist_m": dist, "seconds": step.steps as f64 / f64::from(hz),
                       "travelled_m": travelled, "x": pose.position.x, "z": pose.position.z}})
            );
            leave(&mut client);
            return Ok(());
        }
    }
    leave(&mut client);
    Err(format!("did not arrive within {} s", args.limit))
}
