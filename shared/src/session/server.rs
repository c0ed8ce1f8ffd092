//! The server's state machine for one client.

use std::collections::VecDeque;
use std::sync::Arc;

use super::rate::TokenBucket;
use super::shared_deltas::{CarNow, ChangedPoints, Delta, DeltaKey, SharedDeltas};
use super::source::ReplicaSource;
use super::{Channel, SessionError, SessionParams, SessionStats, Transmit};
use crate::quant::QDisp;
use crate::wire::framing::{frame, FrameDecoder};
use crate::wire::transform::{entry_bits, pack_transforms, TransformEntry, TransformRef};
use crate::wire::{
    decode_client, encode_server, hello_protocol, CarDamage, ClientMsg, DisconnectReason,
    KeyframeCar, ModelInfo, QtCode, Role, ServerMsg, MAX_CLIENT_FRAME, PROTOCOL_VERSION,
};
use crate::world::{CarId, CarInput, CarModel};

/// Datagram size assumed until the driver tells the real one.
const DEFAULT_DATAGRAM: usize = 1200;
/// Bytes of a damage or transforms datagram besides its cars.
const DATAGRAM_OVERHEAD: usize = 16;
/// Bytes of one car's damage entry besides its packed points.
const CAR_DAMAGE_OVERHEAD: usize = 8;
/// Unacknowledged damage sends remembered per car, and transforms messages.
const IN_FLIGHT: usize = 32;
/// Transforms are coded only against baselines at most this many ticks old
/// (the client keeps more than that; see `client::TRANSFORM_HISTORY`).
pub(super) const TRANSFORM_WINDOW_TICKS: u64 = 48;
/// Priority a tick of the client's own car, and at most of a car next to it
/// (falling off with distance over [`NEAR_M`]); any other car gains 1.
const OWN_PRIORITY: f64 = 8.0;
const NEAR_PRIORITY: f64 = 4.0;
const NEAR_M: f32 = 20.0;
/// Extra priority a tick of a car with damage to send: damage is permanent
/// state every client must end up holding, a transform is soon replaced.
const DAMAGE_PRIORITY: f64 = 2.0;

/// What a server session asks of its driver.
#[derive(Clone, Debug, PartialEq)]
pub enum ServerEvent {
    /// The client said hello: check the token, then call
    /// [`ServerSession::accept`] or [`ServerSession::reject`].
    Hello {
        /// The token it presented.
        token: String,
        /// What it joins as: a [`Role::Spectator`] is accepted with no car
        /// (`accept(None, ..)`).
        role: Role,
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
#[derive(Clone, Debug, Default)]
struct CarState {
    /// The tick of the newest damage state the client holds (acknowledged,
    /// or a keyframe sent on the reliable stream); `None`: needs a keyframe.
    base: Option<u64>,
    /// The damage state at `base`.
    acked: Vec<QDisp>,
    /// Damage sent since: `(tick, every point changed after the baseline
    /// of then, with its value at tick)`.
    in_flight: VecDeque<(u64, ChangedPoints)>,
    /// The two newest acknowledged transforms, newest last.
    t_acked: [Option<(u64, QtCode)>; 2],
    /// Priority accumulated while waiting to be sent.
    priority: f64,
    /// The tick the last delta went out and the baseline it was against.
    last_sent: Option<(u64, u64)>,
    /// The tick a state newer than the baseline was first sent.
    newer_since: Option<u64>,
}

/// A car with something to send this tick.
#[derive(Debug)]
struct Wanted {
    priority: f64,
    car: usize,
    damage: Option<Arc<Delta>>,
    transform: Option<TransformEntry>,
    /// Bytes the transform costs (0 without one).
    transform_bytes: usize,
    /// Bytes it costs, damage and transform.
    bytes: usize,
}

/// Buffers `replicate` keeps from one tick to the next (empty between
/// ticks), so that a tick allocates only the datagrams it sends.
#[derive(Debug, Default)]
struct Scratch {
    wanted: Vec<Wanted>,
    damage: Vec<CarDamage>,
    batch: Vec<CarDamage>,
    transforms: Vec<TransformEntry>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DatagramKind {
    Damage,
    Transforms,
}

/// The server's view of one client (see the module docs).
#[derive(Debug)]
pub struct ServerSession {
    client: u32,
    params: SessionParams,
    phase: Phase,
    role: Role,
    car: Option<CarId>,
    stream_in: FrameDecoder,
    events: VecDeque<ServerEvent>,
    out_stream: VecDeque<Vec<u8>>,
    out_datagrams: VecDeque<(DatagramKind, Vec<u8>)>,
    models: Vec<Arc<CarModel>>,
    cars: Vec<CarState>,
    /// Transforms messages sent: `(tick, [(car, transform)])`.
    sent_transforms: VecDeque<(u64, Vec<(u32, QtCode)>)>,
    /// Datagram bytes the budget allows now (negative: in debt).
    allowance: i64,
    /// The tick since which the client owes an acknowledgement.
    waiting_since: Option<u64>,
    last_input: Option<u32>,
    datagrams_in: TokenBucket,
    max_datagram: usize,
    tick: u64,
    stats: SessionStats,
    scratch: Scratch,
}

impl ServerSession {
    /// A session for client `client`, waiting for its hello.
    pub fn new(client: u32, params: SessionParams) -> Self {
        Self {
            client,
            params,
            phase: Phase::AwaitHello,
            role: Role::Driver,
            car: None,
            stream_in: FrameDecoder::new(MAX_CLIENT_FRAME),
            events: VecDeque::new(),
            out_stream: VecDeque::new(),
            out_datagrams: VecDeque::new(),
            models: Vec::new(),
            cars: Vec::new(),
            sent_transforms: VecDeque::new(),
            allowance: 0,
            waiting_since: None,
            last_input: None,
            datagrams_in: TokenBucket::new(params.datagram_rate_hz, params.datagram_burst),
            max_datagram: DEFAULT_DATAGRAM,
            tick: 0,
            stats: SessionStats::default(),
            scratch: Scratch::default(),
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

    /// What the client said it joins as (a driver until its hello).
    pub fn role(&self) -> Role {
        self.role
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
                // A hello of another version need not decode as ours.
                Err(_)
                    if self.phase == Phase::AwaitHello
                        && hello_protocol(&f).is_some_and(|p| p != PROTOCOL_VERSION) =>
                {
                    return self.fail(SessionError::Protocol(DisconnectReason::ProtocolVersion));
                }
                Err(e) => return self.fail(SessionError::wire(e)),
            };
            match (msg, self.phase) {
                (
                    ClientMsg::Hello {
                        protocol,
                        token,
                        role,
                    },
                    Phase::AwaitHello,
                ) => {
                    if protocol != PROTOCOL_VERSION {
                        return self
                            .fail(SessionError::Protocol(DisconnectReason::ProtocolVersion));
                    }
                    self.phase = Phase::AwaitAccept;
                    self.role = role;
                    self.events.push_back(ServerEvent::Hello { token, role });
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

    /// One datagram from the client, received at `now_ms` (any clock the
    /// driver likes, in milliseconds; it rate-limits the client).
    pub fn handle_datagram(&mut self, now_ms: u64, bytes: &[u8]) -> Result<(), SessionError> {
        if let Phase::Closed(r) = self.phase {
            return Err(SessionError::Closed(r));
        }
        if !self.datagrams_in.take(now_ms) {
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
            ClientMsg::Ack { cars, transforms } => {
                if cars.len() > self.cars.len() || transforms > self.tick {
                    return self.fail(SessionError::Protocol(DisconnectReason::Malformed));
                }
                for (car, tick) in cars {
                    let Some(state) = self.cars.get_mut(car as usize) else {
                        return self.fail(SessionError::Protocol(DisconnectReason::Malformed));
                    };
                    if tick > self.tick {
                        return self.fail(SessionError::Protocol(DisconnectReason::Malformed));
                    }
                    state.ack_damage(tick);
                }
                if transforms > 0 {
                    self.ack_transforms(transforms);
                }
                self.waiting_since = None;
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

    /// Accepts the client after its hello; it drives `car` (or only watches:
    /// a [`Role::Spectator`] is always given none, whatever `car` says).
    /// Queues the welcome, every model and car, and a keyframe of all damage.
    pub fn accept(&mut self, car: Option<CarId>, world: &dyn ReplicaSource) {
        if self.phase != Phase::AwaitAccept {
            return;
        }
        let car = car.filter(|_| self.role == Role::Driver);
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

    /// After every world tick: spawns, keyframes, then damage deltas and
    /// transforms within the budget, by priority.
    /// Datagrams of earlier ticks not yet sent are dropped (and their bytes
    /// given back to the budget): deltas carry every change since the
    /// baseline and transforms are newest-wins, so a driver catching up
    /// after a stall sends the newest state, not a backlog.
    ///
    /// `deltas` holds this tick's encoded damage deltas: pass the same one
    /// to every session of the world, so that clients with the same
    /// baseline share one encoding (the bytes are the same either way).
    pub fn on_tick(&mut self, world: &dyn ReplicaSource, deltas: &mut SharedDeltas) {
        if self.phase != Phase::Active {
            return;
        }
        for (_, d) in self.out_datagrams.drain(..) {
            self.allowance += d.len() as i64;
        }
        self.tick = world.tick();
        let per_tick =
            i64::from(self.params.budget_bytes_per_s) / i64::from(self.params.tick_hz.max(1));
        self.allowance = (self.allowance + per_tick).min(self.allowance_cap());
        if let Some(since) = self.waiting_since {
            if self.tick.saturating_sub(since) > self.params.ack_timeout_ticks {
                self.close(DisconnectReason::AckTimeout);
                return;
            }
        }
        self.sync_cars(world);
        self.send_keyframes(world);
        self.replicate(world, deltas);
    }

    /// The most the budget saves up: a few ticks, and at least two full
    /// datagrams.
    fn allowance_cap(&self) -> i64 {
        let per_tick =
            i64::from(self.params.budget_bytes_per_s) / i64::from(self.params.tick_hz.max(1));
        (4 * per_tick).max(2 * self.max_datagram as i64)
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
        while let Some((kind, bytes)) = self.out_datagrams.pop_front() {
            if bytes.len() <= max_datagram {
                self.stats.datagrams += 1;
                match kind {
                    DatagramKind::Damage => self.stats.damage_bytes += bytes.len() as u64,
                    DatagramKind::Transforms => self.stats.transform_bytes += bytes.len() as u64,
                }
                return Some(Transmit {
                    channel: Channel::Datagram,
                    bytes,
                });
            }
            // Too large for the path after all: given back to the budget.
            self.allowance += bytes.len() as i64;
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
    fn sync_cars(&mut self, world: &dyn ReplicaSource) {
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

    /// Keyframes for cars that need one: new to the client, or with a change
    /// the client has not acknowledged for longer than the ack window. A
    /// baseline moves only with an ack or a keyframe that carries it, never
    /// silently: a car unchanged since its baseline keeps it, however old.
    fn send_keyframes(&mut self, world: &dyn ReplicaSource) {
        let tick = world.tick();
        let mut cars = Vec::new();
        for (i, state) in self.cars.iter_mut().enumerate() {
            let Ok(damage) = world.damage(CarId(i as u32)) else {
                continue;
            };
            let needs = match state.base {
                None => true,
                Some(b) => damage.oldest_change_after(b).is_some_and(|first| {
                    tick.saturating_sub(first) > self.params.keyframe_after_ticks
                }),
            };
            if !needs {
                continue;
            }
            state.base = Some(tick);
            state.acked = damage.points().to_vec();
            state.in_flight.clear();
            state.newer_since = None;
            cars.push(KeyframeCar {
                car: i as u32,
                points: damage.points().to_vec(),
                digest: damage.digest(),
            });
        }
        if !cars.is_empty() {
            self.queue_stream(&ServerMsg::Keyframe { tick, cars }, StreamKind::Keyframe);
            self.waiting_since.get_or_insert(tick);
        }
    }

    /// This tick's damage deltas and transforms: the cars with something to
    /// send gain priority; the most urgent go out, newest state, until the
    /// budget is spent (the first one even into debt once the budget is
    /// full, so that no car waits for ever).
    fn replicate(&mut self, world: &dyn ReplicaSource, deltas: &mut SharedDeltas) {
        let tick = world.tick();
        let damage_due = tick % u64::from(self.params.damage_every_ticks.max(1)) == 0;
        let transforms_due = tick % u64::from(self.params.transform_every_ticks.max(1)) == 0;
        if !damage_due && !transforms_due {
            return;
        }
        let own = self
            .car
            .and_then(|c| deltas.car_now(world, c.0 as usize))
            .map(|c| c.position);
        let max_part = self
            .max_datagram
            .saturating_sub(DATAGRAM_OVERHEAD + CAR_DAMAGE_OVERHEAD);
        let mut wanted = std::mem::take(&mut self.scratch.wanted);
        for i in 0..self.cars.len() {
            let id = CarId(i as u32);
            if damage_due {
                // Caught up (nothing changed since the baseline): not behind.
                let state = &mut self.cars[i];
                let current = state
                    .base
                    .is_some_and(|b| world.damage(id).is_ok_and(|d| !d.changed_after(b)));
                if current {
                    state.newer_since = None;
                }
            }
            let damage = if damage_due {
                self.damage_entry(world, deltas, i, max_part)
            } else {
                None
            };
            let now = deltas.car_now(world, i);
            let transform = if transforms_due {
                now.and_then(|now| self.transform_entry(now, i, tick))
            } else {
                None
            };
            if damage.is_none() && transform.is_none() {
                continue;
            }
            let weight = match (self.car, own, now) {
                (Some(c), _, _) if c == id => OWN_PRIORITY,
                (_, Some(o), Some(now)) => {
                    1.0 + NEAR_PRIORITY * f64::from(NEAR_M / (NEAR_M + o.distance(now.position)))
                }
                _ => 1.0,
            };
            let weight = weight
                + if damage.is_none() {
                    0.0
                } else {
                    DAMAGE_PRIORITY
                };
            let state = &mut self.cars[i];
            state.priority += weight;
            let transform_bytes = transform.map_or(0, |t| entry_bits(&t, t.car).div_ceil(8) + 1);
            let bytes = damage
                .iter()
                .flat_map(|d| &d.parts)
                .map(|d| d.packed.len() + CAR_DAMAGE_OVERHEAD)
                .sum::<usize>()
                + transform_bytes;
            wanted.push(Wanted {
                priority: state.priority,
                car: i,
                damage,
                transform,
                transform_bytes,
                bytes,
            });
        }
        wanted.sort_by(|a, b| b.priority.total_cmp(&a.priority).then(a.car.cmp(&b.car)));
        let cap = self.allowance_cap();
        let mut damage = std::mem::take(&mut self.scratch.damage);
        let mut transforms = std::mem::take(&mut self.scratch.transforms);
        let transform_room = self.max_datagram.saturating_sub(DATAGRAM_OVERHEAD);
        let mut transform_bytes = 0;
        for (k, w) in wanted.drain(..).enumerate() {
            let Wanted {
                car: i,
                damage: d,
                transform: t,
                transform_bytes: b,
                bytes,
                ..
            } = w;
            let fits = bytes as i64 <= self.allowance || (k == 0 && self.allowance >= cap);
            if !fits {
                break;
            }
            // One transforms datagram a tick (the client acknowledges its tick).
            let t = t.filter(|_| {
                transform_bytes + b <= transform_room && {
                    transform_bytes += b;
                    true
                }
            });
            if d.is_none() && t.is_none() {
                continue;
            }
            self.allowance -= bytes as i64;
            self.cars[i].priority = 0.0;
            if let Some(d) = d {
                let state = &mut self.cars[i];
                state.last_sent = state.base.map(|b| (tick, b));
                state.newer_since.get_or_insert(tick);
                state.in_flight.push_back((tick, d.points.clone()));
                if state.in_flight.len() > IN_FLIGHT {
                    state.in_flight.pop_front();
                }
                damage.extend(d.parts.iter().cloned());
            }
            transforms.extend(t);
        }
        self.scratch.wanted = wanted;
        self.flush_damage(tick, &mut damage);
        self.flush_transforms(tick, &mut transforms);
        self.scratch.damage = damage;
        self.scratch.transforms = transforms;
    }

    /// The delta (parts and the points they carry) of car `i` against its
    /// baseline, if it changed since.
    fn damage_entry(
        &self,
        world: &dyn ReplicaSource,
        deltas: &mut SharedDeltas,
        i: usize,
        max_part: usize,
    ) -> Option<Arc<Delta>> {
        let state = &self.cars[i];
        let base = state.base?;
        if let Some((at, against)) = state.last_sent {
            let resend = u64::from(self.params.damage_resend_ticks);
            if against == base && self.tick.saturating_sub(at) < resend {
                return None;
            }
        }
        let damage = world.damage(CarId(i as u32)).ok()?;
        if state.acked.len() != damage.points().len() || !damage.changed_after(base) {
            return None;
        }
        let since = state.newer_since.unwrap_or(self.tick);
        let stale_ago = u32::try_from(self.tick.saturating_sub(since)).unwrap_or(u32::MAX);
        // `None` also when too large even in MAX_PARTS ranges (a datagram
        // limit far below any real path's): nothing this tick; the ack
        // window's keyframe follows.
        let key = DeltaKey {
            car: i as u32,
            base,
            stale_ago,
            max_part,
        };
        deltas.get(
            self.tick,
            key,
            &state.acked,
            &mut damage.changed_since(base).map(|(p, q)| (p as u16, q)),
            CarDamage::short_digest(damage.digest()),
        )
    }

    /// Car `i`'s transform `now`, coded against what the client
    /// acknowledged, unless it is at rest and the client holds it so.
    fn transform_entry(&self, now: CarNow, i: usize, tick: u64) -> Option<TransformEntry> {
        let code = now.code;
        let [b0, b1] = self.cars[i].t_acked;
        if now.at_rest && b1.is_some_and(|(_, c)| c == code) {
            return None;
        }
        let recent = |t: u64| tick.saturating_sub(t) <= TRANSFORM_WINDOW_TICKS;
        let reference = b1
            .filter(|(t1, _)| recent(*t1) && *t1 < tick)
            .map(|(t1, c1)| TransformRef {
                base_ago: (tick - t1) as u32,
                b1: c1,
                b0: b0
                    .filter(|(t0, _)| recent(*t0) && *t0 < t1)
                    .map(|(t0, c0)| ((t1 - t0) as u32, c0)),
            });
        Some(TransformEntry {
            car: i as u32,
            reference,
            code,
        })
    }

    /// Queues `cars` (emptied) in as few datagrams as fit.
    fn flush_damage(&mut self, tick: u64, cars: &mut Vec<CarDamage>) {
        let room = self.max_datagram.saturating_sub(DATAGRAM_OVERHEAD);
        let mut batch = std::mem::take(&mut self.scratch.batch);
        let mut len = 0;
        for c in cars.drain(..) {
            let l = c.packed.len() + CAR_DAMAGE_OVERHEAD;
            if !batch.is_empty() && len + l > room {
                batch = self.queue_damage(tick, batch);
                len = 0;
            }
            len += l;
            batch.push(c);
        }
        self.scratch.batch = self.queue_damage(tick, batch);
    }

    /// Queues one damage datagram of `cars`; hands the vector back empty.
    fn queue_damage(&mut self, tick: u64, cars: Vec<CarDamage>) -> Vec<CarDamage> {
        if cars.is_empty() {
            return cars;
        }
        let msg = ServerMsg::Damage { tick, cars };
        let bytes = encode_server(&msg);
        self.waiting_since.get_or_insert(tick);
        self.out_datagrams.push_back((DatagramKind::Damage, bytes));
        let ServerMsg::Damage { mut cars, .. } = msg else {
            return Vec::new();
        };
        cars.clear();
        cars
    }

    /// Queues the transforms datagram of `entries` (emptied).
    fn flush_transforms(&mut self, tick: u64, entries: &mut Vec<TransformEntry>) {
        if entries.is_empty() {
            return;
        }
        entries.sort_by_key(|e| e.car);
        let bytes = encode_server(&ServerMsg::Transforms {
            tick,
            packed: pack_transforms(entries),
        });
        self.sent_transforms
            .push_back((tick, entries.iter().map(|e| (e.car, e.code)).collect()));
        if self.sent_transforms.len() > IN_FLIGHT {
            self.sent_transforms.pop_front();
        }
        self.waiting_since.get_or_insert(tick);
        self.out_datagrams
            .push_back((DatagramKind::Transforms, bytes));
        entries.clear();
    }

    /// The client holds the transforms message of `tick`.
    fn ack_transforms(&mut self, tick: u64) {
        while let Some((t, cars)) = self.sent_transforms.pop_front() {
            if t > tick {
                self.sent_transforms.push_front((t, cars));
                break;
            }
            if t < tick {
                continue;
            }
            for (car, code) in cars {
                if let Some(state) = self.cars.get_mut(car as usize) {
                    let [_, b1] = state.t_acked;
                    if b1.is_none_or(|(t1, _)| t1 < tick) {
                        state.t_acked = [b1, Some((tick, code))];
                    }
                }
            }
        }
    }
}

impl CarState {
    /// The client holds this car's damage at `tick`: the baseline moves
    /// there if that tick's state was sent (an ack older than the baseline,
    /// or of a tick not remembered, changes nothing).
    fn ack_damage(&mut self, tick: u64) {
        let Some(base) = self.base else { return };
        if tick <= base {
            return;
        }
        let Some(k) = self.in_flight.iter().position(|(t, _)| *t == tick) else {
            return;
        };
        // Every point changed since a baseline at or before ours, with its
        // value at `tick`: applied to our baseline, the state at `tick`.
        for &(p, q) in self.in_flight[k].1.iter() {
            if let Some(slot) = self.acked.get_mut(usize::from(p)) {
                *slot = q;
            }
        }
        self.base = Some(tick);
        self.in_flight.drain(..=k);
        // Still behind if a newer state went out since (counted from then).
        self.newer_since = self.in_flight.front().map(|(t, _)| *t);
    }
}

#[derive(Clone, Copy)]
enum StreamKind {
    Keyframe,
    Other,
}
