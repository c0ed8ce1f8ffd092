//! The live viewer in the browser (`crumple-client view`): it joins the
//! server as a spectator (no car), mirrors every car's high-detail mesh, and serves a WebGL2 page
//! that draws each car with a heat map of its displacement from rest,
//! updated as dents change, with an orbit camera and a car picker.
//!
//! - [`scene`]: the scene state and the binary messages to the page (full
//!   state on connect, then changed vertex ranges and poses);
//! - [`hub`]: the scene shared by the feed and every page;
//! - [`http`]: the HTTP server, the page and its WebSocket push stream;
//! - [`feed`]: the spectator ([`crate::game::GameClient`]) that feeds the
//!   scene;
//! - [`heat`]: the colour scale (blue → green → yellow → red over
//!   `0..max` m), the same function as the page's shader.
//!
//! The page (`page/index.html`, `page/view.js`, embedded with
//! `include_str!`) takes URL parameters: `car=N` picks a car,
//! `focus=damaged` picks the car with the largest dent and aims the camera
//! at the dent, `max=M` fixes the top of the colour scale in metres
//! (default: the scene's largest dent, [`heat::auto_max`]), `az=`, `el=` (degrees)
//! and `dist=` (m) fix the orbit camera, `hud=0` hides the overlay. It
//! exposes `window.crumpleView` (frames drawn, the picked car, the screen
//! box of the car and of its dent) for tests.
//!
//! What it is not: no simulation, no prediction or interpolation between
//! poses, no TLS on the HTTP side (bind it to loopback or a trusted LAN).

pub mod feed;
pub mod heat;
pub mod http;
pub mod hub;
pub mod scene;

use std::net::SocketAddr;

use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;

pub use feed::{FeedConfig, FeedEnd};
pub use hub::SceneHub;
pub use scene::Scene;

use crate::mirror::MirrorError;

/// Why the viewer stopped or could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The HTTP address could not be bound.
    #[error("http bind {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// A car's mesh could not be built.
    #[error(transparent)]
    Mirror(#[from] MirrorError),
    /// The scene refused a mesh.
    #[error(transparent)]
    Scene(#[from] scene::SceneError),
}

/// A running viewer (dropping it stops the feed and the HTTP server).
#[derive(Debug)]
pub struct ViewHandle {
    /// Where the page is served.
    pub http_addr: SocketAddr,
    /// The scene.
    pub hub: SceneHub,
    stop: watch::Sender<bool>,
    feed: JoinHandle<Result<FeedEnd, ViewError>>,
    http: JoinHandle<()>,
}

impl ViewHandle {
    /// The page's address.
    pub fn url(&self) -> String {
        format!("http://{}/", self.http_addr)
    }

    /// Waits for the feed to end (the server closed, the connection was
    /// lost, or [`Self::stop`]), then stops the HTTP server.
    pub async fn wait(self) -> Result<FeedEnd, ViewError> {
        let end = match self.feed.await {
            Ok(r) => r,
            Err(e) => Ok(FeedEnd::Lost(format!("feed task: {e}"))),
        };
        let _ = self.stop.send(true);
        let _ = self.http.await;
        end
    }

    /// Stops the feed and the HTTP server.
    pub async fn stop(self) -> Result<FeedEnd, ViewError> {
        let _ = self.stop.send(true);
        self.wait().await
    }

    /// A sender that stops the viewer (for signal handlers).
    pub fn stopper(&self) -> watch::Sender<bool> {
        self.stop.clone()
    }
}

/// Binds `http` (port 0 picks one), connects the feed and serves pages.
pub async fn start(http: SocketAddr, feed: FeedConfig) -> Result<ViewHandle, ViewError> {
    let listener = TcpListener::bind(http)
        .await
        .map_err(|source| ViewError::Bind { addr: http, source })?;
    let http_addr = listener
        .local_addr()
        .map_err(|source| ViewError::Bind { addr: http, source })?;
    let hub = SceneHub::new(Scene::new(0));
    let (stop, stop_rx) = watch::channel(false);
    let http = tokio::spawn(http::serve(listener, hub.clone(), stop_rx.clone()));
    let feed = tokio::spawn(feed::run_feed(feed, hub.clone(), stop_rx));
    Ok(ViewHandle {
        http_addr,
        hub,
        stop,
        feed,
        http,
    })
}
