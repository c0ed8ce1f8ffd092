//! A scripted world for exact replication timing (dents and motion at
//! chosen ticks, no physics) and a server-client pair over simulated links
//! in virtual time, for the session tests.

#![allow(dead_code, clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::session::sim_link::{Impairment, SimPipe};
use crumple_shared::session::{
    Channel, ClientEvent, ClientSession, ReplicaSource, ServerEvent, ServerSession, SessionParams,
    SharedDeltas,
};
use crumple_shared::world::{CarId, CarModel, CarSnapshot, DamageState, WorldError};
use glam::{Quat, Vec3};

/// Milliseconds per tick of the virtual clock (60 Hz, rounded).
pub(crate) const TICK_MS: u64 = 17;

/// Cars whose damage changes at chosen ticks; car `i` stands at x = 5 i,
/// or drives along x at `speed[i]` m/s.
pub(crate) struct Scripted {
    pub(crate) tick: u64,
    pub(crate) models: Vec<Arc<CarModel>>,
    pub(crate) damage: Vec<DamageState>,
    pub(crate) disp: Vec<Vec<Vec3>>,
    pub(crate) speed: Vec<f32>,
}

impl Scripted {
    pub(crate) fn new(cars: usize) -> Self {
        let model = Arc::new(CarModel::new(&default_car(), 60, 1270.0).unwrap());
        let n = model.control.rest.len();
        Self {
            tick: 0,
            models: vec![model; cars],
            damage: vec![DamageState::new(n); cars],
            disp: vec![vec![Vec3::ZERO; n]; cars],
            speed: vec![0.0; cars],
        }
    }

    /// One tick; `push`: `(car, point, metres)` added to a point's displacement.
    pub(crate) fn step(&mut self, push: &[(usize, usize, Vec3)]) {
        self.tick += 1;
        for &(car, point, by) in push {
            let n = self.disp[car].len();
            self.disp[car][point % n] += by;
        }
        for (d, disp) in self.damage.iter_mut().zip(&self.disp) {
            d.update(disp, self.tick);
        }
    }
}

impl ReplicaSource for Scripted {
    fn tick(&self) -> u64 {
        self.tick
    }
    fn car_count(&self) -> usize {
        self.models.len()
    }
    fn model(&self, id: CarId) -> Result<&Arc<CarModel>, WorldError> {
        self.models
            .get(id.0 as usize)
            .ok_or(WorldError::NoSuchCar(id.0))
    }
    fn damage(&self, id: CarId) -> Result<&DamageState, WorldError> {
        self.damage
            .get(id.0 as usize)
            .ok_or(WorldError::NoSuchCar(id.0))
    }
    fn snapshot(&self, id: CarId) -> Result<CarSnapshot, WorldError> {
        self.model(id)?;
        let v = self.speed[id.0 as usize];
        let t = self.tick as f32 / 60.0;
        Ok(CarSnapshot {
            position: Vec3::new(5.0 * id.0 as f32 + v * t, 0.0, (t * 0.3).sin() * v * 0.1),
            rotation: Quat::from_rotation_y(if v == 0.0 { 0.0 } else { 0.2 * t }),
            linvel: Vec3::new(v, 0.0, 0.0),
            angvel: Vec3::ZERO,
            at_rest: v == 0.0,
        })
    }
}

/// A server session and its client over two simulated pipes.
pub(crate) struct Pair {
    pub(crate) server: ServerSession,
    pub(crate) client: ClientSession,
    pub(crate) down: SimPipe,
    pub(crate) up: SimPipe,
    /// The driver's datagram limit.
    pub(crate) max_datagram: usize,
    /// Whether the client's transmits reach the link.
    pub(crate) client_sends: bool,
    /// The client's car, accepted as this.
    pub(crate) car: Option<CarId>,
    /// Datagram bytes the server handed out, per tick.
    pub(crate) datagram_bytes: Vec<u64>,
    /// Events the client saw.
    pub(crate) events: Vec<ClientEvent>,
    /// The server's encoded deltas of the tick.
    deltas: SharedDeltas,
}

impl Pair {
    pub(crate) fn new(params: SessionParams, impair: Impairment, car: Option<CarId>) -> Self {
        Self {
            server: ServerSession::new(0, params),
            client: ClientSession::new(String::new()),
            down: SimPipe::new(impair, 1),
            up: SimPipe::new(impair, 2),
            max_datagram: 1200,
            client_sends: true,
            car,
            datagram_bytes: Vec::new(),
            events: Vec::new(),
            deltas: SharedDeltas::new(),
        }
    }

    /// Everything of one tick after `world` stepped to it.
    pub(crate) fn exchange(&mut self, world: &dyn ReplicaSource) {
        let now = world.tick() * TICK_MS;
        for t in self.up.deliver(now) {
            let r = match t.channel {
                Channel::Stream => self.server.handle_stream(&t.bytes),
                Channel::Datagram => self.server.handle_datagram(now, &t.bytes),
            };
            r.unwrap();
        }
        while let Some(e) = self.server.poll_event() {
            if let ServerEvent::Hello { .. } = e {
                self.server.accept(self.car, world);
            }
        }
        self.server.on_tick(world, &mut self.deltas);
        let mut bytes = 0;
        while let Some(t) = self.server.poll_transmit(self.max_datagram) {
            if t.channel == Channel::Datagram {
                bytes += t.bytes.len() as u64;
            }
            self.down.send(now, t);
        }
        self.datagram_bytes.push(bytes);
        for t in self.down.deliver(now) {
            let r = match t.channel {
                Channel::Stream => self.client.handle_stream(&t.bytes),
                Channel::Datagram => self.client.handle_datagram(&t.bytes),
            };
            r.unwrap();
        }
        while let Some(e) = self.client.poll_event() {
            self.events.push(e);
        }
        while let Some(t) = self.client.poll_transmit(1200) {
            if self.client_sends {
                self.up.send(now, t);
            }
        }
    }

    /// The client holds exactly the server's damage of every car.
    pub(crate) fn converged(&self, world: &Scripted) -> bool {
        self.client.cars().len() == world.car_count()
            && self.client.cars().iter().all(|(&car, m)| {
                m.points == world.damage[car as usize].points() && m.checks_failed == 0
            })
    }
}
