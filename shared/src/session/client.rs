//! The client's mirror of the server.

use std::collections::{BTreeMap, VecDeque};

use super::{Channel, SessionError, SessionStats, Transmit};
use crate::digest::Digest;
use crate::quant::QDisp;
use crate::wire::framing::{frame, FrameDecoder};
use crate::wire::transform::{unpack_all, QTransform};
use crate::wire::{
    decode_server, encode_client, ClientMsg, DisconnectReason, ModelInfo, ServerMsg, WireInput,
    MAX_DATAGRAM, MAX_SERVER_FRAME, PROTOCOL_VERSION,
};
use crate::world::{digest_points, CarInput};

/// Most cars a client mirrors.
const MAX_CARS: usize = 4096;

/// What happened, for the client's driver.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientEvent {
    /// The server accepted us.
    Welcome {
        /// Our client id.
        client: u32,
        /// The car we drive.
        car: Option<u32>,
    },
    /// A car exists (its model is known).
    Spawned {
        /// The car.
        car: u32,
    },
    /// A car's damage state moved to `tick`; `verified`: its digest equals
    /// the server's for that tick.
    Damage {
        /// The car.
        car: u32,
        /// The tick now held.
        tick: u64,
        /// Digest check.
        verified: bool,
    },
    /// The server closed the session.
    Closed {
        /// Why.
        reason: DisconnectReason,
    },
}

/// One mirrored car.
#[derive(Clone, Debug, PartialEq)]
pub struct MirrorCar {
    /// Its model id.
    pub model: u32,
    /// Quantised damage, one entry per control point.
    pub points: Vec<QDisp>,
    /// Tick of the damage state held (`None` before the first keyframe).
    pub tick: Option<u64>,
    /// Digest of `points`.
    pub digest: Digest,
    /// Digest checks passed and failed.
    pub checks_passed: u64,
    /// Digest checks failed.
    pub checks_failed: u64,
    /// Newest transform and its tick.
    pub transform: Option<(u64, QTransform)>,
}

/// The client's protocol state machine (see the module docs).
#[derive(Debug)]
pub struct ClientSession {
    closed: Option<DisconnectReason>,
    welcomed: bool,
    car: Option<u32>,
    tick_hz: u16,
    stream_in: FrameDecoder,
    out_stream: VecDeque<Vec<u8>>,
    acks: BTreeMap<u32, u64>,
    input: Option<WireInput>,
    seq: u32,
    events: VecDeque<ClientEvent>,
    models: BTreeMap<u32, ModelInfo>,
    /// Render meshes received, by model.
    meshes: BTreeMap<u32, crate::wire::MeshData>,
    cars: BTreeMap<u32, MirrorCar>,
    stats: SessionStats,
}

impl ClientSession {
    /// A session that introduces itself with `token`.
    pub fn new(token: String) -> Self {
        let hello = frame(&encode_client(&ClientMsg::Hello {
            protocol: PROTOCOL_VERSION,
            token,
        }));
        Self {
            closed: None,
            welcomed: false,
            car: None,
            tick_hz: 0,
            stream_in: FrameDecoder::new(MAX_SERVER_FRAME),
            out_stream: VecDeque::from([hello]),
            acks: BTreeMap::new(),
            input: None,
            seq: 0,
            events: VecDeque::new(),
            models: BTreeMap::new(),
            meshes: BTreeMap::new(),
            cars: BTreeMap::new(),
            stats: SessionStats::default(),
        }
    }

    /// The car we drive, once welcomed.
    pub fn car(&self) -> Option<u32> {
        self.car
    }

    /// Server ticks per second, once welcomed.
    pub fn tick_hz(&self) -> u16 {
        self.tick_hz
    }

    /// Why the server closed the session, if it did.
    pub fn close_reason(&self) -> Option<DisconnectReason> {
        self.closed
    }

    /// Bytes received, by kind.
    pub fn stats(&self) -> &SessionStats {
        &self.stats
    }

    /// The known models.
    pub fn models(&self) -> &BTreeMap<u32, ModelInfo> {
        &self.models
    }

    /// The render mesh the server sent for `model`, if it sent one (it
    /// does for every model but the built-in default car).
    pub fn mesh(&self, model: u32) -> Option<&crate::wire::MeshData> {
        self.meshes.get(&model)
    }

    /// The mirrored cars, by id.
    pub fn cars(&self) -> &BTreeMap<u32, MirrorCar> {
        &self.cars
    }

    /// Says goodbye on the stream.
    pub fn leave(&mut self) {
        self.out_stream
            .push_back(frame(&encode_client(&ClientMsg::Bye)));
    }

    /// The input to send with the next transmit.
    pub fn set_input(&mut self, input: CarInput) {
        self.input = Some(WireInput::from_input(input));
    }

    /// The next event.
    pub fn poll_event(&mut self) -> Option<ClientEvent> {
        self.events.pop_front()
    }

    /// The next bytes to send: stream first, then one ack datagram, then one
    /// input datagram.
    pub fn poll_transmit(&mut self, max_datagram: usize) -> Option<Transmit> {
        if let Some(bytes) = self.out_stream.pop_front() {
            return Some(Transmit {
                channel: Channel::Stream,
                bytes,
            });
        }
        if !self.acks.is_empty() {
            let per_datagram = (max_datagram.saturating_sub(8) / 14).max(1);
            let cars: Vec<(u32, u64)> = self
                .acks
                .iter()
                .take(per_datagram)
                .map(|(c, t)| (*c, *t))
                .collect();
            for (c, _) in &cars {
                self.acks.remove(c);
            }
            return Some(self.datagram(&ClientMsg::Ack { cars }));
        }
        if let (Some(input), Some(car), true) = (self.input.take(), self.car, self.welcomed) {
            self.seq = self.seq.wrapping_add(1);
            return Some(self.datagram(&ClientMsg::Input {
                seq: self.seq,
                car,
                input,
            }));
        }
        None
    }

    fn datagram(&mut self, msg: &ClientMsg) -> Transmit {
        let bytes = encode_client(msg);
        self.stats.other_bytes += bytes.len() as u64;
        self.stats.datagrams += 1;
        Transmit {
            channel: Channel::Datagram,
            bytes,
        }
    }

    /// Bytes from the server's stream, in any chunking.
    pub fn handle_stream(&mut self, bytes: &[u8]) -> Result<(), SessionError> {
        if let Some(r) = self.closed {
            return Err(SessionError::Closed(r));
        }
        self.stream_in.push(bytes).map_err(SessionError::wire)?;
        while let Some(f) = self.stream_in.next_frame() {
            let msg = decode_server(&f, MAX_SERVER_FRAME).map_err(SessionError::wire)?;
            match msg {
                ServerMsg::Welcome {
                    client,
                    car,
                    tick_hz,
                    ..
                } => {
                    self.welcomed = true;
                    self.car = car;
                    self.tick_hz = tick_hz;
                    self.stats.other_bytes += f.len() as u64;
                    self.events.push_back(ClientEvent::Welcome { client, car });
                }
                ServerMsg::Model(m) => {
                    self.stats.other_bytes += f.len() as u64;
                    if m.rest.is_empty() || m.rest.len() > u16::MAX as usize {
                        return Err(SessionError::Protocol(DisconnectReason::Malformed));
                    }
                    self.models.insert(m.model, m);
                }
                ServerMsg::Spawn { car, model } => {
                    self.stats.other_bytes += f.len() as u64;
                    let Some(m) = self.models.get(&model) else {
                        return Err(SessionError::Protocol(DisconnectReason::Malformed));
                    };
                    if self.cars.len() >= MAX_CARS && !self.cars.contains_key(&car) {
                        return Err(SessionError::Protocol(DisconnectReason::TooLarge));
                    }
                    let points = vec![QDisp::ZERO; m.rest.len()];
                    self.cars.insert(
                        car,
                        MirrorCar {
                            model,
                            digest: digest_points(&points),
                            points,
                            tick: None,
                            checks_passed: 0,
                            checks_failed: 0,
                            transform: None,
                        },
                    );
                    self.events.push_back(ClientEvent::Spawned { car });
                }
                ServerMsg::Keyframe { tick, cars } => {
                    self.stats.keyframe_bytes += f.len() as u64;
                    for k in cars {
                        let Some(c) = self.cars.get_mut(&k.car) else {
                            return Err(SessionError::Protocol(DisconnectReason::Malformed));
                        };
                        if k.points.len() != c.points.len() {
                            return Err(SessionError::Protocol(DisconnectReason::Malformed));
                        }
                        if c.tick.is_some_and(|t| t >= tick) {
                            continue;
                        }
                        c.points = k.points;
                        c.tick = Some(tick);
                        Self::verify(c, k.car, tick, k.digest, &mut self.events);
                        self.acks.insert(k.car, tick);
                    }
                }
                ServerMsg::Mesh(m) => {
                    self.stats.other_bytes += f.len() as u64;
                    // Once per known model.
                    if !self.models.contains_key(&m.model) || self.meshes.contains_key(&m.model) {
                        return Err(SessionError::Protocol(DisconnectReason::OutOfOrder));
                    }
                    self.meshes.insert(m.model, m);
                }
                ServerMsg::Disconnect { reason } => {
                    self.closed = Some(reason);
                    self.events.push_back(ClientEvent::Closed { reason });
                    return Ok(());
                }
                ServerMsg::Damage { .. } | ServerMsg::Transforms { .. } => {
                    return Err(SessionError::Protocol(DisconnectReason::OutOfOrder));
                }
            }
        }
        Ok(())
    }

    /// One datagram from the server.
    pub fn handle_datagram(&mut self, bytes: &[u8]) -> Result<(), SessionError> {
        if let Some(r) = self.closed {
            return Err(SessionError::Closed(r));
        }
        let msg = decode_server(bytes, MAX_DATAGRAM).map_err(SessionError::wire)?;
        match msg {
            ServerMsg::Damage { tick, cars } => {
                self.stats.damage_bytes += bytes.len() as u64;
                for d in cars {
                    let Some(c) = self.cars.get_mut(&d.car) else {
                        // A car whose spawn is still on its way on the stream.
                        continue;
                    };
                    let Some(held) = c.tick else { continue };
                    if held >= tick {
                        // Already there: say so again (an ack may have been lost).
                        self.acks.insert(d.car, held);
                        continue;
                    }
                    if held < d.base {
                        // Waiting for a keyframe from the stream.
                        continue;
                    }
                    if d.points.iter().any(|(i, _)| *i as usize >= c.points.len()) {
                        return Err(SessionError::Protocol(DisconnectReason::Malformed));
                    }
                    for (i, q) in d.points {
                        c.points[i as usize] = q;
                    }
                    c.tick = Some(tick);
                    Self::verify(c, d.car, tick, d.digest, &mut self.events);
                    self.acks.insert(d.car, tick);
                }
            }
            ServerMsg::Transforms { tick, mask, packed } => {
                self.stats.transform_bytes += bytes.len() as u64;
                let ids: Vec<u32> = (0..mask.len() * 8)
                    .filter(|i| mask[i / 8] & (1 << (i % 8)) != 0)
                    .map(|i| i as u32)
                    .collect();
                let transforms = unpack_all(&packed, ids.len()).map_err(SessionError::wire)?;
                for (id, t) in ids.into_iter().zip(transforms) {
                    if let Some(c) = self.cars.get_mut(&id) {
                        if c.transform.is_none_or(|(at, _)| at < tick) {
                            c.transform = Some((tick, t));
                        }
                    }
                }
            }
            _ => return Err(SessionError::Protocol(DisconnectReason::OutOfOrder)),
        }
        Ok(())
    }

    fn verify(
        c: &mut MirrorCar,
        car: u32,
        tick: u64,
        announced: Digest,
        events: &mut VecDeque<ClientEvent>,
    ) {
        c.digest = digest_points(&c.points);
        let verified = c.digest == announced;
        if verified {
            c.checks_passed += 1;
        } else {
            c.checks_failed += 1;
        }
        events.push_back(ClientEvent::Damage {
            car,
            tick,
            verified,
        });
    }
}
