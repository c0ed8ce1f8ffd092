//! `crumple-client snapshot`: joins a server as a spectator (it takes a
//! client slot but no car), waits until it holds a damage state for every
//! car, and writes each car's deformed mesh as glTF binary with the
//! displacement heat map of `crumple_shared::export` (blue at rest through
//! green and yellow to red at the top of the range), one file per car:
//! `OUT/car-<id>-<asset>.glb`. Then it leaves.
//!
//! The meshes are the ones every client rebuilds from the quantised damage
//! (the game API's [`crate::game::Replica`]: its session and mesh mirror),
//! so a snapshot shows exactly what players see at that tick; the report
//! gives each car's state digest and tick to compare with the server's.
//!
//! ```no_run
//! use crumple_client::snapshot::{snapshot, SnapshotConfig};
//! use crumple_client::Pin;
//!
//! # async fn run() -> Result<(), Box<dyn std::error::Error>> {
//! let pin = Pin::from_hex("0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef")?;
//! let report = snapshot(&SnapshotConfig::new("127.0.0.1:4433".parse()?, pin, "/tmp/snap")).await?;
//! for car in &report.cars {
//!     println!("{}: {} m at most, {}", car.car, car.largest_displacement_m, car.file.display());
//! }
//! # Ok(())
//! # }
//! ```
//!
//! What it does not do: no driving, no waiting for cars to come to rest (a
//! car in the middle of a crash is written as it is), no transforms (each
//! car is written in its own frame, at the origin).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use glam::Vec3;
use serde::Serialize;

use crumple_shared::export::{
    file_stem, write_glb, ControlPoints, DeformedMesh, ExportError, GlbOptions, HeatRange,
};
use crumple_shared::wire::DisconnectReason;

use crate::game::{GameClient, GameConfig, GameError, GameEvent, Replica};
use crate::tls::Pin;

/// What to snapshot and where.
#[derive(Clone, Debug)]
pub struct SnapshotConfig {
    /// The server's address.
    pub server: SocketAddr,
    /// The server certificate's pin.
    pub pin: Pin,
    /// Access token (empty: none).
    pub token: String,
    /// Folder for the `.glb` files (created if missing).
    pub out: PathBuf,
    /// Local car assets (see [`GameConfig::assets`]).
    pub assets: Option<PathBuf>,
    /// Longest wait for the welcome and every car's state.
    pub timeout: Duration,
    /// The heat map's range.
    pub heat: HeatRange,
    /// Also write each car's control points (a second node).
    pub control_points: bool,
}

impl SnapshotConfig {
    /// A snapshot of `server` into `out`: no token, 10 s timeout, each car's
    /// own largest displacement as the top of the scale, no control points.
    pub fn new(server: SocketAddr, pin: Pin, out: impl Into<PathBuf>) -> Self {
        Self {
            server,
            pin,
            token: String::new(),
            out: out.into(),
            assets: None,
            timeout: Duration::from_secs(10),
            heat: HeatRange::Largest,
            control_points: false,
        }
    }
}

/// One car written.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CarSnapshot {
    /// The car's id.
    pub car: u32,
    /// Its model's asset name.
    pub asset: String,
    /// The server tick of the damage state written.
    pub tick: u64,
    /// That state's digest (hex; the server's stop line and `--expect`
    /// use the same).
    pub state_digest: String,
    /// The file written.
    pub file: PathBuf,
    /// Render vertices.
    pub vertices: u32,
    /// Its largest vertex displacement, m.
    pub largest_displacement_m: f32,
    /// The colour scale's top, m.
    pub heat_top_m: f32,
    /// Bytes written.
    pub bytes: usize,
}

/// What a snapshot wrote.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SnapshotReport {
    /// Every car, ascending.
    pub cars: Vec<CarSnapshot>,
    /// From connecting to writing, s.
    pub waited_s: f64,
}

/// Why a snapshot failed.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The connection could not be set up or broke.
    #[error("{0}")]
    Game(#[from] GameError),
    /// The server ended the session before every car was held.
    #[error("disconnected before the snapshot: {reason:?}")]
    Disconnected {
        /// The server's reason, if it gave one.
        reason: Option<DisconnectReason>,
    },
    /// The welcome or some car's state did not arrive in time.
    #[error("after {waited_s:.1} s: welcomed {welcomed}, {ready} of {cars} cars with a state")]
    Timeout {
        /// How long it waited, s.
        waited_s: f64,
        /// Whether the server let us in.
        welcomed: bool,
        /// Cars with a damage state and a mesh.
        ready: usize,
        /// Cars the server announced.
        cars: usize,
    },
    /// A car's mesh could not be exported.
    #[error("car {car}: {source}")]
    Export {
        /// The car.
        car: u32,
        /// Why.
        source: ExportError,
    },
    /// Writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Connects as a spectator on the current tokio runtime, waits until every
/// car is held (see the module docs), writes the files and leaves.
///
/// # Errors
/// See [`SnapshotError`]; nothing is written unless every car is held.
pub async fn snapshot(cfg: &SnapshotConfig) -> Result<SnapshotReport, SnapshotError> {
    let started = Instant::now();
    let mut game = GameConfig::spectator(cfg.server, cfg.pin).with_token(cfg.token.clone());
    game.assets = cfg.assets.clone();
    game.normals = true;
    let mut client = GameClient::connect_on(&tokio::runtime::Handle::current(), game);
    loop {
        while let Some(ev) = client.poll_event() {
            if let GameEvent::Disconnected { reason, error } = ev {
                return Err(match error {
                    Some(e) => SnapshotError::Game(e),
                    None => SnapshotError::Disconnected { reason },
                });
            }
        }
        let (ready, cars) = held(client.replica());
        let welcomed = client.replica().session().is_welcomed();
        if welcomed && cars > 0 && ready == cars {
            break;
        }
        if started.elapsed() >= cfg.timeout {
            return Err(SnapshotError::Timeout {
                waited_s: started.elapsed().as_secs_f64(),
                welcomed,
                ready,
                cars,
            });
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let cars = write_cars(client.replica(), &cfg.out, cfg.heat, cfg.control_points)?;
    let waited_s = started.elapsed().as_secs_f64();
    client.leave();
    // Let the goodbye go out (the server frees the slot at once).
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        if matches!(client.poll_event(), Some(GameEvent::Disconnected { .. })) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    Ok(SnapshotReport { cars, waited_s })
}

/// Cars that have a damage state and a mesh, and cars announced.
fn held(replica: &Replica) -> (usize, usize) {
    let cars = replica.session().cars();
    let ready = cars
        .iter()
        .filter(|(id, c)| c.tick.is_some() && replica.mesh(**id).is_some())
        .count();
    (ready, cars.len())
}

/// Writes every car `replica` holds as `dir/car-<id>-<asset>.glb`.
///
/// # Errors
/// A car that cannot be exported, or a file that cannot be written.
pub fn write_cars(
    replica: &Replica,
    dir: &Path,
    heat: HeatRange,
    control_points: bool,
) -> Result<Vec<CarSnapshot>, SnapshotError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SnapshotError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let session = replica.session();
    let mut out = Vec::new();
    for (&car, state) in session.cars() {
        let export = |source| SnapshotError::Export { car, source };
        let (Some(mesh), Some(rest)) = (replica.mesh(car), replica.mirror().rest_mesh(car)) else {
            continue;
        };
        let info = session.models().get(&state.model);
        let asset = info.map_or_else(|| "unknown".to_owned(), |m| m.asset.clone());
        let deformed = DeformedMesh {
            rest: &rest.positions,
            positions: mesh.positions,
            normals: mesh.normals,
            triangles: mesh.triangles,
        };
        let points = match (control_points, info) {
            (true, Some(m)) => {
                let rest: Vec<Vec3> = m.rest.iter().map(|&p| Vec3::from_array(p)).collect();
                Some(ControlPoints::from_damage(&rest, &state.points).map_err(export)?)
            }
            _ => None,
        };
        let opts = GlbOptions {
            name: format!("car {car} ({asset})"),
            heat,
        };
        let glb = write_glb(&deformed, points.as_ref(), &opts).map_err(export)?;
        let file = dir.join(format!("car-{car}-{}.glb", file_stem(&asset)));
        std::fs::write(&file, &glb.bytes).map_err(io(&file))?;
        out.push(CarSnapshot {
            car,
            asset,
            tick: state.tick.unwrap_or(0),
            state_digest: state.digest.to_string(),
            file,
            vertices: glb.vertices,
            largest_displacement_m: glb.largest_displacement_m,
            heat_top_m: glb.heat_top_m,
            bytes: glb.bytes.len(),
        });
    }
    Ok(out)
}
