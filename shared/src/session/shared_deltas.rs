//! Damage deltas encoded once per tick and shared between the sessions that
//! need the same one, and each car's coded transform of the tick, which
//! every session reads alike.
//!
//! A car's delta is a function of the car, the client's baseline tick (the
//! baseline's state is the world's state at that tick, the same for every
//! client), how long the client has been behind (`stale_ago`, in the
//! header) and the datagram room it is split for. Clients on similar links
//! mostly hold the same baseline, so a server with many clients encodes each
//! car's delta a few times a tick, not once per client. The bytes are
//! exactly those a session would encode on its own: sharing changes the cost,
//! never the output.
//!
//! What it does not do: share across ticks (a delta names the tick it is
//! sent at), or share whole datagrams (each client's cars and budget differ).

use std::collections::HashMap;
use std::sync::Arc;

use glam::Vec3;

use super::source::ReplicaSource;
use crate::quant::QDisp;
use crate::wire::damage_code::encode_split;
use crate::wire::{CarDamage, QTransform, QtCode};
use crate::world::CarId;

/// What identifies one encoded delta within a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) struct DeltaKey {
    /// The car.
    pub(super) car: u32,
    /// The client's baseline tick.
    pub(super) base: u64,
    /// Ticks the client has been behind what was sent (in the header).
    pub(super) stale_ago: u32,
    /// Most bytes of one part (the client's datagram room).
    pub(super) max_part: usize,
}

/// Every point of a car changed since a baseline, with its value now
/// (ascending by index).
pub(super) type ChangedPoints = Arc<[(u16, QDisp)]>;

/// One car's delta against one baseline: its parts and the points it
/// carries.
#[derive(Debug)]
pub(super) struct Delta {
    pub(super) parts: Vec<CarDamage>,
    pub(super) points: ChangedPoints,
}

/// A car as every session sees it this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct CarNow {
    /// Where it is (for priorities by distance).
    pub(super) position: Vec3,
    /// Its transform, quantised.
    pub(super) code: QtCode,
    /// Whether its body sleeps.
    pub(super) at_rest: bool,
}

/// How often the deltas asked for were shared.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SharedDeltaStats {
    /// Deltas encoded.
    pub encoded: u64,
    /// Deltas handed out again without encoding.
    pub shared: u64,
}

impl SharedDeltaStats {
    /// The fraction of the deltas asked for that were shared (0 if none).
    pub fn shared_fraction(&self) -> f64 {
        self.shared as f64 / (self.encoded + self.shared).max(1) as f64
    }
}

impl std::ops::Add for SharedDeltaStats {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            encoded: self.encoded + o.encoded,
            shared: self.shared + o.shared,
        }
    }
}

impl std::ops::Sub for SharedDeltaStats {
    type Output = Self;
    /// Counts since an earlier reading (saturating).
    fn sub(self, o: Self) -> Self {
        Self {
            encoded: self.encoded.saturating_sub(o.encoded),
            shared: self.shared.saturating_sub(o.shared),
        }
    }
}

/// The deltas of the current tick, for every session of one world (see the
/// module docs). Keep one per world and pass it to every
/// [`super::ServerSession::on_tick`] of a tick; it empties itself when the
/// tick changes.
#[derive(Debug, Default)]
pub struct SharedDeltas {
    tick: Option<u64>,
    deltas: HashMap<DeltaKey, Option<Arc<Delta>>>,
    /// Per car: `None` until a session asks this tick, then what it read.
    cars: Vec<Option<Option<CarNow>>>,
    stats: SharedDeltaStats,
}

impl SharedDeltas {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts since the cache was made.
    pub fn stats(&self) -> SharedDeltaStats {
        self.stats
    }

    /// Empties the cache when the tick changes.
    fn at_tick(&mut self, tick: u64) {
        if self.tick != Some(tick) {
            self.tick = Some(tick);
            self.deltas.clear();
            self.cars.clear();
        }
    }

    /// Car `i` at `world`'s tick (`None`: no such car).
    pub(super) fn car_now(&mut self, world: &dyn ReplicaSource, i: usize) -> Option<CarNow> {
        self.at_tick(world.tick());
        if self.cars.len() <= i {
            self.cars.resize(world.car_count().max(i + 1), None);
        }
        *self.cars[i].get_or_insert_with(|| {
            let s = world.snapshot(CarId(i as u32)).ok()?;
            let code = QTransform {
                position: s.position,
                rotation: s.rotation,
                at_rest: s.at_rest,
            }
            .code();
            Some(CarNow {
                position: s.position,
                code,
                at_rest: s.at_rest,
            })
        })
    }

    /// The delta `key` names at `tick`; the baseline's state is `acked`,
    /// `changed` lists the points changed since (ascending), `digest` is
    /// the car's short state digest now. `None` if nothing changed or the
    /// delta does not fit `key.max_part` bytes even split.
    pub(super) fn get(
        &mut self,
        tick: u64,
        key: DeltaKey,
        acked: &[QDisp],
        changed: &mut dyn Iterator<Item = (u16, QDisp)>,
        digest: [u8; 4],
    ) -> Option<Arc<Delta>> {
        self.at_tick(tick);
        let DeltaKey {
            car,
            base,
            stale_ago,
            max_part,
        } = key;
        if let Some(d) = self.deltas.get(&key) {
            self.stats.shared += 1;
            return d.clone();
        }
        self.stats.encoded += 1;
        let points: ChangedPoints = changed.collect();
        let base_ago = u32::try_from(tick.saturating_sub(base)).unwrap_or(u32::MAX);
        let delta = (!points.is_empty())
            .then(|| encode_split(base_ago, stale_ago, acked, &points, max_part))
            .flatten()
            .map(|parts| {
                Arc::new(Delta {
                    parts: parts
                        .into_iter()
                        .map(|packed| CarDamage {
                            car,
                            digest,
                            packed: packed.into(),
                        })
                        .collect(),
                    points,
                })
            });
        self.deltas.insert(key, delta.clone());
        delta
    }
}
