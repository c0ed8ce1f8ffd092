//! The scene shared between the feed (one writer) and every page (readers):
//! each change is applied under one lock and broadcast as its message; a
//! page subscribes under the same lock, so it gets the full state and then
//! exactly the messages after it, none missed and none twice.

use std::sync::{Arc, Mutex, MutexGuard};

use bytes::Bytes;
use glam::Vec3;
use tokio::sync::broadcast;

use super::scene::{CarSummary, Pose, Scene, SceneError};

/// Messages a page may fall behind by before it is sent the full state
/// again.
pub const PAGE_BACKLOG: usize = 256;

/// What has gone out to pages, for reports and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HubStats {
    /// `RANGES` messages broadcast.
    pub range_messages: u64,
    /// Their bytes.
    pub range_bytes: u64,
    /// `POSES` messages broadcast.
    pub pose_messages: u64,
    /// Their bytes.
    pub pose_bytes: u64,
    /// Full states handed to pages.
    pub full_states: u64,
    /// Their bytes.
    pub full_state_bytes: u64,
}

#[derive(Debug)]
struct Inner {
    scene: Scene,
    stats: HubStats,
}

/// The shared scene (see the module docs). Cheap to clone.
#[derive(Clone, Debug)]
pub struct SceneHub {
    inner: Arc<Mutex<Inner>>,
    tx: broadcast::Sender<Bytes>,
}

/// A page's view of the hub: the full state at subscription, then every
/// message after it.
#[derive(Debug)]
pub struct Subscription {
    /// The full state, in order.
    pub full: Vec<Bytes>,
    /// The messages after it.
    pub rx: broadcast::Receiver<Bytes>,
}

impl SceneHub {
    /// A hub around `scene`.
    pub fn new(scene: Scene) -> Self {
        let (tx, _) = broadcast::channel(PAGE_BACKLOG);
        Self {
            inner: Arc::new(Mutex::new(Inner {
                scene,
                stats: HubStats::default(),
            })),
            tx,
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic while holding the lock leaves a scene that is still
        // consistent message by message: keep serving it.
        self.inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Runs `f` on the scene and broadcasts the message it returns.
    fn apply<F>(&self, f: F) -> Result<(), SceneError>
    where
        F: FnOnce(&mut Scene) -> Result<Option<Vec<u8>>, SceneError>,
    {
        let mut g = self.lock();
        if let Some(msg) = f(&mut g.scene)? {
            // No page listening is not an error.
            let _ = self.tx.send(Bytes::from(msg));
        }
        Ok(())
    }

    /// [`Scene::set_info`].
    pub fn set_info(&self, tick_hz: u32, own_car: Option<u32>) {
        self.lock().scene.set_info(tick_hz, own_car);
    }

    /// Empties the scene for a new session of `tick_hz` and tells every
    /// page (the empty full state: `INFO` resets a page).
    pub fn reset(&self, tick_hz: u32, own_car: Option<u32>) {
        let mut g = self.lock();
        g.scene.clear();
        g.scene.set_info(tick_hz, own_car);
        for m in g.scene.full_state() {
            let _ = self.tx.send(Bytes::from(m));
        }
    }

    /// [`Scene::has_model`].
    pub fn has_model(&self, model: u32) -> bool {
        self.lock().scene.has_model(model)
    }

    /// [`Scene::add_model`], broadcast.
    pub fn add_model(
        &self,
        model: u32,
        rest: Vec<Vec3>,
        triangles: &[[u32; 3]],
    ) -> Result<(), SceneError> {
        self.apply(|s| s.add_model(model, rest, triangles).map(Some))
    }

    /// [`Scene::add_car`], broadcast.
    pub fn add_car(&self, car: u32, model: u32) -> Result<(), SceneError> {
        self.apply(|s| s.add_car(car, model).map(Some))
    }

    /// [`Scene::update_car`], broadcast.
    pub fn update_car(&self, car: u32, positions: &[Vec3]) -> Result<(), SceneError> {
        let mut g = self.lock();
        if let Some(msg) = g.scene.update_car(car, positions)? {
            g.stats.range_messages += 1;
            g.stats.range_bytes += msg.len() as u64;
            let _ = self.tx.send(Bytes::from(msg));
        }
        Ok(())
    }

    /// [`Scene::set_pose`] (sent by [`Self::flush_poses`]).
    pub fn set_pose(&self, car: u32, pose: Pose) -> Result<(), SceneError> {
        self.lock().scene.set_pose(car, pose)
    }

    /// Broadcasts the poses that changed since the last call.
    pub fn flush_poses(&self) {
        let mut g = self.lock();
        if let Some(msg) = g.scene.poses_message() {
            g.stats.pose_messages += 1;
            g.stats.pose_bytes += msg.len() as u64;
            let _ = self.tx.send(Bytes::from(msg));
        }
    }

    /// The full state now and the messages after it.
    pub fn subscribe(&self) -> Subscription {
        let mut g = self.lock();
        let full: Vec<Bytes> = g.scene.full_state().into_iter().map(Bytes::from).collect();
        g.stats.full_states += 1;
        g.stats.full_state_bytes += full.iter().map(|m| m.len() as u64).sum::<u64>();
        Subscription {
            full,
            rx: self.tx.subscribe(),
        }
    }

    /// [`Scene::summary`].
    pub fn summary(&self) -> Vec<CarSummary> {
        self.lock().scene.summary()
    }

    /// What has gone out so far.
    pub fn stats(&self) -> HubStats {
        self.lock().stats
    }

    /// Runs `f` on the scene (read only).
    pub fn with_scene<R>(&self, f: impl FnOnce(&Scene) -> R) -> R {
        f(&self.lock().scene)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::view::scene::kind;

    #[test]
    fn a_subscriber_gets_the_state_then_every_later_change_once() {
        let hub = SceneHub::new(Scene::new(60));
        let rest: Vec<Vec3> = (0..50)
            .map(|i| Vec3::new(i as f32 * 0.1, 0.0, 0.0))
            .collect();
        hub.add_model(0, rest.clone(), &[[0, 1, 2]]).unwrap();
        hub.add_car(1, 0).unwrap();
        let mut p = rest.clone();
        p[5].y = 0.1;
        hub.update_car(1, &p).unwrap();
        // A page joining now sees the dent in its full state...
        let mut sub = hub.subscribe();
        let kinds: Vec<u8> = sub.full.iter().map(|m| m[0]).collect();
        assert_eq!(kinds, vec![kind::INFO, kind::MODEL, kind::CAR, kind::READY]);
        assert!(
            sub.rx.try_recv().is_err(),
            "nothing after the full state yet"
        );
        // ...and then only what changes after it.
        p[6].y = 0.1;
        hub.update_car(1, &p).unwrap();
        hub.update_car(1, &p).unwrap();
        let m = sub.rx.try_recv().unwrap();
        assert_eq!(m[0], kind::RANGES);
        assert_eq!(m.len(), 12 + 8 + 8, "one vertex");
        assert!(
            sub.rx.try_recv().is_err(),
            "an unchanged update sends nothing"
        );
        let st = hub.stats();
        assert_eq!((st.range_messages, st.full_states), (2, 1));
        // A new session empties the scene, and pages are told so.
        hub.reset(30, None);
        assert_eq!(sub.rx.try_recv().unwrap()[0], kind::INFO);
        assert_eq!(sub.rx.try_recv().unwrap()[0], kind::READY);
        assert!(hub.summary().is_empty());
        assert!(!hub.has_model(0));
    }
}
