//! The game side of a client, sans IO: the protocol session, every car's
//! skinned mesh and its transform buffer, and the events a game reacts to.
//! Fed the bytes the connection received (with the local time they arrived)
//! and asked for the bytes to send; it owns no socket and reads no clock.
//! [`super::GameClient`] and the headless bot (`crate::bot`) drive it.

use std::collections::{BTreeMap, VecDeque};
use std::ops::Range;
use std::sync::Arc;
use std::time::Duration;

use crumple_shared::session::{ClientEvent, ClientSession, Transmit};
use crumple_shared::wire::{DisconnectReason, Role};
use crumple_shared::world::CarInput;

use super::interp::{Clock, InterpParams, Pose, TransformBuffer};
use super::GameError;
use crate::mirror::MeshMirror;

/// What happened, for the game (in the order it happened).
#[derive(Clone, Debug)]
pub enum GameEvent {
    /// The server let us in.
    Welcome {
        /// Our client id.
        client: u32,
        /// The car we drive (`None` for a spectator, or when every car is
        /// driven by another client).
        car: Option<u32>,
        /// Server ticks per second.
        tick_hz: u16,
    },
    /// A car exists and its mesh is ready (at zero damage until its first
    /// [`GameEvent::DamageChanged`], which follows at once for a car that
    /// is already damaged).
    CarSpawned {
        /// The car.
        car: u32,
        /// Its model id.
        model: u32,
        /// Its model's asset name (`default-car` is built in).
        asset: String,
    },
    /// A car's damage moved to the server's state of `tick`, and its mesh
    /// with it.
    DamageChanged {
        /// The car.
        car: u32,
        /// The server tick of the state now held.
        tick: u64,
        /// The state's digest equals the server's.
        verified: bool,
        /// Ticks the server had been sending a newer state before this one
        /// arrived (loss).
        stale_ticks: u32,
        /// The render-mesh vertices that may have changed (positions, and
        /// normals when kept), ascending disjoint ranges.
        changed: Vec<Range<u32>>,
    },
    /// The server sent a car's state of `tick` that cannot be applied yet
    /// (its baseline is still on its way): the car is behind until a
    /// [`GameEvent::DamageChanged`] of that tick or later.
    Behind {
        /// The car.
        car: u32,
        /// The tick of the state sent.
        tick: u64,
    },
    /// The session ended; nothing more will come.
    Disconnected {
        /// The server's reason, when it gave one (or ours, when we closed
        /// it for a protocol violation of the server's).
        reason: Option<DisconnectReason>,
        /// What failed locally or on the transport, if anything did.
        error: Option<GameError>,
    },
}

/// A car's mesh as it is now.
#[derive(Clone, Copy, Debug)]
pub struct CarMesh<'a> {
    /// Deformed vertex positions (car frame, metres).
    pub positions: &'a [glam::Vec3],
    /// Deformed unit vertex normals (empty unless normals are kept).
    pub normals: &'a [glam::Vec3],
    /// Triangles (vertex indices).
    pub triangles: &'a [[u32; 3]],
}

/// The sans-IO game client (see the module docs).
#[derive(Debug)]
pub struct Replica {
    session: ClientSession,
    mirror: MeshMirror,
    params: InterpParams,
    clock: Option<Clock>,
    buffers: BTreeMap<u32, TransformBuffer>,
    newest_transform: u64,
    events: VecDeque<GameEvent>,
    ended: bool,
}

impl Replica {
    /// A replica that introduces itself with `token` as `role`; its meshes
    /// come from `mirror` (normals, assets folder).
    pub fn new(token: String, role: Role, mirror: MeshMirror, params: InterpParams) -> Self {
        Self {
            session: ClientSession::with_role(token, role),
            mirror,
            params,
            clock: None,
            buffers: BTreeMap::new(),
            newest_transform: 0,
            events: VecDeque::new(),
            ended: false,
        }
    }

    /// The protocol session (damage states, digests, byte counts).
    pub fn session(&self) -> &ClientSession {
        &self.session
    }

    /// The meshes.
    pub fn mirror(&self) -> &MeshMirror {
        &self.mirror
    }

    /// The interpolation's tunables.
    pub fn interp_params(&self) -> &InterpParams {
        &self.params
    }

    /// The car we drive, once welcomed.
    pub fn car(&self) -> Option<u32> {
        self.session.car()
    }

    /// Every car's id, ascending.
    pub fn cars(&self) -> impl Iterator<Item = u32> + '_ {
        self.session.cars().keys().copied()
    }

    /// `car`'s mesh, once spawned.
    pub fn mesh(&self, car: u32) -> Option<CarMesh<'_>> {
        Some(CarMesh {
            positions: self.mirror.positions(car)?,
            normals: self.mirror.normals(car)?,
            triangles: self.mirror.triangles(car)?,
        })
    }

    /// Whether the session has ended ([`GameEvent::Disconnected`] queued).
    pub fn is_ended(&self) -> bool {
        self.ended
    }

    /// The server tick to render at `now` (`None` before the first
    /// transforms), see [`super::interp`].
    pub fn render_tick(&self, now: Duration) -> Option<f64> {
        self.clock?.render_tick(now, &self.params)
    }

    /// `car`'s pose at render tick `tick`.
    pub fn pose_at(&self, car: u32, tick: f64) -> Option<Pose> {
        self.buffers.get(&car)?.sample(tick, &self.params)
    }

    /// `car`'s pose to render at `now`.
    pub fn pose(&self, car: u32, now: Duration) -> Option<Pose> {
        self.pose_at(car, self.render_tick(now)?)
    }

    /// `car`'s transform buffer.
    pub fn transforms(&self, car: u32) -> Option<&TransformBuffer> {
        self.buffers.get(&car)
    }

    /// The input for our car, sent with the next transmits (a spectator's
    /// is never sent).
    pub fn set_input(&mut self, input: CarInput) {
        self.session.set_input(input);
    }

    /// Says goodbye (queued on the stream).
    pub fn leave(&mut self) {
        self.session.leave();
    }

    /// The next event.
    pub fn poll_event(&mut self) -> Option<GameEvent> {
        self.events.pop_front()
    }

    /// The next bytes to send (`max_datagram`: the connection's limit).
    pub fn poll_transmit(&mut self, max_datagram: usize) -> Option<Transmit> {
        if self.ended {
            return None;
        }
        self.session.poll_transmit(max_datagram)
    }

    /// The session ended for a reason outside it (the connection was lost,
    /// a local failure): queues [`GameEvent::Disconnected`] once.
    pub fn end(&mut self, reason: Option<DisconnectReason>, error: Option<GameError>) {
        if !self.ended {
            self.ended = true;
            let reason = reason.or(self.session.close_reason());
            self.events
                .push_back(GameEvent::Disconnected { reason, error });
        }
    }

    /// Bytes from the server's stream. An error ends the session (the
    /// caller closes the connection with [`GameError::close_reason`]).
    pub fn handle_stream(&mut self, bytes: &[u8]) -> Result<(), GameError> {
        if self.ended {
            return Ok(());
        }
        let r = self.session.handle_stream(bytes).map_err(GameError::from);
        self.after(r)
    }

    /// One datagram from the server, received at `now`.
    pub fn handle_datagram(&mut self, now: Duration, bytes: &[u8]) -> Result<(), GameError> {
        if self.ended {
            return Ok(());
        }
        let r = self.session.handle_datagram(bytes).map_err(GameError::from);
        self.take_transforms(now);
        self.after(r)
    }

    fn after(&mut self, r: Result<(), GameError>) -> Result<(), GameError> {
        let r = r.and_then(|()| self.take_events());
        if let Err(e) = &r {
            self.end(e.close_reason(), Some(e.clone()));
        }
        r
    }

    /// New transforms into the buffers; the clock follows the newest tick.
    fn take_transforms(&mut self, now: Duration) {
        let mut newest = self.newest_transform;
        for (&id, c) in self.session.cars() {
            let Some((tick, t)) = c.transform else {
                continue;
            };
            let buf = self.buffers.entry(id).or_default();
            if buf.newest().is_none_or(|(k, _)| k < tick) {
                buf.push(tick, t, self.params.history);
            }
            newest = newest.max(tick);
        }
        if newest > self.newest_transform {
            self.newest_transform = newest;
            if let Some(c) = &mut self.clock {
                c.on_snapshot(newest, now);
            }
        }
    }

    /// The session's events, with the meshes brought up to date.
    fn take_events(&mut self) -> Result<(), GameError> {
        while let Some(ev) = self.session.poll_event() {
            match ev {
                ClientEvent::Welcome { client, car } => {
                    let tick_hz = self.session.tick_hz();
                    self.clock = Some(Clock::new(tick_hz));
                    self.events.push_back(GameEvent::Welcome {
                        client,
                        car,
                        tick_hz,
                    });
                }
                ClientEvent::Spawned { car } => {
                    let Some(info) = self
                        .session
                        .cars()
                        .get(&car)
                        .and_then(|c| self.session.models().get(&c.model))
                    else {
                        continue;
                    };
                    self.mirror
                        .add_car_with(car, info, self.session.mesh(info.model))
                        .map_err(|e| GameError::Mirror(Arc::new(e)))?;
                    self.events.push_back(GameEvent::CarSpawned {
                        car,
                        model: info.model,
                        asset: info.asset.clone(),
                    });
                }
                ClientEvent::Damage {
                    car,
                    tick,
                    verified,
                    stale_ticks,
                } => {
                    let changed = match self.session.cars().get(&car) {
                        Some(c) => self
                            .mirror
                            .update_changed(car, &c.points)
                            .map_err(|e| GameError::Mirror(Arc::new(e)))?,
                        None => Vec::new(),
                    };
                    self.events.push_back(GameEvent::DamageChanged {
                        car,
                        tick,
                        verified,
                        stale_ticks,
                        changed,
                    });
                }
                ClientEvent::Behind { car, tick } => {
                    self.events.push_back(GameEvent::Behind { car, tick });
                }
                ClientEvent::Closed { reason } => self.end(Some(reason), None),
            }
        }
        Ok(())
    }
}
