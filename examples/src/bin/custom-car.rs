//! A custom car on a server started in this process: the server runs the
//! car description (`--car`, default `cars/box-van/box-van.car.toml`,
//! a 1900 kg van) for every slot, its AI driving the other
//! cars for `--seconds`; a client
//! joins over QUIC on 127.0.0.1, receives the car's mesh (it has no copy of
//! the asset), drives its own car straight into the arena's wall (full
//! throttle until the car is dented, at most `--drive-limit` s, then
//! brakes), and once the damage has settled checks that every car's state
//! and the mesh it rebuilt equal the server's (the server's model skinned
//! from scratch). Prints one JSON line per car and a summary; exits 0 if
//! every car matches.
//!
//! ```text
//! cargo run -p crumple-examples --bin custom-car -- --car cars/box-van/box-van.car.toml
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use serde_json::json;

use crumple_client::game::{GameClient, GameConfig, GameEvent};
use crumple_client::mirror::reference_mesh_digest_on;
use crumple_client::Pin;
use crumple_examples::event_json;
use crumple_server::{cars::load_models, ServerArgs};
use crumple_shared::session::SessionParams;
use crumple_shared::wire::ModelInfo;
use crumple_shared::world::CarInput;

/// A custom car, served and checked.
#[derive(Debug, Parser)]
struct Args {
    /// The car description (or any car file the server takes).
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../cars/box-van/box-van.car.toml"))]
    car: PathBuf,
    /// Cars in the arena.
    #[arg(long, default_value_t = 2)]
    cars: u32,
    /// Control points per car.
    #[arg(long, default_value_t = 40)]
    control_points: u32,
    /// Seconds the AI drives before it brakes.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Longest full-throttle run toward the wall, seconds.
    #[arg(long, default_value_t = 8.0)]
    drive_limit: f64,
    /// Longest wait for the damage to settle, seconds.
    #[arg(long, default_value_t = 20.0)]
    settle_limit: f64,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("custom-car: {e}");
            ExitCode::FAILURE
        }
    }
}

async fn run(args: &Args) -> Result<(), String> {
    let mut sargs = ServerArgs::loopback();
    sargs.car_files = vec![args.car.clone()];
    sargs.cars = args.cars;
    sargs.control_points = args.control_points;
    sargs.ai_seconds = args.seconds;
    sargs.metrics_every_s = 3600;
    // The server's own models, to check the client against.
    let models = load_models(&sargs.car_files, sargs.control_points).map_err(|e| e.to_string())?;
    let server = crumple_server::start(sargs)
        .await
        .map_err(|e| e.to_string())?;
    println!(
        "{}",
        json!({"listening": server.local_addr.to_string(), "car": args.car})
    );
    let pin = Pin::from_hex(&server.cert_sha256).map_err(|e| e.to_string())?;
    let mut cfg = GameConfig::driver(server.local_addr, pin);
    cfg.normals = false;
    let mut client = GameClient::connect_on(&tokio::runtime::Handle::current(), cfg);
    let reference = server.watch_reference();
    let started = Instant::now();
    let until = started + Duration::from_secs_f64(args.drive_limit + args.settle_limit);
    let mut settled = false;
    let mut dented_after = None;
    while Instant::now() < until {
        // Our car (car 0 starts facing the wall 30 m ahead): full throttle
        // until it is dented, then brake.
        let own = client
            .car()
            .and_then(|c| client.replica().session().cars().get(&c));
        let dented = own.is_some_and(|m| m.points.iter().any(|q| q.0 != [0; 3]));
        if dented && dented_after.is_none() {
            dented_after = Some(started.elapsed().as_secs_f64());
        }
        let charge = !dented && started.elapsed().as_secs_f64() < args.drive_limit;
        client.send_input(CarInput {
            throttle: if charge { 1.0 } else { 0.0 },
            brake: if charge { 0.0 } else { 1.0 },
            steer: 0.0,
        });
        while let Some(ev) = client.poll_event() {
            if matches!(ev, GameEvent::DamageChanged { .. }) {
                continue; // many: the summary counts them
            }
            if let Some(j) = event_json(&ev) {
                println!("{j}");
            }
            if let GameEvent::Disconnected { reason, error } = ev {
                return Err(format!("disconnected: {reason:?} {error:?}"));
            }
        }
        let r = reference.borrow().clone();
        let cars = client.replica().session().cars();
        let quiet =
            r.tick >= r.last_change_tick + 60 && r.tick as f64 >= (args.seconds + 1.0) * 60.0;
        let same = cars.len() == r.cars.len()
            && r.cars
                .iter()
                .enumerate()
                .all(|(i, c)| cars.get(&(i as u32)).is_some_and(|m| m.digest == c.digest));
        if quiet && same {
            settled = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(16)).await;
    }
    let r = server.reference();
    let params = SessionParams::default();
    let mut all = settled;
    for (i, rc) in r.cars.iter().enumerate() {
        let id = i as u32;
        let model = &models[i % models.len()];
        let info = ModelInfo {
            model: 0,
            asset: model.asset.clone(),
            mesh_digest: model.mesh_digest,
            rest: model.control.rest.iter().map(|p| p.to_array()).collect(),
            skin_alpha: params.skin_alpha,
            skin_k: params.skin_k,
        };
        let server_mesh = reference_mesh_digest_on(&info, (*model.render_mesh).clone(), &rc.points)
            .map_err(|e| e.to_string())?;
        let replica = client.replica();
        let state = replica.session().cars().get(&id).map(|m| m.digest);
        let mesh = replica.mirror().digest(id);
        let vertices = replica.mesh(id).map_or(0, |m| m.positions.len());
        let ok = state == Some(rc.digest) && mesh == Some(server_mesh);
        all &= ok;
        println!(
            "{}",
            json!({
                "car": id,
                "asset": model.asset,
                "vertices": vertices,
                "damaged_points": rc.points.iter().filter(|q| q.0 != [0; 3]).count(),
                "state_digest": state.map(|d| d.to_string()),
                "server_state_digest": rc.digest.to_string(),
                "mesh_digest": mesh.map(|d| d.to_string()),
                "server_mesh_digest": server_mesh.to_string(),
                "equal": ok,
            })
        );
    }
    let own_at = client
        .car()
        .and_then(|c| client.replica().session().cars().get(&c))
        .and_then(|m| m.transform)
        .map(|(_, t)| [t.position.x, t.position.z]);
    client.leave();
    server.shutdown().await;
    println!(
        "{}",
        json!({"summary": {"cars": r.cars.len(), "car": client.car(), "dented_after_s": dented_after, "own_car_xz": own_at,
                           "settled": settled, "all_equal": all}})
    );
    if all {
        Ok(())
    } else {
        Err("the client's meshes differ from the server's".into())
    }
}
