//! crumple-tests: end-to-end tests (a real server on 127.0.0.1 port 0, real
//! QUIC, real bots) and the helpers they share.
//!
//! What it is not: no unit tests of the core or the sessions (those live
//! next to their code in `crumple-shared`), no benchmarks.

use std::net::SocketAddr;
use std::time::Duration;

use quinn::{Connection, ConnectionError, RecvStream, SendStream};

use crumple_client::Pin;
use crumple_server::{ServerArgs, ServerHandle};
use crumple_shared::session::{ClientEvent, ClientSession};

/// Whole-test bound for network tests.
pub const TEST_TIMEOUT: Duration = Duration::from_secs(40);

/// Server arguments for tests: loopback port 0, 4 cars of 24 points.
pub fn test_args() -> ServerArgs {
    let mut a = ServerArgs::loopback();
    a.cars = 4;
    a.control_points = 24;
    a.metrics_every_s = 3600;
    a
}

/// The pin of a running server.
pub fn pin_of(server: &ServerHandle) -> Pin {
    Pin::from_hex(&server.cert_sha256).unwrap_or(Pin::Insecure)
}

/// A hand-driven client: its connection, stream and session, welcomed.
#[derive(Debug)]
pub struct RawClient {
    /// The connection.
    pub conn: Connection,
    /// Its stream, sending half.
    pub send: SendStream,
    /// Its stream, receiving half.
    pub recv: RecvStream,
    /// The session that did the hello.
    pub session: ClientSession,
    /// The car it drives.
    pub car: Option<u32>,
    _endpoint: quinn::Endpoint,
}

/// Why a raw client could not get in.
#[derive(Debug)]
pub enum RawError {
    /// Connecting or the stream failed.
    Net(String),
    /// The server closed the connection before the welcome, with this code.
    Closed(Option<u64>),
}

/// Connects, says hello with `token` and waits (bounded) for the welcome.
pub async fn raw_client(addr: SocketAddr, pin: Pin, token: &str) -> Result<RawClient, RawError> {
    let net = |e: &dyn std::fmt::Display| RawError::Net(e.to_string());
    let endpoint = crumple_client::client_endpoint(addr).map_err(|e| net(&e))?;
    let conn = crumple_client::connect(&endpoint, addr, pin)
        .await
        .map_err(|e| net(&e))?;
    let (mut send, mut recv) = conn.open_bi().await.map_err(|e| net(&e))?;
    let mut session = ClientSession::new(token.to_owned());
    while let Some(t) = session.poll_transmit(1200) {
        send.write_all(&t.bytes).await.map_err(|e| net(&e))?;
    }
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        let chunk = tokio::time::timeout_at(deadline, recv.read_chunk(65_536, true)).await;
        match chunk {
            Ok(Ok(Some(c))) => {
                if session.handle_stream(&c.bytes).is_err() {
                    return Err(RawError::Closed(close_code(&conn)));
                }
            }
            Ok(_) => return Err(RawError::Closed(wait_close_code(&conn).await)),
            Err(_) => return Err(RawError::Net("no welcome".into())),
        }
        while let Some(ev) = session.poll_event() {
            match ev {
                ClientEvent::Welcome { car, .. } => {
                    return Ok(RawClient {
                        conn,
                        send,
                        recv,
                        session,
                        car,
                        _endpoint: endpoint,
                    })
                }
                ClientEvent::Closed { reason } => {
                    let _ = wait_close_code(&conn).await;
                    return Err(RawError::Closed(Some(u64::from(reason.code()))));
                }
                _ => {}
            }
        }
    }
}

fn close_code(conn: &Connection) -> Option<u64> {
    match conn.close_reason()? {
        ConnectionError::ApplicationClosed(c) => Some(c.error_code.into_inner()),
        _ => None,
    }
}

/// Waits (up to 5 s) for the connection to close; its application close code.
pub async fn wait_close_code(conn: &Connection) -> Option<u64> {
    match tokio::time::timeout(Duration::from_secs(5), conn.closed()).await {
        Ok(ConnectionError::ApplicationClosed(c)) => Some(c.error_code.into_inner()),
        _ => None,
    }
}

/// The server's reference mesh digest of a default-scene car with
/// `control_points` points at `points` (built from the server's model and the
/// default skinning parameters, independent of any client's mirror).
pub fn reference_mesh_digest(
    control_points: u32,
    points: &[crumple_shared::quant::QDisp],
) -> Option<crumple_shared::digest::Digest> {
    use crumple_shared::mesh::default_car;
    use crumple_shared::session::SessionParams;
    use crumple_shared::world::{CarModel, DEFAULT_ASSET};
    let mesh = default_car();
    let model = CarModel::new(&mesh, control_points, 1270.0).ok()?;
    let params = SessionParams::default();
    let info = crumple_shared::wire::ModelInfo {
        model: 0,
        asset: DEFAULT_ASSET.to_owned(),
        mesh_digest: mesh.digest(),
        rest: model.control.rest.iter().map(|p| p.to_array()).collect(),
        skin_alpha: params.skin_alpha,
        skin_k: params.skin_k,
    };
    crumple_client::mirror::reference_mesh_digest(&info, points, false).ok()
}

/// The server's reference mesh digest of a car of `asset` with
/// `control_points` points at `points` (the model rebuilt from the same car
/// file the server loaded, skinned from scratch).
pub fn reference_mesh_digest_of(
    asset: &crumple_shared::asset::CarAsset,
    control_points: u32,
    points: &[crumple_shared::quant::QDisp],
) -> Option<crumple_shared::digest::Digest> {
    use crumple_shared::session::SessionParams;
    let model = asset.model_with_points(control_points).ok()?;
    let params = SessionParams::default();
    let info = crumple_shared::wire::ModelInfo {
        model: 0,
        asset: asset.name.clone(),
        mesh_digest: asset.mesh.digest(),
        rest: model.control.rest.iter().map(|p| p.to_array()).collect(),
        skin_alpha: params.skin_alpha,
        skin_k: params.skin_k,
    };
    crumple_client::mirror::reference_mesh_digest_on(&info, asset.mesh.clone(), points).ok()
}

/// The Trigger Rally car cache (`$CRUMPLE_CARS_DIR`, else
/// `<workspace>/.cache/cars`; filled by `scripts/fetch-cars.sh`).
pub fn cars_cache() -> std::path::PathBuf {
    std::env::var_os("CRUMPLE_CARS_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.cache/cars"))
}
