//! The viewer's data source: one QUIC connection to the server whose
//! session mirror and meshes feed the [`SceneHub`].
//!
//! Until the protocol has a spectator role this joins as an ordinary
//! client (the server gives it a car, which then stands still with no
//! input; the other cars' AI goes on): the same connection code as the bot
//! ([`crate::connect_with_backoff`], [`ClientSession`], [`MeshMirror`]).

use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use glam::Vec3;
use quinn::{Connection, VarInt};
use tokio::sync::{mpsc, watch};
use tracing::{debug, info};

use crumple_shared::session::{Channel, ClientEvent, ClientSession};
use crumple_shared::wire::DisconnectReason;

use super::hub::SceneHub;
use super::scene::{Pose, SceneError};
use super::ViewError;
use crate::bot::{client_endpoint, connect_with_backoff, HANDSHAKE_ATTEMPTS};
use crate::mirror::{resolve_mesh, MeshMirror};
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
    /// Folder of local car assets (see [`MeshMirror::with_assets`]).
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

/// How the feed ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FeedEnd {
    /// `stop` was set.
    Stopped,
    /// The server closed the session, with this reason.
    Closed(DisconnectReason),
    /// The connection was lost.
    Lost(String),
}

/// Connects and feeds `hub` until `stop` turns true or the connection ends.
pub async fn run_feed(
    cfg: FeedConfig,
    hub: SceneHub,
    mut stop: watch::Receiver<bool>,
) -> Result<FeedEnd, ViewError> {
    let endpoint = client_endpoint(cfg.server)?;
    let (conn, _) =
        connect_with_backoff(&endpoint, cfg.server, cfg.pin, HANDSHAKE_ATTEMPTS).await?;
    info!(server = %cfg.server, "viewer connected");
    let end = feed(&cfg, &conn, &hub, &mut stop).await;
    conn.close(
        VarInt::from_u32(DisconnectReason::ClientLeft.code()),
        b"bye",
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), endpoint.wait_idle()).await;
    end
}

async fn feed(
    cfg: &FeedConfig,
    conn: &Connection,
    hub: &SceneHub,
    stop: &mut watch::Receiver<bool>,
) -> Result<FeedEnd, ViewError> {
    let (mut send, mut recv) = conn.open_bi().await.map_err(ViewError::Quic)?;
    let mut session = ClientSession::new(cfg.token.clone());
    flush(&mut session, conn, &mut send).await?;
    let (tx, mut stream_rx) = mpsc::channel::<bytes::Bytes>(64);
    tokio::spawn(async move {
        while let Ok(Some(chunk)) = recv.read_chunk(64 * 1024, true).await {
            if tx.send(chunk.bytes).await.is_err() {
                break;
            }
        }
    });
    let mut mirror = MeshMirror::new(false).with_assets(cfg.assets.clone());
    let mut poses = interval(cfg.pose_hz, DEFAULT_POSE_HZ);
    let mut meshes = interval(cfg.mesh_hz, DEFAULT_MESH_HZ);
    // Cars whose mesh changed since the last mesh update.
    let mut dirty: BTreeSet<u32> = BTreeSet::new();
    loop {
        tokio::select! {
            chunk = stream_rx.recv() => match chunk {
                Some(bytes) => session.handle_stream(&bytes)?,
                None => {
                    return Ok(match session.close_reason() {
                        Some(r) => FeedEnd::Closed(r),
                        None => FeedEnd::Lost(conn.close_reason().map(|r| r.to_string()).unwrap_or_default()),
                    });
                }
            },
            dgram = conn.read_datagram() => match dgram {
                Ok(bytes) => session.handle_datagram(&bytes)?,
                Err(e) => return Ok(FeedEnd::Lost(e.to_string())),
            },
            _ = poses.tick() => {
                for (&car, c) in session.cars() {
                    if let Some((_, t)) = c.transform {
                        let pose = Pose { position: t.position, rotation: t.rotation, at_rest: t.at_rest };
                        // A car not in the scene yet (no mesh) has no pose to show.
                        let _ = hub.set_pose(car, pose);
                    }
                }
                hub.flush_poses();
            },
            _ = meshes.tick() => {
                for car in std::mem::take(&mut dirty) {
                    if let Some(p) = mirror.positions(car) {
                        hub.update_car(car, p)?;
                    }
                }
            },
            _ = stop.changed() => {
                if *stop.borrow() {
                    session.leave();
                    let _ = flush(&mut session, conn, &mut send).await;
                    let _ = send.finish();
                    return Ok(FeedEnd::Stopped);
                }
            },
        }
        while let Some(ev) = session.poll_event() {
            match ev {
                ClientEvent::Welcome { client, car } => {
                    debug!(client, ?car, "viewer welcomed");
                    hub.set_info(u32::from(session.tick_hz()), car);
                }
                ClientEvent::Spawned { car } => spawned(&session, &mut mirror, hub, cfg, car)?,
                ClientEvent::Damage { car, .. } => {
                    if let Some(c) = session.cars().get(&car) {
                        mirror.update(car, &c.points)?;
                        dirty.insert(car);
                    }
                }
                ClientEvent::Behind { .. } => {}
                ClientEvent::Closed { reason } => return Ok(FeedEnd::Closed(reason)),
            }
        }
        flush(&mut session, conn, &mut send).await?;
    }
}

/// A car appeared: its model's mesh into the scene (once per model), then
/// the car, at the damage the session holds.
fn spawned(
    session: &ClientSession,
    mirror: &mut MeshMirror,
    hub: &SceneHub,
    cfg: &FeedConfig,
    car: u32,
) -> Result<(), ViewError> {
    let Some(c) = session.cars().get(&car) else {
        return Ok(());
    };
    let Some(info) = session.models().get(&c.model) else {
        return Ok(());
    };
    let received = session.mesh(info.model);
    if !hub.has_model(info.model) {
        let mesh = resolve_mesh(info, cfg.assets.as_deref(), received)?;
        let rest: Vec<Vec3> = mesh.positions.clone();
        hub.add_model(info.model, rest, &mesh.triangles)?;
    }
    mirror.add_car_with(car, info, received)?;
    hub.add_car(car, info.model)?;
    mirror.update(car, &c.points)?;
    match mirror.positions(car) {
        Some(p) => hub.update_car(car, p)?,
        None => return Err(SceneError::UnknownCar(car).into()),
    }
    Ok(())
}

async fn flush(
    session: &mut ClientSession,
    conn: &Connection,
    send: &mut quinn::SendStream,
) -> Result<(), ViewError> {
    let max = conn.max_datagram_size().unwrap_or(0);
    while let Some(t) = session.poll_transmit(max) {
        match t.channel {
            Channel::Datagram => {
                let _ = conn.send_datagram(bytes::Bytes::from(t.bytes));
            }
            Channel::Stream => send.write_all(&t.bytes).await?,
        }
    }
    Ok(())
}
