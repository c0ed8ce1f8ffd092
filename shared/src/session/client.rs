//! The client's mirror of the server.

use std::collections::{BTreeMap, VecDeque};

use super::{Channel, SessionError, SessionStats, Transmit};
use crate::digest::Digest;
use crate::quant::QDisp;
use crate::wire::damage_code::{decode_delta, decode_header};
use crate::wire::framing::{frame, FrameDecoder};
use crate::wire::transform::{unpack_transforms, QTransform, QtCode};
use crate::wire::{
    decode_server, encode_client, CarDamage, ClientMsg, DisconnectReason, ModelInfo, Role,
    ServerMsg, WireInput, MAX_DATAGRAM, MAX_SERVER_FRAME, PROTOCOL_VERSION,
};
use crate::world::{digest_points, CarInput};

/// Most cars a client mirrors.
const MAX_CARS: usize = 4096;
/// Damage states kept per car (the server codes deltas against the one the
/// client acknowledged last; older ones are dropped once a newer baseline
/// is used).
const DAMAGE_HISTORY: usize = 32;
/// Transforms kept per car: more than the server's window of baselines
/// (48 ticks, at most one transform a tick).
pub(super) const TRANSFORM_HISTORY: usize = 64;

/// The parts of one car's split delta received so far.
#[derive(Clone, Debug)]
struct Assembly {
    tick: u64,
    base: u64,
    digest: [u8; 4],
    parts: Vec<Option<Vec<(u16, QDisp)>>>,
}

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
        /// Ticks the server had already been sending a newer state than the
        /// one held before (loss and repeats; 0 for keyframes, whose wait
        /// [`ClientEvent::Behind`] shows).
        stale_ticks: u32,
    },
    /// The server sent a car's state at `tick` that we cannot apply yet (our
    /// state is older than the delta's base): we are behind until a
    /// [`ClientEvent::Damage`] of that tick or later.
    Behind {
        /// The car.
        car: u32,
        /// The tick of the state the server sent.
        tick: u64,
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
    role: Role,
    closed: Option<DisconnectReason>,
    welcomed: bool,
    car: Option<u32>,
    tick_hz: u16,
    stream_in: FrameDecoder,
    out_stream: VecDeque<Vec<u8>>,
    acks: BTreeMap<u32, u64>,
    /// Damage rounds received (a damage datagram of a newer tick, or a
    /// keyframe) and the round the last ack message answered: one ack
    /// message per round at most, carrying every car.
    rx_round: u64,
    acked_round: u64,
    /// Ack datagrams of the current round still to send.
    ack_round_open: bool,
    newest_damage_tick: u64,
    input: Option<WireInput>,
    seq: u32,
    events: VecDeque<ClientEvent>,
    models: BTreeMap<u32, ModelInfo>,
    /// Render meshes received, by model.
    meshes: BTreeMap<u32, crate::wire::MeshData>,
    cars: BTreeMap<u32, MirrorCar>,
    /// Per car: damage states held, by tick, oldest first.
    damage_history: BTreeMap<u32, VecDeque<(u64, Vec<QDisp>)>>,
    /// Per car: a split delta being put together.
    partial: BTreeMap<u32, Assembly>,
    /// Per car: transforms received, by tick, ascending.
    transform_history: BTreeMap<u32, VecDeque<(u64, QtCode)>>,
    /// Newest transforms tick received and decoded, not yet acknowledged.
    transform_ack: u64,
    newest_transform_tick: u64,
    stats: SessionStats,
}

impl ClientSession {
    /// A driver's session that introduces itself with `token` (it gets a car
    /// if one is free).
    pub fn new(token: String) -> Self {
        Self::with_role(token, Role::Driver)
    }

    /// A spectator's session: it never gets a car, and mirrors every car.
    pub fn spectate(token: String) -> Self {
        Self::with_role(token, Role::Spectator)
    }

    /// A session that introduces itself with `token` as `role`.
    pub fn with_role(token: String, role: Role) -> Self {
        let hello = frame(&encode_client(&ClientMsg::Hello {
            protocol: PROTOCOL_VERSION,
            token,
            role,
        }));
        Self {
            role,
            closed: None,
            welcomed: false,
            car: None,
            tick_hz: 0,
            stream_in: FrameDecoder::new(MAX_SERVER_FRAME),
            out_stream: VecDeque::from([hello]),
            acks: BTreeMap::new(),
            rx_round: 0,
            acked_round: 0,
            ack_round_open: false,
            newest_damage_tick: 0,
            input: None,
            seq: 0,
            events: VecDeque::new(),
            models: BTreeMap::new(),
            meshes: BTreeMap::new(),
            cars: BTreeMap::new(),
            damage_history: BTreeMap::new(),
            partial: BTreeMap::new(),
            transform_history: BTreeMap::new(),
            transform_ack: 0,
            newest_transform_tick: 0,
            stats: SessionStats::default(),
        }
    }

    /// What we joined as.
    pub fn role(&self) -> Role {
        self.role
    }

    /// Whether the server has welcomed us.
    pub fn is_welcomed(&self) -> bool {
        self.welcomed
    }

    /// The car we drive, once welcomed (never one for a spectator).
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

    /// The next bytes to send: stream first, then the acks (one message per
    /// damage tick received at most, carrying every car; more only if they
    /// do not fit one datagram), then one input datagram.
    pub fn poll_transmit(&mut self, max_datagram: usize) -> Option<Transmit> {
        if let Some(bytes) = self.out_stream.pop_front() {
            return Some(Transmit {
                channel: Channel::Stream,
                bytes,
            });
        }
        let something = !self.acks.is_empty() || self.transform_ack > 0;
        if !self.ack_round_open && self.rx_round > self.acked_round && something {
            self.acked_round = self.rx_round;
            self.ack_round_open = true;
        }
        if self.ack_round_open {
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
            self.ack_round_open = !self.acks.is_empty();
            let transforms = std::mem::take(&mut self.transform_ack);
            return Some(self.datagram(&ClientMsg::Ack { cars, transforms }));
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
                    self.rx_round += 1;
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
                        c.digest = digest_points(&c.points);
                        let verified = c.digest == k.digest;
                        Self::verified(c, k.car, tick, (verified, 0), &mut self.events);
                        let h = self.damage_history.entry(k.car).or_default();
                        h.clear();
                        h.push_back((tick, c.points.clone()));
                        self.partial.remove(&k.car);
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
                if tick > self.newest_damage_tick {
                    self.newest_damage_tick = tick;
                    self.rx_round += 1;
                }
                for d in cars {
                    self.handle_car_damage(tick, d)?;
                }
            }
            ServerMsg::Transforms { tick, packed } => {
                self.stats.transform_bytes += bytes.len() as u64;
                let history = &self.transform_history;
                let lookup = |car: u32, t: u64| {
                    let h = history.get(&car)?;
                    h.iter().find(|(at, _)| *at == t).map(|(_, c)| *c)
                };
                let cars = unpack_transforms(&packed, tick, MAX_CARS, lookup)
                    .map_err(SessionError::wire)?;
                let mut all = true;
                for (id, code) in cars {
                    let Some(c) = self.cars.get_mut(&id) else {
                        all = false;
                        continue;
                    };
                    let Some(code) = code else {
                        all = false;
                        continue;
                    };
                    let h = self.transform_history.entry(id).or_default();
                    if h.iter().any(|(at, _)| *at == tick) {
                        continue; // a duplicate
                    }
                    let at = h.partition_point(|(at, _)| *at < tick);
                    h.insert(at, (tick, code));
                    if h.len() > TRANSFORM_HISTORY {
                        h.pop_front();
                    }
                    if c.transform.is_none_or(|(at, _)| at < tick) {
                        c.transform = Some((tick, code.transform()));
                    }
                }
                // Acknowledged only if every car in it is held: the server
                // codes the next ones against it.
                if all && tick > self.newest_transform_tick {
                    self.newest_transform_tick = tick;
                    self.transform_ack = tick;
                    self.rx_round += 1;
                }
            }
            _ => return Err(SessionError::Protocol(DisconnectReason::OutOfOrder)),
        }
        Ok(())
    }

    /// One car's entry of a damage message of `tick`.
    fn handle_car_damage(&mut self, tick: u64, d: CarDamage) -> Result<(), SessionError> {
        let header = decode_header(&d.packed).map_err(SessionError::wire)?;
        let Some(c) = self.cars.get_mut(&d.car) else {
            // A car whose spawn is still on its way on the stream.
            return Ok(());
        };
        let Some(held) = c.tick else { return Ok(()) };
        if held >= tick {
            // Already there: say so again (an ack may have been lost).
            self.acks.insert(d.car, held);
            return Ok(());
        }
        let Some(base) = tick.checked_sub(u64::from(header.base_ago)) else {
            return Err(SessionError::Protocol(DisconnectReason::Malformed));
        };
        let history = self.damage_history.entry(d.car).or_default();
        let Some(base_points) = history.iter().find(|(t, _)| *t == base).map(|(_, p)| p) else {
            // A baseline we do not hold yet (its keyframe is on the stream).
            self.events
                .push_back(ClientEvent::Behind { car: d.car, tick });
            return Ok(());
        };
        if base_points.len() != c.points.len() {
            return Err(SessionError::Protocol(DisconnectReason::Malformed));
        }
        let (_, points) = decode_delta(&d.packed, base_points).map_err(SessionError::wire)?;
        let mut state = base_points.clone();
        let mut announced = d.digest;
        if header.parts > 1 {
            let a = self.partial.entry(d.car).or_insert_with(|| Assembly {
                tick,
                base,
                digest: d.digest,
                parts: vec![None; header.parts as usize],
            });
            if a.tick > tick {
                return Ok(()); // an older tick than the one being put together
            }
            if a.tick < tick || a.base != base || a.parts.len() != header.parts as usize {
                *a = Assembly {
                    tick,
                    base,
                    digest: d.digest,
                    parts: vec![None; header.parts as usize],
                };
            }
            a.parts[header.part as usize] = Some(points);
            if a.parts.iter().any(Option::is_none) {
                return Ok(());
            }
            for (i, q) in a.parts.iter().flatten().flatten() {
                state[usize::from(*i)] = *q;
            }
            announced = a.digest;
            self.partial.remove(&d.car);
        } else {
            for (i, q) in points {
                state[usize::from(i)] = q;
            }
        }
        // Baselines only move forward: older states are no longer needed.
        while history.front().is_some_and(|(t, _)| *t < base) || history.len() >= DAMAGE_HISTORY {
            history.pop_front();
        }
        history.push_back((tick, state.clone()));
        c.points = state;
        c.tick = Some(tick);
        c.digest = digest_points(&c.points);
        let verified = CarDamage::short_digest(c.digest) == announced;
        Self::verified(
            c,
            d.car,
            tick,
            (verified, header.stale_ago),
            &mut self.events,
        );
        self.acks.insert(d.car, tick);
        Ok(())
    }

    fn verified(
        c: &mut MirrorCar,
        car: u32,
        tick: u64,
        (verified, stale_ticks): (bool, u32),
        events: &mut VecDeque<ClientEvent>,
    ) {
        if verified {
            c.checks_passed += 1;
        } else {
            c.checks_failed += 1;
        }
        events.push_back(ClientEvent::Damage {
            car,
            tick,
            verified,
            stale_ticks,
        });
    }
}
