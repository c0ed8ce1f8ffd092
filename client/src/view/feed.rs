//! The viewer's data source: a spectator ([`GameClient`] with
//! [`Role::Spectator`]: it holds no car, so the server's AI keeps driving
//! every one) whose meshes and interpolated poses feed the [`SceneHub`].
//!
//! Each car's mesh goes to the scene once per mesh update interval
//! (changes in between coalesce; the scene sends only the vertices that
//! moved), its pose once per pose interval.

use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use tokio::sync::watch;
use tracing::{debug, info, warn};

use crumple_shared::wire::{DisconnectReason, Role};

use super::hub::SceneHub;
use super::scene::{Pose, SceneError};
use super::ViewError;
use crate::game::{GameClient, GameConfig, GameEvent, PoseKind};
use crate::mirror::resolve_mesh;
use crate::tls::Pin;

/// Where and how the feed connects.
#[derive(Clone, Debug)]
pub struct FeedConfig {
    /// Server address.
    pub server: SocketAddr,
    /// Certificate pin.
    pub pin: Pin,
    /// Token for the hello (empty: none).
    pub token: String,
    /// Folder of local car assets (see [`GameConfig::assets`]).
    pub assets: Option<PathBuf>,
    /// Poses sent to pages per second.
    pub pose_hz: f64,
    /// Mesh updates sent to pages per second (changes in between are
    /// coalesced into one update per car).
    pub mesh_hz: f64,
}

/// Poses per second sent to pages by default.
pub const DEFAULT_POSE_HZ: f64 = 20.0;
/// Mesh updates per second sent to pages by default.
pub const DEFAULT_MESH_HZ: f64 = 10.0;

/// How the feed ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FeedEnd {
    /// `stop` was set.
    Stopped,
    /// The server closed the session, with this reason.
    Closed(DisconnectReason),
    /// The connection failed or was lost.
    Lost(String),
}

fn interval(hz: f64, default: f64) -> tokio::time::Interval {
    let hz = if hz.is_finite() && hz > 0.0 {
        hz.min(120.0)
    } else {
        default
    };
    let mut i = tokio::time::interval(Duration::from_secs_f64(1.0 / hz));
    i.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    i
}

/// First wait before connecting again after a session that was welcomed
/// ended (doubling up to [`RECONNECT_MAX`]).
pub const RECONNECT_FIRST: Duration = Duration::from_millis(500);
/// Longest wait between reconnects.
pub const RECONNECT_MAX: Duration = Duration::from_secs(8);

/// Connects as a spectator and feeds `hub` until `stop` turns true. A
/// session that ends after it was welcomed (the server restarted, the
/// link dropped) is followed by a new one, with backoff, and pages keep
/// the last state meanwhile; a first session that is never welcomed (no
/// server, wrong pin, refused) ends the feed with why.
pub async fn run_feed(
    cfg: FeedConfig,
    hub: SceneHub,
    mut stop: watch::Receiver<bool>,
) -> Result<FeedEnd, ViewError> {
    let mut wait = RECONNECT_FIRST;
    let mut ever_welcomed = false;
    loop {
        let (end, welcomed) = session(&cfg, &hub, &mut stop).await?;
        ever_welcomed |= welcomed;
        if end == FeedEnd::Stopped || !ever_welcomed {
            return Ok(end);
        }
        if welcomed {
            wait = RECONNECT_FIRST;
        }
        warn!(
            ?end,
            wait_s = wait.as_secs_f64(),
            "viewer's session ended; connecting again"
        );
        tokio::select! {
            () = tokio::time::sleep(wait) => {}
            r = stop.changed() => if r.is_err() { return Ok(FeedEnd::Stopped) },
        }
        if *stop.borrow() {
            return Ok(FeedEnd::Stopped);
        }
        wait = (wait * 2).min(RECONNECT_MAX);
    }
}

/// One session; whether it was welcomed.
async fn session(
    cfg: &FeedConfig,
    hub: &SceneHub,
    stop: &mut watch::Receiver<bool>,
) -> Result<(FeedEnd, bool), ViewError> {
    let mut welcomed = false;
    let game = GameConfig {
        role: Role::Spectator,
        normals: false,
        assets: cfg.assets.clone(),
        ..GameConfig::spectator(cfg.server, cfg.pin)
    }
    .with_token(cfg.token.clone());
    let mut client = GameClient::connect_on(&tokio::runtime::Handle::current(), game);
    let mut poses = interval(cfg.pose_hz, DEFAULT_POSE_HZ);
    let mut meshes = interval(cfg.mesh_hz, DEFAULT_MESH_HZ);
    // Cars whose mesh changed since the last mesh update.
    let mut dirty: BTreeSet<u32> = BTreeSet::new();
    loop {
        tokio::select! {
            () = client.changed() => {},
            _ = poses.tick() => {
                let cars: Vec<u32> = client.cars().collect();
                for car in cars {
                    if let Some(p) = client.pose(car) {
                        let pose = Pose {
                            position: p.position,
                            rotation: p.rotation,
                            at_rest: p.kind == PoseKind::Held,
                        };
                        // A car without a mesh yet is not in the scene.
                        let _ = hub.set_pose(car, pose);
                    }
                }
                hub.flush_poses();
            },
            _ = meshes.tick() => {
                for car in std::mem::take(&mut dirty) {
                    if let Some(m) = client.mesh(car) {
                        // A car left out of the scene has nothing to update.
                        let _ = hub.update_car(car, m.positions);
                    }
                }
            },
            r = stop.changed() => {
                // A dropped handle stops the viewer too.
                if r.is_err() || *stop.borrow() {
                    client.leave();
                    // Let the goodbye go out.
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    return Ok((FeedEnd::Stopped, welcomed));
                }
            },
        }
        while let Some(ev) = client.poll_event() {
            match ev {
                GameEvent::Welcome {
                    client: id,
                    car,
                    tick_hz,
                } => {
                    info!(client = id, ?car, "viewer joined as a spectator");
                    welcomed = true;
                    // A new session: its models and cars may not be the
                    // last one's.
                    hub.reset(u32::from(tick_hz), car);
                }
                GameEvent::CarSpawned { car, model, .. } => {
                    // A car the scene cannot take (its model too large,
                    // say) is left out, and the others are still shown.
                    if let Err(e) = add_car(&client, hub, cfg, car, model) {
                        warn!(car, model, error = %e, "car left out of the view");
                        continue;
                    }
                    dirty.insert(car);
                    debug!(car, model, "car in the scene");
                }
                GameEvent::DamageChanged { car, .. } => {
                    dirty.insert(car);
                }
                GameEvent::Behind { .. } => {}
                GameEvent::Disconnected { reason, error } => {
                    let end = match (reason, error) {
                        (Some(r), _) => FeedEnd::Closed(r),
                        (None, Some(e)) => FeedEnd::Lost(e.to_string()),
                        (None, None) => FeedEnd::Lost("connection ended".into()),
                    };
                    return Ok((end, welcomed));
                }
            }
        }
    }
}

/// Puts `car` of `model` into the scene, and the model first if it is new:
/// its rest shape from the model itself (the car's mesh may already hold
/// damage that came in the same poll).
fn add_car(
    client: &GameClient,
    hub: &SceneHub,
    cfg: &FeedConfig,
    car: u32,
    model: u32,
) -> Result<(), ViewError> {
    if !hub.has_model(model) {
        let session = client.replica().session();
        let info = session
            .models()
            .get(&model)
            .ok_or(SceneError::UnknownModel(model))?;
        let mesh = resolve_mesh(info, cfg.assets.as_deref(), session.mesh(model))?;
        hub.add_model(model, mesh.positions, &mesh.triangles)?;
    }
    hub.add_car(car, model)?;
    Ok(())
}
