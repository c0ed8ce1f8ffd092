//! Hostile-input harnesses: each function feeds arbitrary bytes to one
//! parser or state machine that faces the network and checks what must
//! hold whatever the bytes are (no panic, a typed error, a closed session
//! that stays closed, bounded buffers). The `fuzz/` targets (cargo-fuzz,
//! nightly) and the property tests (`tests/hostile_input.rs`, proptest on
//! stable) run the same functions.
//!
//! What it is not for: production code paths; nothing here is called by
//! the server or the client.

use std::sync::Arc;

use crate::auth::{self, Keyring};
use crate::mesh::default_car;
use crate::session::{ClientSession, ServerEvent, ServerSession, SessionParams};
use crate::wire::framing::{frame, FrameDecoder};
use crate::wire::{
    decode_client, decode_server, encode_client, ClientMsg, Role, WireError, MAX_CLIENT_FRAME,
    MAX_DATAGRAM, MAX_SERVER_FRAME, PROTOCOL_VERSION,
};
use crate::world::{CarId, CarModel, Spawn, World, WorldError, WorldParams};

/// A violated invariant: the harness found a bug (fuzzers turn it into a
/// crash with this message).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invariant violated: {0}")]
pub struct Violation(pub String);

fn check(ok: bool, what: impl FnOnce() -> String) -> Result<(), Violation> {
    if ok {
        Ok(())
    } else {
        Err(Violation(what()))
    }
}

/// Both message decoders on `bytes`, under their limits and under a small
/// one: a message or a [`WireError`], never a panic; a decoded client
/// message re-encodes to bytes that decode to the same message.
pub fn decoders(bytes: &[u8]) -> Result<(), Violation> {
    for limit in [MAX_CLIENT_FRAME, 64] {
        if let Ok(msg) = decode_client(bytes, limit) {
            let again = decode_client(&encode_client(&msg), MAX_DATAGRAM);
            check(again.as_ref() == Ok(&msg), || {
                format!("client message does not round-trip: {msg:?} -> {again:?}")
            })?;
        }
    }
    for limit in [MAX_SERVER_FRAME, 64] {
        let _ = decode_server(bytes, limit);
    }
    Ok(())
}

/// The frame decoder on `bytes` cut into chunks whose sizes come from the
/// bytes themselves: the frames it yields are the prefix of the stream they
/// frame (frame headers included), in order, and none is over the limit.
pub fn frames(bytes: &[u8]) -> Result<(), Violation> {
    let (limit, stream) = match bytes.split_first() {
        Some((l, rest)) => (usize::from(*l) * 4, rest),
        None => return Ok(()),
    };
    let mut d = FrameDecoder::new(limit);
    let mut rebuilt = Vec::new();
    let mut rest = stream;
    let mut failed = None;
    while !rest.is_empty() {
        let n = usize::from(rest[0] % 17) + 1;
        let (chunk, tail) = rest.split_at(n.min(rest.len()));
        rest = tail;
        if let Err(e) = d.push(chunk) {
            failed = Some(e);
            break;
        }
        while let Some(f) = d.next_frame() {
            check(f.len() <= limit, || {
                format!("frame of {} over {limit}", f.len())
            })?;
            rebuilt.extend_from_slice(&frame(&f));
        }
    }
    check(stream.starts_with(&rebuilt), || {
        "frames are not the stream's prefix".to_owned()
    })?;
    if let Some(e) = failed {
        check(matches!(e, WireError::TooLarge { .. }), || {
            format!("frame decoder failed with {e:?}")
        })?;
    }
    Ok(())
}

/// `auth::verify` and [`Keyring::verify`] on `bytes` as a token: an error,
/// or claims whose token re-mints to the same bytes.
pub fn auth_verify(bytes: &[u8]) -> Result<(), Violation> {
    const SECRET: &[u8] = b"harness secret";
    let token = String::from_utf8_lossy(bytes);
    if let Ok(c) = auth::verify(SECRET, &token, 0) {
        let again = auth::mint(SECRET, &c.subject, c.expires_at);
        check(again.as_deref() == Ok(token.as_ref()), || {
            format!("{token:?} verified but re-mints to {again:?}")
        })?;
    }
    let ring = Keyring::parse("k1:harness secret,harness secret")
        .map_err(|e| Violation(format!("keyring: {e}")))?;
    if let Ok(c) = ring.verify(&token, 0) {
        let again = match &c.key_id {
            Some(k) => auth::mint_with_key(k, SECRET, &c.subject, c.expires_at),
            None => auth::mint(SECRET, &c.subject, c.expires_at),
        };
        check(again.as_deref() == Ok(token.as_ref()), || {
            format!("{token:?} verified but re-mints to {again:?}")
        })?;
    }
    // Arbitrary bytes as a keyring: parsed or refused, never a panic.
    let _ = Keyring::parse(&token);
    Ok(())
}

/// A small world for the session harnesses: two cars of 16 points.
pub fn scene() -> Result<World, WorldError> {
    let model = Arc::new(CarModel::new(&default_car(), 16, 1270.0)?);
    let mut w = World::new(WorldParams::default())?;
    for x in [0.0, 6.0] {
        w.spawn_car(
            model.clone(),
            Spawn {
                position: glam::Vec3::new(x, 0.0, 0.0),
                yaw: 0.0,
                speed_m_s: 0.0,
            },
        )?;
    }
    Ok(w)
}

/// One step of a session script, decoded from the fuzz bytes.
enum Op<'a> {
    Stream(&'a [u8]),
    Datagram(&'a [u8]),
    Tick,
    Poll(usize),
}

/// Splits `bytes` into operations: a tag byte, then for stream and
/// datagram operations a length byte and that many bytes.
fn ops(mut bytes: &[u8]) -> Vec<Op<'_>> {
    let mut out = Vec::new();
    while let Some((&tag, rest)) = bytes.split_first() {
        bytes = rest;
        match tag % 4 {
            0 | 1 => {
                let Some((&len, rest)) = bytes.split_first() else {
                    break;
                };
                let (payload, rest) = rest.split_at(usize::from(len).min(rest.len()));
                bytes = rest;
                out.push(if tag % 4 == 0 {
                    Op::Stream(payload)
                } else {
                    Op::Datagram(payload)
                });
            }
            2 => out.push(Op::Tick),
            _ => out.push(Op::Poll(usize::from(tag) * 8)),
        }
    }
    out
}

/// A [`ServerSession`] past a valid hello and accept (driving car 0), fed
/// the operations in `bytes`: every error is typed and closes the session
/// with its reason; a closed session stays closed and refuses everything;
/// nothing panics; no datagram it emits is larger than asked for.
pub fn server_session(world: &World, bytes: &[u8]) -> Result<(), Violation> {
    let mut s = ServerSession::new(1, SessionParams::default());
    let hello = frame(&encode_client(&ClientMsg::Hello {
        protocol: PROTOCOL_VERSION,
        token: String::new(),
        role: Role::Driver,
    }));
    s.handle_stream(&hello)
        .map_err(|e| Violation(format!("valid hello refused: {e}")))?;
    check(
        matches!(s.poll_event(), Some(ServerEvent::Hello { .. })),
        || "no hello event".to_owned(),
    )?;
    s.accept(Some(CarId(0)), world);
    drive_server(s, world, bytes)
}

/// A fresh [`ServerSession`] (no hello yet) fed the operations in `bytes`.
pub fn server_session_fresh(world: &World, bytes: &[u8]) -> Result<(), Violation> {
    drive_server(
        ServerSession::new(1, SessionParams::default()),
        world,
        bytes,
    )
}

fn drive_server(mut s: ServerSession, world: &World, bytes: &[u8]) -> Result<(), Violation> {
    let mut now_ms = 0;
    let mut deltas = crate::session::SharedDeltas::new();
    for op in ops(bytes) {
        let was_closed = s.close_reason();
        let r = match op {
            Op::Stream(b) => s.handle_stream(b),
            Op::Datagram(b) => {
                now_ms += 16;
                s.handle_datagram(now_ms, b)
            }
            Op::Tick => {
                s.on_tick(world, &mut deltas);
                Ok(())
            }
            Op::Poll(max) => {
                while let Some(t) = s.poll_transmit(max) {
                    if t.channel == crate::session::Channel::Datagram {
                        check(t.bytes.len() <= max, || {
                            format!("datagram of {} bytes for at most {max}", t.bytes.len())
                        })?;
                    }
                }
                Ok(())
            }
        };
        // Hellos are the driver's to answer: accept them (car 1) so the
        // script can go on into the active phase.
        while let Some(ev) = s.poll_event() {
            if let ServerEvent::Hello { .. } = ev {
                s.accept(Some(CarId(1)), world);
            }
        }
        if let Err(e) = r {
            check(
                s.close_reason() == Some(e.reason()) || was_closed.is_some(),
                || format!("error {e:?} but close reason {:?}", s.close_reason()),
            )?;
        }
        if let Some(reason) = was_closed {
            check(s.close_reason() == Some(reason), || {
                format!("closed with {reason:?}, then {:?}", s.close_reason())
            })?;
        }
    }
    Ok(())
}

/// A [`ClientSession`] fed the operations in `bytes` as if from a server,
/// until the first error (its driver then closes the connection): errors
/// are typed, a session closed by the server stays closed, nothing panics.
pub fn client_session(bytes: &[u8]) -> Result<(), Violation> {
    let mut c = ClientSession::new("token".to_owned());
    for op in ops(bytes) {
        let was_closed = c.close_reason();
        let r = match op {
            Op::Stream(b) => c.handle_stream(b),
            Op::Datagram(b) => c.handle_datagram(b),
            Op::Tick => {
                c.set_input(crate::world::CarInput {
                    throttle: 1.0,
                    brake: 0.0,
                    steer: -0.5,
                });
                Ok(())
            }
            Op::Poll(max) => {
                while c.poll_transmit(max).is_some() {}
                Ok(())
            }
        };
        while c.poll_event().is_some() {}
        if r.is_err() {
            // The client's driver closes the connection on an error; nothing
            // more arrives.
            return Ok(());
        }
        if let Some(reason) = was_closed {
            check(c.close_reason() == Some(reason), || {
                format!("closed with {reason:?}, then {:?}", c.close_reason())
            })?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn harness_scripts_reach_the_active_phase() {
        let w = scene().unwrap();
        // A valid input for car 0, a tick, a poll: no violation.
        let input = encode_client(&ClientMsg::Input {
            seq: 1,
            car: 0,
            input: crate::wire::WireInput::default(),
        });
        let mut script = vec![1, input.len() as u8];
        script.extend_from_slice(&input);
        script.extend_from_slice(&[2, 3]);
        server_session(&w, &script).unwrap();
        // Garbage on the stream: closed, no violation.
        server_session(&w, &[0, 3, 9, 9, 9, 2, 3, 0, 1, 1]).unwrap();
        client_session(&[0, 5, 1, 0, 0, 0, 7, 3, 1, 2, 0xff]).unwrap();
        frames(&[2, 4, 0, 0, 0, 1, 2, 3, 4, 200, 0, 0, 0]).unwrap();
        decoders(&input).unwrap();
        let t = auth::mint(b"harness secret", "ann", 5).unwrap();
        auth_verify(t.as_bytes()).unwrap();
    }
}
