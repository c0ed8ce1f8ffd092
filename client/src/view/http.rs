//! The viewer's HTTP server: a few fixed routes on tokio, the page's push
//! stream as a WebSocket.
//!
//! Why our own: the viewer serves four fixed routes to a browser on the
//! same machine or LAN; a request head is read once, bounded (8 KiB, 5 s),
//! and answered with `Connection: close`, which is a few dozen lines. The
//! WebSocket framing (masking, fragmentation, control frames, size limits)
//! is what is easy to get wrong, so that comes from `tokio-tungstenite`
//! (no TLS, no client side, only its accept-key helper and framing), and
//! the upgrade handshake is ours. A full framework (axum/hyper) would
//! double the client's build for no route it needs.
//!
//! | route | answer |
//! |---|---|
//! | `GET /` | the page (`page/index.html`) |
//! | `GET /view.js` | its script |
//! | `GET /scene.json` | every car's vertex count and largest dent, and what was sent |
//! | `GET /ws` (upgrade) | the push stream: the full state, then the changes ([`super::scene`]) |
//!
//! Nothing a browser sends can panic the viewer: a head that is too long,
//! too slow or malformed gets a 400 (or nothing) and the connection is
//! closed; messages from the page are read only to see it close, at most
//! 64 KiB each; at most [`MAX_CONNECTIONS`] at once.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;
use futures_util::{SinkExt, StreamExt};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, watch, Semaphore};
use tokio_tungstenite::tungstenite::handshake::derive_accept_key;
use tokio_tungstenite::tungstenite::protocol::{Role, WebSocketConfig};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::WebSocketStream;
use tracing::debug;

use super::hub::SceneHub;

/// The page.
pub const INDEX_HTML: &str = include_str!("page/index.html");
/// The page's script (WebGL2).
pub const VIEW_JS: &str = include_str!("page/view.js");

/// Longest request head, bytes.
pub const MAX_HEAD: usize = 8 * 1024;
/// Time a client has to send its request head.
pub const HEAD_TIMEOUT: Duration = Duration::from_secs(5);
/// Connections served at once (pages and plain requests).
pub const MAX_CONNECTIONS: usize = 64;
/// Longest message a page may send.
pub const MAX_PAGE_MESSAGE: usize = 64 * 1024;
/// A page that takes longer than this to take one message is dropped.
pub const SEND_TIMEOUT: Duration = Duration::from_secs(10);

/// Why a request was not served.
#[derive(Debug, thiserror::Error)]
pub enum HttpError {
    /// Reading or writing the socket failed.
    #[error("io: {0}")]
    Io(#[from] std::io::Error),
    /// The request head was not complete within [`HEAD_TIMEOUT`].
    #[error("request head timed out")]
    HeadTimeout,
    /// The request head is longer than [`MAX_HEAD`].
    #[error("request head too long")]
    HeadTooLong,
    /// The request is not HTTP/1.x as we read it.
    #[error("malformed request")]
    Malformed,
    /// The WebSocket failed.
    #[error("websocket: {0}")]
    WebSocket(#[from] tokio_tungstenite::tungstenite::Error),
    /// The page did not take a message within [`SEND_TIMEOUT`].
    #[error("page too slow")]
    SendTimeout,
}

/// A parsed request head.
#[derive(Debug, PartialEq, Eq)]
pub struct Request {
    /// The method.
    pub method: String,
    /// The path, without the query.
    pub path: String,
    /// Header names (lower case) and values.
    pub headers: Vec<(String, String)>,
}

impl Request {
    /// The first header named `name` (lower case).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    fn header_has(&self, name: &str, token: &str) -> bool {
        self.header(name)
            .is_some_and(|v| v.split(',').any(|t| t.trim().eq_ignore_ascii_case(token)))
    }

    /// Whether this asks for a WebSocket.
    pub fn is_websocket(&self) -> bool {
        self.header_has("upgrade", "websocket") && self.header_has("connection", "upgrade")
    }
}

/// Parses a request head (everything before the blank line).
pub fn parse_head(head: &[u8]) -> Result<Request, HttpError> {
    let text = std::str::from_utf8(head).map_err(|_| HttpError::Malformed)?;
    let mut lines = text.split("\r\n");
    let first = lines.next().ok_or(HttpError::Malformed)?;
    let mut parts = first.split(' ');
    let (Some(method), Some(target), Some(version), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(HttpError::Malformed);
    };
    if !version.starts_with("HTTP/1.") || method.is_empty() || !target.starts_with('/') {
        return Err(HttpError::Malformed);
    }
    let path = target.split(['?', '#']).next().unwrap_or("/").to_owned();
    let mut headers = Vec::new();
    for line in lines {
        if line.is_empty() {
            continue;
        }
        let (name, value) = line.split_once(':').ok_or(HttpError::Malformed)?;
        headers.push((name.trim().to_ascii_lowercase(), value.trim().to_owned()));
    }
    Ok(Request {
        method: method.to_owned(),
        path,
        headers,
    })
}

/// Reads a request head, bounded in size and time.
async fn read_head(stream: &mut TcpStream) -> Result<Request, HttpError> {
    let mut buf = Vec::with_capacity(1024);
    let read = async {
        let mut chunk = [0u8; 1024];
        loop {
            if let Some(end) = find_blank_line(&buf) {
                return parse_head(&buf[..end]);
            }
            if buf.len() >= MAX_HEAD {
                return Err(HttpError::HeadTooLong);
            }
            let want = chunk.len().min(MAX_HEAD - buf.len());
            let n = stream.read(&mut chunk[..want]).await?;
            if n == 0 {
                return Err(HttpError::Malformed);
            }
            buf.extend_from_slice(&chunk[..n]);
        }
    };
    tokio::time::timeout(HEAD_TIMEOUT, read)
        .await
        .map_err(|_| HttpError::HeadTimeout)?
}

fn find_blank_line(buf: &[u8]) -> Option<usize> {
    buf.windows(4).position(|w| w == b"\r\n\r\n")
}

async fn respond(
    stream: &mut TcpStream,
    status: &str,
    content_type: &str,
    body: &[u8],
) -> Result<(), HttpError> {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).await?;
    stream.write_all(body).await?;
    stream.shutdown().await?;
    Ok(())
}

/// Serves `listener` until `stop` turns true.
pub async fn serve(listener: TcpListener, hub: SceneHub, mut stop: watch::Receiver<bool>) {
    let permits = Arc::new(Semaphore::new(MAX_CONNECTIONS));
    loop {
        let accepted = tokio::select! {
            a = listener.accept() => a,
            _ = stop.changed() => break,
        };
        let (stream, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                // Out of descriptors and the like: back off, keep serving.
                debug!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Ok(permit) = permits.clone().try_acquire_owned() else {
            debug!(%peer, "too many connections; refused");
            continue;
        };
        let hub = hub.clone();
        let page_stop = stop.clone();
        tokio::spawn(async move {
            if let Err(e) = connection(stream, peer, &hub, page_stop).await {
                debug!(%peer, error = %e, "http connection ended");
            }
            drop(permit);
        });
    }
}

async fn connection(
    mut stream: TcpStream,
    peer: SocketAddr,
    hub: &SceneHub,
    stop: watch::Receiver<bool>,
) -> Result<(), HttpError> {
    let req = match read_head(&mut stream).await {
        Ok(r) => r,
        Err(HttpError::Malformed | HttpError::HeadTooLong) => {
            return respond(
                &mut stream,
                "400 Bad Request",
                "text/plain",
                b"bad request\n",
            )
            .await
        }
        Err(e) => return Err(e),
    };
    debug!(%peer, method = %req.method, path = %req.path, "request");
    if req.method != "GET" {
        return respond(
            &mut stream,
            "405 Method Not Allowed",
            "text/plain",
            b"GET only\n",
        )
        .await;
    }
    match req.path.as_str() {
        "/" | "/index.html" => {
            respond(
                &mut stream,
                "200 OK",
                "text/html; charset=utf-8",
                INDEX_HTML.as_bytes(),
            )
            .await
        }
        "/view.js" => {
            respond(
                &mut stream,
                "200 OK",
                "text/javascript; charset=utf-8",
                VIEW_JS.as_bytes(),
            )
            .await
        }
        "/scene.json" => {
            let body = scene_json(hub);
            respond(&mut stream, "200 OK", "application/json", body.as_bytes()).await
        }
        "/ws" => {
            let key = req.header("sec-websocket-key").map(str::to_owned);
            match (req.is_websocket(), key) {
                (true, Some(key)) if req.header("sec-websocket-version") == Some("13") => {
                    let accept = derive_accept_key(key.as_bytes());
                    let head = format!(
                        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n\
                         Connection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
                    );
                    stream.write_all(head.as_bytes()).await?;
                    let config = WebSocketConfig::default()
                        .max_message_size(Some(MAX_PAGE_MESSAGE))
                        .max_frame_size(Some(MAX_PAGE_MESSAGE));
                    let ws =
                        WebSocketStream::from_raw_socket(stream, Role::Server, Some(config)).await;
                    page(ws, hub, stop).await
                }
                _ => {
                    respond(
                        &mut stream,
                        "400 Bad Request",
                        "text/plain",
                        b"websocket upgrade expected\n",
                    )
                    .await
                }
            }
        }
        _ => respond(&mut stream, "404 Not Found", "text/plain", b"not found\n").await,
    }
}

/// A JSON summary of the scene.
pub fn scene_json(hub: &SceneHub) -> String {
    let cars: Vec<serde_json::Value> = hub
        .summary()
        .iter()
        .map(|c| {
            serde_json::json!({
                "car": c.car,
                "model": c.model,
                "vertices": c.vertices,
                "max_disp_m": c.max_disp_m,
                "dented_vertices": c.dented_vertices,
            })
        })
        .collect();
    let st = hub.stats();
    serde_json::json!({
        "cars": cars,
        "sent": {
            "range_messages": st.range_messages,
            "range_bytes": st.range_bytes,
            "pose_messages": st.pose_messages,
            "pose_bytes": st.pose_bytes,
            "full_states": st.full_states,
            "full_state_bytes": st.full_state_bytes,
        }
    })
    .to_string()
}

async fn send(ws: &mut WebSocketStream<TcpStream>, msg: Bytes) -> Result<(), HttpError> {
    match tokio::time::timeout(SEND_TIMEOUT, ws.send(Message::Binary(msg))).await {
        Ok(r) => Ok(r?),
        Err(_) => Err(HttpError::SendTimeout),
    }
}

/// One page: the full state, then every change, until it or we close.
async fn page(
    mut ws: WebSocketStream<TcpStream>,
    hub: &SceneHub,
    mut stop: watch::Receiver<bool>,
) -> Result<(), HttpError> {
    let mut sub = hub.subscribe();
    for m in std::mem::take(&mut sub.full) {
        send(&mut ws, m).await?;
    }
    loop {
        tokio::select! {
            m = sub.rx.recv() => match m {
                Ok(m) => send(&mut ws, m).await?,
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    // Too far behind: start it again from the full state.
                    debug!(skipped = n, "page lagged; resending the full state");
                    sub = hub.subscribe();
                    for m in std::mem::take(&mut sub.full) {
                        send(&mut ws, m).await?;
                    }
                }
                Err(broadcast::error::RecvError::Closed) => break,
            },
            m = ws.next() => match m {
                Some(Ok(Message::Close(_))) | None => break,
                Some(Ok(_)) => {}
                Some(Err(e)) => return Err(e.into()),
            },
            _ = stop.changed() => break,
        }
    }
    let _ = ws.close(None).await;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn request_heads_parse_or_are_refused() {
        let r = parse_head(
            b"GET /ws?x=1 HTTP/1.1\r\nHost: a\r\nUpgrade: WebSocket\r\n\
              Connection: keep-alive, Upgrade\r\nSec-WebSocket-Key: abc",
        )
        .unwrap();
        assert_eq!((r.method.as_str(), r.path.as_str()), ("GET", "/ws"));
        assert!(r.is_websocket());
        assert_eq!(r.header("sec-websocket-key"), Some("abc"));
        let plain = parse_head(b"GET / HTTP/1.0").unwrap();
        assert!(!plain.is_websocket());
        for bad in [
            &b""[..],
            b"GET",
            b"GET / HTTP/2",
            b"GET x HTTP/1.1",
            b"GET / HTTP/1.1 extra",
            b"GET / HTTP/1.1\r\nno colon",
            b"\xff\xfe / HTTP/1.1",
        ] {
            assert!(parse_head(bad).is_err(), "{bad:?}");
        }
    }

    async fn next<S>(ws: &mut WebSocketStream<S>) -> Bytes
    where
        S: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin,
    {
        loop {
            let m = tokio::time::timeout(Duration::from_secs(5), ws.next())
                .await
                .unwrap()
                .unwrap()
                .unwrap();
            if let Message::Binary(b) = m {
                return b;
            }
        }
    }

    async fn server() -> (SocketAddr, SceneHub, watch::Sender<bool>) {
        let hub = SceneHub::new(crate::view::Scene::new(60));
        let rest: Vec<glam::Vec3> = (0..64)
            .map(|i| glam::Vec3::new(i as f32 * 0.0625, 0.0, 0.0))
            .collect();
        hub.add_model(0, rest, &[[0, 1, 2], [2, 3, 4]]).unwrap();
        hub.add_car(5, 0).unwrap();
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (stop, stop_rx) = watch::channel(false);
        tokio::spawn(serve(listener, hub.clone(), stop_rx));
        (addr, hub, stop)
    }

    async fn raw(addr: SocketAddr, request: &[u8]) -> String {
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.write_all(request).await.unwrap();
        let mut out = Vec::new();
        let _ = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut out)).await;
        String::from_utf8_lossy(&out).into_owned()
    }

    #[tokio::test]
    async fn routes_and_bad_requests() {
        let (addr, _hub, stop) = server().await;
        let page = raw(addr, b"GET /?focus=damaged HTTP/1.1\r\nHost: x\r\n\r\n").await;
        assert!(page.starts_with("HTTP/1.1 200 OK\r\n"), "{page}");
        assert!(page.contains("text/html") && page.contains("view.js"));
        let js = raw(addr, b"GET /view.js HTTP/1.1\r\n\r\n").await;
        assert!(js.contains("webgl2"));
        let json = raw(addr, b"GET /scene.json HTTP/1.1\r\n\r\n").await;
        let body = json.split("\r\n\r\n").nth(1).unwrap();
        let v: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(v["cars"][0]["car"], 5);
        assert_eq!(v["cars"][0]["vertices"], 64);
        assert!(raw(addr, b"GET /nope HTTP/1.1\r\n\r\n")
            .await
            .starts_with("HTTP/1.1 404"));
        assert!(raw(addr, b"POST / HTTP/1.1\r\n\r\n")
            .await
            .starts_with("HTTP/1.1 405"));
        assert!(raw(addr, b"GET /ws HTTP/1.1\r\n\r\n")
            .await
            .starts_with("HTTP/1.1 400"));
        assert!(raw(addr, b"\x00\x01garbage\r\n\r\n")
            .await
            .starts_with("HTTP/1.1 400"));
        // A head longer than MAX_HEAD with no blank line: refused.
        let long = vec![b'a'; MAX_HEAD + 100];
        assert!(raw(addr, &long).await.starts_with("HTTP/1.1 400"));
        // The server still serves after all that.
        assert!(raw(addr, b"GET / HTTP/1.1\r\n\r\n")
            .await
            .starts_with("HTTP/1.1 200"));
        let _ = stop.send(true);
    }

    #[tokio::test]
    async fn a_page_gets_the_full_state_then_only_changes_over_a_real_websocket() {
        use crate::view::scene::kind;
        let (addr, hub, stop) = server().await;
        let mut p: Vec<glam::Vec3> = hub.with_scene(|s| s.positions(5).unwrap().to_vec());
        p[7].y += 0.1;
        hub.update_car(5, &p).unwrap();
        // A page connecting after the dent.
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
            .await
            .unwrap();
        let info = next(&mut ws).await;
        assert_eq!(info[0], kind::INFO);
        assert_eq!(next(&mut ws).await[0], kind::MODEL);
        let car = next(&mut ws).await;
        assert_eq!((car[0], car.len()), (kind::CAR, 16 + 64 * 8));
        // The dent is in the full state: vertex 7's displacement, 0.1 m.
        let d = u16::from_le_bytes([car[16 + 64 * 6 + 14], car[16 + 64 * 6 + 15]]);
        assert_eq!(d, 1000);
        assert_eq!(next(&mut ws).await[0], kind::READY);
        // Then one change: one range of two vertices, 12 + 8 + 2 × 8 bytes.
        p[8].y += 0.1;
        p[9].y += 0.1;
        hub.update_car(5, &p).unwrap();
        let r = next(&mut ws).await;
        assert_eq!((r[0], r.len()), (kind::RANGES, 36));
        assert_eq!(u32::from_le_bytes([r[12], r[13], r[14], r[15]]), 8);
        let _ = stop.send(true);
    }
}
