//! The transport: one task accepts QUIC connections, one task per connection
//! reads its stream and datagrams (bounded, rate limited) and forwards the
//! bytes to the tick loop, one task per connection writes its stream.
//!
//! The tick loop owns every session; these tasks only move bytes. A task
//! that sees a violation (oversized datagram, flooding, timeout) closes its
//! own connection with a reason code and a log line and reports it; nothing
//! here can stop the server.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

use bytes::Bytes;
use quinn::{Connection, Endpoint, VarInt};
use tokio::sync::mpsc;
use tracing::{debug, warn};

use crumple_shared::wire::DisconnectReason;

use crate::admission::Admission;
use crate::limits::{Bucket, Limits};

/// What the transport tells the tick loop.
#[derive(Debug)]
pub enum NetEvent {
    /// A client finished the handshake and opened its stream.
    Opened {
        /// Connection id (unique for the server's lifetime).
        id: u32,
        /// The connection (for datagrams and closing).
        conn: Connection,
        /// Where its stream bytes go.
        writer: StreamWriter,
        /// The remote address.
        remote: SocketAddr,
        /// Its hello must have been accepted by then (from the accept).
        deadline: Instant,
    },
    /// Bytes from the client's stream, in order.
    Stream {
        /// Connection id.
        id: u32,
        /// The bytes.
        bytes: Bytes,
    },
    /// One datagram from the client.
    Datagram {
        /// Connection id.
        id: u32,
        /// The datagram.
        bytes: Bytes,
    },
    /// The connection is gone (closed by either side, or by a violation).
    Closed {
        /// Connection id.
        id: u32,
        /// The reason this side closed it with, if a transport limit did.
        reason: Option<DisconnectReason>,
        /// Why, for the log.
        detail: String,
    },
}

/// Closes `conn` with `reason` as the application close code.
pub fn close(conn: &Connection, reason: DisconnectReason) {
    conn.close(
        VarInt::from_u32(reason.code()),
        reason.to_string().as_bytes(),
    );
}

/// What the writer task of a stream does next.
#[derive(Debug)]
enum WriterCmd {
    /// Write these bytes.
    Bytes(Bytes),
    /// Finish the stream, wait (bounded) until the peer has it all, then
    /// close the connection with this reason.
    Close(Connection, DisconnectReason),
}

/// The sending half of a client's stream: a queue to its writer task with a
/// byte bound.
#[derive(Clone, Debug)]
pub struct StreamWriter {
    tx: mpsc::UnboundedSender<WriterCmd>,
    backlog: Arc<AtomicUsize>,
    limit: usize,
}

/// The client reads its stream too slowly: the backlog exceeded its bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("stream backlog over {0} bytes")]
pub struct Backlogged(pub usize);

impl StreamWriter {
    /// Queues bytes for the stream.
    pub fn send(&self, bytes: Vec<u8>) -> Result<(), Backlogged> {
        let len = bytes.len();
        let queued = self.backlog.fetch_add(len, Ordering::Relaxed) + len;
        if queued > self.limit {
            self.backlog.fetch_sub(len, Ordering::Relaxed);
            return Err(Backlogged(self.limit));
        }
        // A closed writer means the connection is going; its Closed event follows.
        let _ = self.tx.send(WriterCmd::Bytes(Bytes::from(bytes)));
        Ok(())
    }

    /// After what is queued has been delivered (or 500 ms have passed),
    /// closes `conn` with `reason`. The close happens within a second
    /// whatever the peer does: a peer that stops reading (its flow-control
    /// window full, the writer stuck) is closed by a timer.
    pub fn close_after_flush(&self, conn: &Connection, reason: DisconnectReason) {
        if self
            .tx
            .send(WriterCmd::Close(conn.clone(), reason))
            .is_err()
        {
            close(conn, reason);
            return;
        }
        let conn = conn.clone();
        tokio::spawn(async move {
            tokio::time::sleep(FLUSH_TIMEOUT * 2).await;
            // A no-op when the writer has closed it already.
            close(&conn, reason);
        });
    }

    /// Bytes queued and not yet written.
    pub fn backlog(&self) -> usize {
        self.backlog.load(Ordering::Relaxed)
    }
}

/// Accepts connections until the endpoint closes; spawns a task for each
/// one that [`Admission`] lets in and refuses the rest before their
/// handshake (one packet, no TLS work).
pub async fn accept_loop(
    endpoint: Endpoint,
    events: mpsc::Sender<NetEvent>,
    limits: Limits,
    admission: Arc<Admission>,
) {
    let mut next_id: u32 = 1;
    while let Some(incoming) = endpoint.accept().await {
        let id = next_id;
        next_id = next_id.wrapping_add(1).max(1);
        let accepted_at = Instant::now();
        let remote = incoming.remote_address();
        if admission.admit(id, remote.ip(), accepted_at).is_err() {
            incoming.refuse();
            continue;
        }
        let events = events.clone();
        let admission = admission.clone();
        let deadline = accepted_at + limits.hello_deadline;
        tokio::spawn(async move {
            let (reason, detail) =
                connection(id, remote, incoming, &events, limits, deadline).await;
            admission.release(id);
            let _ = events.send(NetEvent::Closed { id, reason, detail }).await;
        });
    }
    debug!("accept loop ended");
}

/// Runs one connection until it ends; returns the reason it was closed with
/// here (if a limit closed it) and why it ended.
async fn connection(
    id: u32,
    remote: SocketAddr,
    incoming: quinn::Incoming,
    events: &mpsc::Sender<NetEvent>,
    limits: Limits,
    deadline: Instant,
) -> (Option<DisconnectReason>, String) {
    match run_connection(id, remote, incoming, events, limits, deadline).await {
        Ok(detail) => (None, detail),
        Err((reason, detail)) => (Some(reason), detail),
    }
}

async fn run_connection(
    id: u32,
    remote: SocketAddr,
    incoming: quinn::Incoming,
    events: &mpsc::Sender<NetEvent>,
    limits: Limits,
    deadline: Instant,
) -> Result<String, (DisconnectReason, String)> {
    let until = tokio::time::Instant::from_std(deadline);
    let conn = match tokio::time::timeout_at(until, incoming).await {
        Ok(Ok(c)) => c,
        Ok(Err(e)) => return Ok(format!("handshake failed: {e}")),
        Err(_) => return Err((DisconnectReason::Timeout, "handshake timed out".to_owned())),
    };
    debug!(conn = id, %remote, "handshake done");
    let (send, mut recv) = match tokio::time::timeout_at(until, conn.accept_bi()).await {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return Ok(format!("closed before its stream: {e}")),
        Err(_) => {
            // Before authentication: debug only (a flood of these is counted
            // in the close metrics, not logged line by line).
            debug!(conn = id, %remote, "closing: no stream opened before the hello deadline");
            close(&conn, DisconnectReason::Timeout);
            return Err((DisconnectReason::Timeout, "no stream".to_owned()));
        }
    };
    let (tx, rx) = mpsc::unbounded_channel();
    let writer = StreamWriter {
        tx,
        backlog: Arc::new(AtomicUsize::new(0)),
        limit: limits.max_stream_backlog,
    };
    tokio::spawn(write_stream(send, rx, writer.backlog.clone()));
    let opened = NetEvent::Opened {
        id,
        remote,
        conn: conn.clone(),
        writer,
        deadline,
    };
    if events.send(opened).await.is_err() {
        return Ok("server stopping".to_owned());
    }
    debug!(conn = id, %remote, "connected");
    let now = Instant::now();
    let mut stream_bucket = Bucket::new(limits.stream_bytes_per_s, limits.stream_burst, now);
    let mut dgram_bucket = Bucket::new(limits.datagrams_per_s, limits.datagram_burst, now);
    let mut stream_open = true;
    loop {
        let violation = tokio::select! {
            chunk = recv.read_chunk(limits.max_chunk, true), if stream_open => match chunk {
                Ok(Some(chunk)) => {
                    if !stream_bucket.take(chunk.bytes.len() as f64, Instant::now()) {
                        Some((DisconnectReason::Flooding, "stream rate"))
                    } else if events.send(NetEvent::Stream { id, bytes: chunk.bytes }).await.is_err() {
                        return Ok("server stopping".to_owned());
                    } else {
                        None
                    }
                }
                Ok(None) => {
                    // The client finished its stream; datagrams may still come
                    // until it closes the connection.
                    stream_open = false;
                    None
                }
                Err(e) => return Ok(format!("stream: {e}")),
            },
            dgram = conn.read_datagram() => match dgram {
                Ok(bytes) => {
                    if bytes.len() > limits.max_datagram {
                        Some((DisconnectReason::TooLarge, "datagram size"))
                    } else if !dgram_bucket.take(1.0, Instant::now()) {
                        Some((DisconnectReason::Flooding, "datagram rate"))
                    } else if events.send(NetEvent::Datagram { id, bytes }).await.is_err() {
                        return Ok("server stopping".to_owned());
                    } else {
                        None
                    }
                }
                Err(e) => return Ok(format!("{e}")),
            },
        };
        if let Some((reason, what)) = violation {
            warn!(conn = id, %remote, code = reason.code(), %reason, what, "closing connection");
            close(&conn, reason);
            return Err((reason, format!("{reason} ({what})")));
        }
    }
}

async fn write_stream(
    mut send: quinn::SendStream,
    mut rx: mpsc::UnboundedReceiver<WriterCmd>,
    backlog: Arc<AtomicUsize>,
) {
    // After a failed write (the peer stopped or reset its stream) the
    // remaining bytes are dropped, but a queued close still closes.
    let mut broken = false;
    while let Some(cmd) = rx.recv().await {
        match cmd {
            WriterCmd::Bytes(bytes) => {
                let len = bytes.len();
                if !broken && send.write_chunk(bytes).await.is_err() {
                    broken = true;
                }
                backlog.fetch_sub(len, Ordering::Relaxed);
            }
            WriterCmd::Close(conn, reason) => {
                if !broken {
                    let _ = send.finish();
                    let _ = tokio::time::timeout(FLUSH_TIMEOUT, send.stopped()).await;
                }
                close(&conn, reason);
                return;
            }
        }
    }
    let _ = send.finish();
}

/// Longest wait for a closing stream to be delivered.
const FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_millis(500);
