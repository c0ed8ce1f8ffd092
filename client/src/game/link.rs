//! The network side of a [`super::GameClient`]: one task that owns the
//! QUIC connection and only moves bytes between it and the game (channels
//! both ways). The protocol state lives on the game side
//! ([`super::Replica`]).

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bytes::Bytes;
use quinn::{Connection, ConnectionStats, VarInt};
use tokio::sync::{mpsc, Notify};

use crumple_shared::session::{Channel, Transmit};
use crumple_shared::wire::DisconnectReason;

use super::GameError;
use crate::bot::{client_endpoint, connect_with_backoff, HANDSHAKE_ATTEMPTS};
use crate::tls::Pin;

/// Items queued for the game at most (datagrams beyond it are dropped, as
/// a lossy link would; the stream waits).
pub(super) const TO_GAME_CAPACITY: usize = 4096;

/// From the network task to the game.
#[derive(Debug)]
pub(super) enum ToGame {
    /// The handshake is done, after this many retries.
    Connected { retries: u32 },
    /// Bytes of the server's stream.
    Stream(Bytes),
    /// A datagram and when it arrived.
    Datagram(Bytes, Instant),
    /// The connection ended.
    Ended {
        /// The close code, if it was one of ours (either side's).
        reason: Option<DisconnectReason>,
        /// What failed, if anything did.
        error: Option<GameError>,
        /// The transport's counters at the end.
        stats: Option<Box<ConnectionStats>>,
    },
}

/// From the game to the network task.
#[derive(Debug)]
pub(super) enum ToNet {
    /// Bytes to send.
    Send(Transmit),
    /// Close the connection with this reason (after what is queued).
    Close(DisconnectReason),
}

/// Both ends' shared state.
#[derive(Debug, Default)]
pub(super) struct Shared {
    /// Wakes the game's waiter when something arrives.
    pub(super) notify: Notify,
    /// The connection's current datagram limit (0: none yet).
    pub(super) max_datagram: AtomicUsize,
}

/// Runs one connection to its end; always sends [`ToGame::Ended`] last.
pub(super) async fn run(
    server: SocketAddr,
    pin: Pin,
    mut from_game: mpsc::UnboundedReceiver<ToNet>,
    to_game: mpsc::Sender<ToGame>,
    shared: Arc<Shared>,
) {
    let ended = match connect_and_run(server, pin, &mut from_game, &to_game, &shared).await {
        Ok((reason, stats)) => ToGame::Ended {
            reason,
            error: None,
            stats: Some(Box::new(stats)),
        },
        Err((e, stats)) => ToGame::Ended {
            reason: e.close_reason(),
            error: Some(e),
            stats: stats.map(Box::new),
        },
    };
    let _ = to_game.send(ended).await;
    shared.notify.notify_one();
}

type Outcome =
    Result<(Option<DisconnectReason>, ConnectionStats), (GameError, Option<ConnectionStats>)>;

async fn connect_and_run(
    server: SocketAddr,
    pin: Pin,
    from_game: &mut mpsc::UnboundedReceiver<ToNet>,
    to_game: &mpsc::Sender<ToGame>,
    shared: &Shared,
) -> Outcome {
    let endpoint = client_endpoint(server).map_err(|e| (GameError::from(e), None))?;
    let (conn, retries) = connect_with_backoff(&endpoint, server, pin, HANDSHAKE_ATTEMPTS)
        .await
        .map_err(|e| (GameError::from(e), None))?;
    let fail = |e: GameError, conn: &Connection| (e, Some(conn.stats()));
    let (mut send, mut recv) = conn
        .open_bi()
        .await
        .map_err(|e| fail(GameError::Connection(e), &conn))?;
    shared
        .max_datagram
        .store(conn.max_datagram_size().unwrap_or(0), Ordering::Relaxed);
    if to_game.send(ToGame::Connected { retries }).await.is_err() {
        conn.close(code(DisconnectReason::ClientLeft), b"bye");
        return Ok((None, conn.stats()));
    }
    shared.notify.notify_one();
    let mut stream_open = true;
    let outcome = loop {
        tokio::select! {
            msg = from_game.recv() => match msg {
                Some(ToNet::Send(t)) => match t.channel {
                    Channel::Datagram => {
                        // Newest wins; a full buffer drops the oldest.
                        let _ = conn.send_datagram(Bytes::from(t.bytes));
                    }
                    Channel::Stream => {
                        if let Err(e) = send.write_all(&t.bytes).await {
                            break Err(GameError::Write(e));
                        }
                    }
                },
                Some(ToNet::Close(reason)) => {
                    let _ = send.finish();
                    // Give the stream's last bytes (a goodbye) a moment.
                    let _ = tokio::time::timeout(Duration::from_millis(200), send.stopped()).await;
                    conn.close(code(reason), b"bye");
                    break Ok(Some(reason));
                }
                // The game dropped its client.
                None => {
                    conn.close(code(DisconnectReason::ClientLeft), b"bye");
                    break Ok(Some(DisconnectReason::ClientLeft));
                }
            },
            chunk = recv.read_chunk(64 * 1024, true), if stream_open => match chunk {
                Ok(Some(c)) => {
                    if to_game.send(ToGame::Stream(c.bytes)).await.is_err() {
                        break Ok(None);
                    }
                    shared.notify.notify_one();
                }
                // The server finished its stream: the close follows.
                Ok(None) => stream_open = false,
                Err(_) => stream_open = false,
            },
            dgram = conn.read_datagram() => match dgram {
                Ok(bytes) => {
                    shared
                        .max_datagram
                        .store(conn.max_datagram_size().unwrap_or(0), Ordering::Relaxed);
                    // A full queue drops it, as a lossy link would.
                    let _ = to_game.try_send(ToGame::Datagram(bytes, Instant::now()));
                    shared.notify.notify_one();
                }
                Err(e) => break match app_reason(&e) {
                    Some(r) => Ok(Some(r)),
                    None => Err(GameError::Connection(e)),
                },
            },
        }
    };
    let _ = tokio::time::timeout(Duration::from_secs(1), endpoint.wait_idle()).await;
    let stats = conn.stats();
    outcome.map(|r| (r, stats)).map_err(|e| (e, Some(stats)))
}

fn code(reason: DisconnectReason) -> VarInt {
    VarInt::from_u32(reason.code())
}

/// The reason of an application close (either side's), if it is ours.
fn app_reason(e: &quinn::ConnectionError) -> Option<DisconnectReason> {
    match e {
        quinn::ConnectionError::ApplicationClosed(a) => {
            DisconnectReason::from_code(a.error_code.into_inner())
        }
        quinn::ConnectionError::LocallyClosed => Some(DisconnectReason::ClientLeft),
        _ => None,
    }
}
