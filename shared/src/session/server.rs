//! The server's state machine for one client.

use std::collections::VecDeque;
use std::sync::Arc;

use super::{Channel, SessionError, SessionParams, SessionStats, Transmit};
use crate::wire::framing::{frame, FrameDecoder};
use crate::wire::transform::{pack_all, QTransform};
use crate::wire::{
    decode_client, encode_server, CarDamage, ClientMsg, DisconnectReason, KeyframeCar, ModelInfo,
    ServerMsg, MAX_CLIENT_FRAME, PROTOCOL_VERSION,
};
use crate::world::{CarId, CarInput, CarModel, World};

/// Datagram size assumed until the driver tells the real one.
const DEFAULT_DATAGRAM: usize = 1200;
/// Bytes of a damage or transforms datagram besides its cars.
const DATAGRAM_OVERHEAD: usize = 16;

/// What a server session asks of its driver.
#[derive(Clone, Debug, PartialEq)]
pub enum ServerEvent {
    /// The client said hello: check the token, then call
    /// [`ServerSession::accept`] or [`ServerSession::reject`].
    Hello {
        /// The token it presented.
        token: String,
    },
    /// The newest input for the client's car.
    Input {
        /// The car (always the client's own).
        car: CarId,
        /// The input, in range.
        input: CarInput,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    AwaitHello,
    AwaitAccept,
    Active,
    Closed(DisconnectReason),
}

/// Per-car replication state of this client.
#[derive(Clone, Copy, Debug, Default)]
struct CarState {
    /// The tick of the newest state the client holds (acknowledged, or a
    /// keyframe sent on the reliable stream); `None`: needs a keyframe.
    base: Option<u64>,
    /// Consecutive ticks the car has been sent as at rest.
    rest_sent: u32,
}

/// The server's view of one client (see the module docs).
#[derive(Debug)]
pub struct ServerSession {
    client: u32,
    params: SessionParams,
    phase: Phase,
    car: Option<CarId>,
    stream_in: FrameDecoder,
    events: VecDeque<ServerEvent>,
    out_stream: VecDeque<Vec<u8>>,
    out_datagrams: VecDeque<Vec<u8>>,
    models: Vec<Arc<CarModel>>,
    cars: Vec<CarState>,
    last_input: Option<u32>,
    datagrams_in: u32,
    max_datagram: usize,
    tick: u64,
    stats: SessionStats,
}

impl ServerSession {
    /// A session for client `client`, waiting for its hello.
    pub fn new(client: u32, params: SessionParams) -> Self {
        Self {
            client,
            params,
            phase: Phase::AwaitHello,
            car: None,
            stream_in: FrameDecoder::new(MAX_CLIENT_FRAME),
            events: VecDeque::new(),
            out_stream: VecDeque::new(),
            out_datagrams: VecDeque::new(),
            models: Vec::new(),
            cars: Vec::new(),
            last_input: None,
            datagrams_in: 0,
            max_datagram: DEFAULT_DATAGRAM,
            tick: 0,
            stats: SessionStats::default(),
        }
    }

    /// The client's id.
    pub fn client(&self) -> u32 {
        self.client
    }

    /// The car the client drives.
    pub fn car(&self) -> Option<CarId> {
        self.car
    }

    /// Bytes handed out so far, by kind.
    pub fn stats(&self) -> &SessionStats {
        &self.stats
    }

    /// Why the session closed, once it has: the driver closes the connection
    /// with [`DisconnectReason::code`] after sending what is queued.
    pub fn close_reason(&self) -> Option<DisconnectReason> {
        match self.phase {
            Phase::Closed(r) => Some(r),
            _ => None,
        }
    }

    /// Whether the client has been accepted and not closed.
    pub fn is_active(&self) -> bool {
        self.phase == Phase::Active
    }

    /// Closes the session: a disconnect message is queued on the stream.
    pub fn close(&mut self, reason: DisconnectReason) {
        if self.close_reason().is_some() {
            return;
        }
        self.phase = Phase::Closed(reason);
        self.out_datagrams.clear();
        self.queue_stream(&ServerMsg::Disconnect { reason }, StreamKind::Other);
    }

    fn fail(&mut self, e: SessionError) -> Result<(), SessionError> {
        self.close(e.reason());
        Err(e)
    }

    /// Bytes from the client's stream, in any chunking.
    pub fn handle_stream(&mut self, bytes: &[u8]) -> Result<(), SessionError> {
        if let Phase::Closed(r) = self.phase {
            return Err(SessionError::Closed(r));
        }
        if let Err(e) = self.stream_in.push(bytes) {
            return self.fail(SessionError::wire(e));
        }
        while let Some(f) = self.stream_in.next_frame() {
            let msg = match decode_client(&f, MAX_CLIENT_FRAME) {
                Ok(m) => m,
                Err(e) => return self.fail(SessionError::wire(e)),
            };
            match (msg, self.phase) {
                (ClientMsg::Hello { protocol, token }, Phase::AwaitHello) => {
                    if protocol != PROTOCOL_VERSION {
                        return self
                            .fail(SessionError::Protocol(DisconnectReason::ProtocolVersion));
                    }
                    self.phase = Phase::AwaitAccept;
                    self.events.push_back(ServerEvent::Hello { token });
                }
                (ClientMsg::Bye, _) => {
                    self.close(DisconnectReason::ClientLeft);
                    return Ok(());
                }
                _ => return self.fail(SessionError::Protocol(DisconnectReason::OutOfOrder)),
            }
        }
        Ok(())
    }

    /// One datagram from the client.
    pub fn handle_datagram(&mut self, bytes: &[u8]) -> Result<(), SessionError> {
        if let Phase::Closed(r) = self.phase {
            return Err(SessionError::Closed(r));
        }
        self.datagrams_in += 1;
        if self.datagrams_in > self.params.max_datagrams_per_tick {
            return self.fail(SessionError::Protocol(DisconnectReason::Flooding));
        }
        let msg = match decode_client(bytes, MAX_CLIENT_FRAME) {
            Ok(m) => m,
            Err(e) => return self.fail(SessionError::wire(e)),
        };
        if self.phase != Phase::Active {
            return self.fail(SessionError::Protocol(DisconnectReason::OutOfOrder));
        }
        match msg {
            ClientMsg::Input { seq, car, input } => {
                if self.car != Some(CarId(car)) {
                    return self.fail(SessionError::Protocol(DisconnectReason::NotYourCar));
                }
                let input = match input.to_input() {
                    Ok(i) => i,
                    Err(e) => return self.fail(SessionError::wire(e)),
                };
                // Newest wins (sequence numbers wrap).
                let newer = self
                    .last_input
                    .is_none_or(|last| seq.wrapping_sub(last) as i32 > 0);
                if newer {
                    self.last_input = Some(seq);
                    self.events.push_back(ServerEvent::Input {
                        car: CarId(car),
                        input,
                    });
                }
            }
            ClientMsg::Ack { cars } => {
                if cars.len() > self.cars.len() {
                    return self.fail(SessionError::Protocol(DisconnectReason::Malformed));
                }
                for (car, tick) in cars {
                    let Some(state) = self.cars.get_mut(car as usize) else {
                        return self.fail(SessionError::Protocol(DisconnectReason::Malformed));
                    };
                    if tick > self.tick {
                        return self.fail(SessionError::Protocol(DisconnectReason::Malformed));
                    }
                    // An ack older than a keyframe already sent changes nothing.
                    if let Some(base) = state.base {
                        state.base = Some(base.max(tick));
                    }
                }
            }
            ClientMsg::Hello { .. } | ClientMsg::Bye => {
                return self.fail(SessionError::Protocol(DisconnectReason::OutOfOrder));
            }
        }
        Ok(())
    }

    /// The next event for the driver.
    pub fn poll_event(&mut self) -> Option<ServerEvent> {
        self.events.pop_front()
    }

    /// Accepts the client after its hello; it drives `car` (or only watches).
    /// Queues the welcome, every model and car, and a keyframe of all damage.
    pub fn accept(&mut self, car: Option<CarId>, world: &World) {
        if self.phase != Phase::AwaitAccept {
            return;
        }
        self.phase = Phase::Active;
        self.car = car;
        self.tick = world.tick();
        let welcome = ServerMsg::Welcome {
            client: self.client,
            car: car.map(|c| c.0),
            tick_hz: self.params.tick_hz,
            tick: world.tick(),
        };
        self.queue_stream(&welcome, StreamKind::Other);
        self.sync_cars(world);
        self.send_keyframes(world);
    }

    /// Refuses the client after its hello.
    pub fn reject(&mut self, reason: DisconnectReason) {
        self.close(reason);
    }

    /// After every world tick: spawns, keyframes, damage deltas, transforms.
    pub fn on_tick(&mut self, world: &World) {
        self.datagrams_in = 0;
        if self.phase != Phase::Active {
            return;
        }
        self.tick = world.tick();
        self.sync_cars(world);
        if world.tick() % u64::from(self.params.damage_every_ticks.max(1)) == 0 {
            self.send_damage(world);
        }
        self.send_keyframes(world);
        self.send_transforms(world);
    }

    /// The next bytes to send; `max_datagram` is the connection's current
    /// datagram limit. Stream bytes come first.
    pub fn poll_transmit(&mut self, max_datagram: usize) -> Option<Transmit> {
        self.max_datagram = max_datagram.max(DATAGRAM_OVERHEAD * 4);
        if let Some(bytes) = self.out_stream.pop_front() {
            return Some(Transmit {
                channel: Channel::Stream,
                bytes,
            });
        }
        while let Some(bytes) = self.out_datagrams.pop_front() {
            if bytes.len() <= max_datagram {
                self.stats.datagrams += 1;
                return Some(Transmit {
                    channel: Channel::Datagram,
                    bytes,
                });
            }
        }
        None
    }

    fn queue_stream(&mut self, msg: &ServerMsg, kind: StreamKind) {
        let bytes = frame(&encode_server(msg));
        match kind {
            StreamKind::Keyframe => self.stats.keyframe_bytes += bytes.len() as u64,
            StreamKind::Other => self.stats.other_bytes += bytes.len() as u64,
        }
        self.out_stream.push_back(bytes);
    }

    /// Sends a model's render mesh, unless it is the built-in default car
    /// (every client has that) or too large to send (the server refuses
    /// such cars at start-up, see [`crate::wire::MeshData::new`]).
    fn queue_model_mesh(&mut self, model: &CarModel, model_id: u32) {
        if model.asset == crate::world::DEFAULT_ASSET {
            return;
        }
        if let Ok(mesh) = crate::wire::MeshData::new(model_id, &model.render_mesh) {
            self.queue_stream(&ServerMsg::Mesh(mesh), StreamKind::Other);
        }
    }

    /// Tells the client about cars (and their models) it has not seen.
    fn sync_cars(&mut self, world: &World) {
        for i in self.cars.len()..world.car_count() {
            let id = CarId(i as u32);
            let Ok(model) = world.model(id) else { continue };
            let model_id = match self.models.iter().position(|m| Arc::ptr_eq(m, model)) {
                Some(m) => m,
                None => {
                    self.models.push(model.clone());
                    let info = ModelInfo {
                        model: (self.models.len() - 1) as u32,
                        asset: model.asset.clone(),
                        mesh_digest: model.mesh_digest,
                        rest: model.control.rest.iter().map(|p| p.to_array()).collect(),
                        skin_alpha: self.params.skin_alpha,
                        skin_k: self.params.skin_k,
                    };
                    self.queue_stream(&ServerMsg::Model(info), StreamKind::Other);
                    self.queue_model_mesh(model, (self.models.len() - 1) as u32);
                    self.models.len() - 1
                }
            };
            let spawn = ServerMsg::Spawn {
                car: id.0,
                model: model_id as u32,
            };
            self.queue_stream(&spawn, StreamKind::Other);
            self.cars.push(CarState::default());
        }
    }

    /// Keyframes for cars that need one (new, or baseline too old).
    fn send_keyframes(&mut self, world: &World) {
        let tick = world.tick();
        let mut cars = Vec::new();
        for (i, state) in self.cars.iter_mut().enumerate() {
            let stale = state
                .base
                .is_none_or(|b| tick.saturating_sub(b) > self.params.keyframe_after_ticks);
            if !stale {
                continue;
            }
            let Ok(damage) = world.damage(CarId(i as u32)) else {
                continue;
            };
            // A car with changes since a stale base gets the keyframe; one
            // that has not changed since is already held by the client.
            let changed = state
                .base
                .is_none_or(|b| damage.changed_since(b).next().is_some());
            state.base = Some(tick);
            if changed {
                cars.push(KeyframeCar {
                    car: i as u32,
                    points: damage.points().to_vec(),
                    digest: damage.digest(),
                });
            }
        }
        if !cars.is_empty() {
            self.queue_stream(&ServerMsg::Keyframe { tick, cars }, StreamKind::Keyframe);
        }
    }

    /// Damage deltas against each car's baseline, packed into datagrams.
    fn send_damage(&mut self, world: &World) {
        let tick = world.tick();
        let budget = self.max_datagram.saturating_sub(DATAGRAM_OVERHEAD);
        let mut batch: Vec<CarDamage> = Vec::new();
        let mut batch_len = 0;
        for i in 0..self.cars.len() {
            let Some(base) = self.cars[i].base else {
                continue;
            };
            let Ok(damage) = world.damage(CarId(i as u32)) else {
                continue;
            };
            let points: Vec<_> = damage
                .changed_since(base)
                .map(|(p, q)| (p as u16, q))
                .collect();
            if points.is_empty() {
                continue;
            }
            let entry = CarDamage {
                car: i as u32,
                base,
                points,
                digest: damage.digest(),
            };
            let len = crate::codec::encode(&entry).map_or(usize::MAX, |b| b.len());
            if len > budget {
                // Too big for a datagram: this car gets a keyframe instead.
                self.cars[i].base = None;
                continue;
            }
            if batch_len + len > budget {
                self.flush_damage(tick, std::mem::take(&mut batch));
                batch_len = 0;
            }
            batch_len += len;
            batch.push(entry);
        }
        self.flush_damage(tick, batch);
    }

    fn flush_damage(&mut self, tick: u64, cars: Vec<CarDamage>) {
        if cars.is_empty() {
            return;
        }
        let bytes = encode_server(&ServerMsg::Damage { tick, cars });
        self.stats.damage_bytes += bytes.len() as u64;
        self.out_datagrams.push_back(bytes);
    }

    /// Transforms of the cars that move (and, a few times, of those that
    /// just came to rest).
    fn send_transforms(&mut self, world: &World) {
        let tick = world.tick();
        let n = self.cars.len();
        let per_datagram = (self
            .max_datagram
            .saturating_sub(DATAGRAM_OVERHEAD + n / 8 + 1)
            * 8
            / crate::wire::transform::TRANSFORM_BITS as usize)
            .max(1);
        let mut chosen: Vec<(usize, QTransform)> = Vec::new();
        for (i, state) in self.cars.iter_mut().enumerate() {
            let Ok(s) = world.snapshot(CarId(i as u32)) else {
                continue;
            };
            if s.at_rest {
                if state.rest_sent >= self.params.rest_repeats {
                    continue;
                }
                state.rest_sent += 1;
            } else {
                state.rest_sent = 0;
            }
            chosen.push((
                i,
                QTransform {
                    position: s.position,
                    rotation: s.rotation,
                    at_rest: s.at_rest,
                },
            ));
        }
        for group in chosen.chunks(per_datagram) {
            let mut mask = vec![0u8; n.div_ceil(8)];
            for (i, _) in group {
                mask[i / 8] |= 1 << (i % 8);
            }
            let transforms: Vec<QTransform> = group.iter().map(|(_, t)| *t).collect();
            let bytes = encode_server(&ServerMsg::Transforms {
                tick,
                mask,
                packed: pack_all(&transforms),
            });
            self.stats.transform_bytes += bytes.len() as u64;
            self.out_datagrams.push_back(bytes);
        }
    }
}

#[derive(Clone, Copy)]
enum StreamKind {
    Keyframe,
    Other,
}
