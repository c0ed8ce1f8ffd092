//! Snapshot interpolation: a small jitter buffer of each car's transforms
//! and a clock that maps local time to server ticks, so a game renders
//! every car a little in the past, between two snapshots it holds, instead
//! of snapping to each datagram as it arrives.
//!
//! Time is always an argument (a [`Duration`] since any epoch the caller
//! likes), so everything here runs on virtual time in tests.
//!
//! - [`Clock`] estimates the server tick that is arriving now: each
//!   snapshot of tick `T` received at local time `t` says the server's clock
//!   is at least `T / hz - t` ahead of ours; the clock jumps forward to an
//!   earlier-than-expected snapshot (the least delayed packets set it) and
//!   drifts back by 2 % of the gap on a late one, so jitter does not pull
//!   it around but a lasting change of the path's delay is followed.
//! - The render tick is that estimate minus [`InterpParams::delay_ticks`]
//!   (4 ticks by default: two snapshots at the server's 30 Hz transforms, so
//!   one lost or late datagram does not starve the buffer).
//! - [`TransformBuffer::sample`] interpolates position linearly and rotation
//!   by slerp between the two snapshots around the render tick; past the
//!   newest it extrapolates from the newest two for at most
//!   [`InterpParams::max_extrapolate_ticks`], then holds (clamps) there; a
//!   car whose newest snapshot says it is at rest is held, never
//!   extrapolated; before the oldest it holds the oldest.
//!
//! ```
//! use std::time::Duration;
//! use crumple_client::game::{Clock, InterpParams, PoseKind, TransformBuffer};
//! use crumple_shared::wire::QTransform;
//! use glam::{Quat, Vec3};
//!
//! let p = InterpParams::default();
//! let (mut clock, mut buf) = (Clock::new(60), TransformBuffer::new());
//! // A car at 3 m/s (0.05 m a tick); snapshots every 2 ticks, 30 ms late.
//! let arrives = |tick: u64| Duration::from_millis(tick * 1000 / 60 + 30);
//! for tick in [2u64, 4, 6, 8] {
//!     let position = Vec3::new(tick as f32 * 0.05, 0.0, 0.0);
//!     buf.push(tick, QTransform { position, rotation: Quat::IDENTITY, at_rest: false }, p.history);
//!     clock.on_snapshot(tick, arrives(tick));
//! }
//! // Just after tick 8 arrived, the render tick is about 8 - 4.
//! let rt = clock.render_tick(arrives(8), &p).unwrap();
//! assert!((rt - 4.0).abs() < 0.1);
//! let pose = buf.sample(rt, &p).unwrap();
//! assert_eq!(pose.kind, PoseKind::Interpolated);
//! assert!((pose.position.x - rt as f32 * 0.05).abs() < 1e-4);
//! ```
//!
//! What it does not do: no prediction of the own car from local input (the
//! server is authoritative; the own car is rendered like any other), no
//! smoothing of corrections, no physics.

use std::collections::VecDeque;
use std::time::Duration;

use glam::{Quat, Vec3};

use crumple_shared::wire::QTransform;

/// Tunables of the interpolation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InterpParams {
    /// How far behind the estimated newest tick to render, ticks.
    pub delay_ticks: f64,
    /// Longest extrapolation past the newest snapshot, ticks; then held.
    pub max_extrapolate_ticks: f64,
    /// Snapshots kept per car.
    pub history: usize,
}

impl Default for InterpParams {
    fn default() -> Self {
        Self {
            delay_ticks: 4.0,
            max_extrapolate_ticks: 6.0,
            history: 32,
        }
    }
}

/// How a [`Pose`] was obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PoseKind {
    /// Between two snapshots.
    Interpolated,
    /// Past the newest snapshot by `ticks` (at most the limit); `clamped`:
    /// the render tick is further than the limit and the pose is held there.
    Extrapolated {
        /// Ticks past the newest snapshot.
        ticks: f64,
        /// Whether it stopped at the limit.
        clamped: bool,
    },
    /// A snapshot held as it is: the car is at rest, only one snapshot is
    /// known, or the render tick is before the oldest one.
    Held,
}

/// A car's transform at a render tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position of the car frame's origin (world, metres).
    pub position: Vec3,
    /// Orientation (unit quaternion).
    pub rotation: Quat,
    /// How it was obtained.
    pub kind: PoseKind,
}

/// Local time to server ticks (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clock {
    tick_hz: f64,
    /// Server time minus local time, seconds.
    offset_s: Option<f64>,
}

/// Share of the gap a late snapshot moves the clock back by.
const LATE_GAIN: f64 = 0.02;

impl Clock {
    /// A clock for a server ticking at `tick_hz` (at least 1).
    pub fn new(tick_hz: u16) -> Self {
        Self {
            tick_hz: f64::from(tick_hz.max(1)),
            offset_s: None,
        }
    }

    /// A snapshot of `tick` arrived at `now`.
    pub fn on_snapshot(&mut self, tick: u64, now: Duration) {
        let target = tick as f64 / self.tick_hz - now.as_secs_f64();
        self.offset_s = Some(match self.offset_s {
            Some(o) if target <= o => o + (target - o) * LATE_GAIN,
            _ => target,
        });
    }

    /// The server tick estimated to be arriving at `now` (`None` before the
    /// first snapshot).
    pub fn server_tick(&self, now: Duration) -> Option<f64> {
        self.offset_s
            .map(|o| (now.as_secs_f64() + o) * self.tick_hz)
    }

    /// The tick to render at `now`: [`Self::server_tick`] minus the delay.
    pub fn render_tick(&self, now: Duration, params: &InterpParams) -> Option<f64> {
        self.server_tick(now).map(|t| t - params.delay_ticks)
    }
}

/// One car's snapshots, by tick (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TransformBuffer {
    samples: VecDeque<(u64, QTransform)>,
}

impl TransformBuffer {
    /// An empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the snapshot of `tick` (in any order; a tick held already is
    /// ignored), keeping the newest `history`.
    pub fn push(&mut self, tick: u64, t: QTransform, history: usize) {
        let at = self.samples.partition_point(|(k, _)| *k < tick);
        if self.samples.get(at).is_some_and(|(k, _)| *k == tick) {
            return;
        }
        self.samples.insert(at, (tick, t));
        while self.samples.len() > history.max(2) {
            self.samples.pop_front();
        }
    }

    /// The newest snapshot and its tick.
    pub fn newest(&self) -> Option<(u64, QTransform)> {
        self.samples.back().copied()
    }

    /// Snapshots held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The pose at render tick `at` (see the module docs); `None` when empty.
    pub fn sample(&self, at: f64, params: &InterpParams) -> Option<Pose> {
        let &(t_first, first) = self.samples.front()?;
        let &(t_last, last) = self.samples.back()?;
        let held = |q: QTransform| Pose {
            position: q.position,
            rotation: q.rotation,
            kind: PoseKind::Held,
        };
        if at <= t_first as f64 {
            return Some(held(first));
        }
        if at <= t_last as f64 {
            // The first snapshot after `at`, and the one before it.
            let k = self.samples.partition_point(|(t, _)| (*t as f64) < at);
            let (tb, b) = self.samples[k];
            let (ta, a) = self.samples[k.saturating_sub(1)];
            if tb == ta {
                return Some(held(b));
            }
            let f = ((at - ta as f64) / (tb - ta) as f64) as f32;
            return Some(Pose {
                position: a.position.lerp(b.position, f),
                rotation: slerp(a.rotation, b.rotation, f),
                kind: PoseKind::Interpolated,
            });
        }
        if last.at_rest || self.samples.len() < 2 {
            return Some(held(last));
        }
        let (t_prev, prev) = self.samples[self.samples.len() - 2];
        let past = at - t_last as f64;
        let clamped = past > params.max_extrapolate_ticks;
        let ticks = past.min(params.max_extrapolate_ticks);
        let f = (ticks / (t_last - t_prev) as f64) as f32;
        let velocity = last.position - prev.position;
        let turn = shortest(last.rotation * prev.rotation.inverse());
        Some(Pose {
            position: last.position + velocity * f,
            rotation: (Quat::IDENTITY.slerp(turn, f) * last.rotation).normalize(),
            kind: PoseKind::Extrapolated { ticks, clamped },
        })
    }
}

/// The same rotation with a non-negative real part (the shorter way round).
fn shortest(q: Quat) -> Quat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

fn slerp(a: Quat, b: Quat, f: f32) -> Quat {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    a.slerp(b, f).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    const HZ: u16 = 60;

    fn at_s(s: f64) -> Duration {
        Duration::from_secs_f64(s)
    }

    /// A car driving along x at `v` m/s, turning about y at 0.5 rad/s.
    fn truth(tick: f64, v: f32) -> QTransform {
        let s = (tick / f64::from(HZ)) as f32;
        QTransform {
            position: Vec3::new(v * s, 0.5, 0.0),
            rotation: Quat::from_rotation_y(0.5 * s),
            at_rest: false,
        }
    }

    /// Deterministic jitter in 0..15 ms.
    fn jitter_s(tick: u64) -> f64 {
        ((tick.wrapping_mul(2_654_435_761) >> 7) % 15) as f64 / 1000.0
    }

    /// Snapshots every 2 ticks, arriving 40 ms + jitter after the server
    /// made them; frames at 144 Hz. Returns `(frame time, render tick, pose)`.
    fn run(until_tick: u64, frames_until_s: f64, p: &InterpParams) -> Vec<(f64, f64, Pose)> {
        let mut clock = Clock::new(HZ);
        let mut buf = TransformBuffer::new();
        let mut arrivals: Vec<(f64, u64)> = (1..=until_tick / 2)
            .map(|k| 2 * k)
            .map(|t| (t as f64 / 60.0 + 0.040 + jitter_s(t), t))
            .collect();
        arrivals.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut next = 0;
        let mut out = Vec::new();
        let mut frame = 0u32;
        loop {
            let now = f64::from(frame) / 144.0;
            if now > frames_until_s {
                break;
            }
            while next < arrivals.len() && arrivals[next].0 <= now {
                let (_, t) = arrivals[next];
                buf.push(t, truth(t as f64, 3.0), p.history);
                clock.on_snapshot(t, at_s(arrivals[next].0));
                next += 1;
            }
            if let Some(rt) = clock.render_tick(at_s(now), p) {
                if let Some(pose) = buf.sample(rt, p) {
                    out.push((now, rt, pose));
                }
            }
            frame += 1;
        }
        out
    }

    #[test]
    fn renders_between_snapshots_two_snapshots_behind_the_newest() {
        let p = InterpParams::default();
        let frames = run(600, 9.0, &p);
        // After the first second, every frame is between two snapshots,
        // within 1 mm of the true path at the render tick, and about
        // delay_ticks behind the newest tick the server has sent by then.
        let steady: Vec<_> = frames.iter().filter(|(t, _, _)| *t > 1.0).collect();
        assert!(steady.len() > 1000);
        let mut last_x = f32::MIN;
        for (now, rt, pose) in &steady {
            assert_eq!(pose.kind, PoseKind::Interpolated, "at {now}: {pose:?}");
            let want = truth(*rt, 3.0);
            let err = pose.position.distance(want.position);
            assert!(err < 1e-3, "at {now}: {err} m off the path");
            assert!(pose.rotation.angle_between(want.rotation) < 1e-3);
            // Smooth: every frame moves forward, by about one frame's travel.
            let dx = pose.position.x - last_x;
            if last_x > f32::MIN {
                assert!(dx > 0.0 && dx < 2.0 * 3.0 / 144.0, "at {now}: dx {dx}");
            }
            last_x = pose.position.x;
            // Behind the server's clock at the time by the path delay (the
            // 40 ms floor of the link: 2.4 ticks) plus the render delay.
            let server_tick = now * 60.0;
            let behind = server_tick - rt;
            assert!(
                (5.5..8.5).contains(&behind),
                "at {now}: {behind} ticks behind the server"
            );
        }
    }

    #[test]
    fn a_starved_buffer_extrapolates_briefly_then_holds() {
        let p = InterpParams::default();
        // Snapshots stop at tick 120 (2 s); frames go on to 3 s.
        let frames = run(120, 3.0, &p);
        let after: Vec<_> = frames.iter().filter(|(_, rt, _)| *rt > 120.0).collect();
        assert!(!after.is_empty());
        let limit_x = truth(120.0 + p.max_extrapolate_ticks, 3.0).position.x;
        let mut saw_extrapolated = false;
        for (now, rt, pose) in &after {
            match pose.kind {
                PoseKind::Extrapolated { ticks, clamped } => {
                    assert!(ticks <= p.max_extrapolate_ticks);
                    if clamped {
                        assert!((pose.position.x - limit_x).abs() < 1e-3, "at {now}");
                    } else {
                        saw_extrapolated = true;
                        let want = truth(*rt, 3.0).position.x;
                        assert!((pose.position.x - want).abs() < 1e-3, "at {now}");
                    }
                }
                other => panic!("at {now}: {other:?}"),
            }
            assert!(pose.position.x <= limit_x + 1e-4);
        }
        assert!(saw_extrapolated);
        assert!(matches!(
            after.last().map(|f| f.2.kind),
            Some(PoseKind::Extrapolated { clamped: true, .. })
        ));
    }

    #[test]
    fn a_car_at_rest_is_held_and_order_does_not_matter() {
        let p = InterpParams::default();
        let mut buf = TransformBuffer::new();
        let rest = QTransform {
            at_rest: true,
            ..truth(10.0, 3.0)
        };
        buf.push(10, rest, p.history);
        buf.push(6, truth(6.0, 3.0), p.history);
        buf.push(8, truth(8.0, 3.0), p.history);
        buf.push(8, truth(99.0, 3.0), p.history); // a duplicate tick: ignored
        assert_eq!(buf.len(), 3);
        assert_eq!(buf.newest().map(|n| n.0), Some(10));
        let mid = buf.sample(7.0, &p).unwrap_or_else(|| panic!("empty"));
        assert_eq!(mid.kind, PoseKind::Interpolated);
        assert!((mid.position.x - truth(7.0, 3.0).position.x).abs() < 1e-5);
        let later = buf.sample(14.0, &p).unwrap_or_else(|| panic!("empty"));
        assert_eq!(later.kind, PoseKind::Held);
        assert_eq!(later.position, rest.position);
        let before = buf.sample(2.0, &p).unwrap_or_else(|| panic!("empty"));
        assert_eq!(before.kind, PoseKind::Held);
        assert_eq!(before.position, truth(6.0, 3.0).position);
        assert_eq!(TransformBuffer::new().sample(1.0, &p), None);
        // History is bounded.
        for t in 0..100 {
            buf.push(100 + t, truth((100 + t) as f64, 1.0), 8);
        }
        assert_eq!(buf.len(), 8);
    }

    #[test]
    fn the_clock_follows_the_fastest_snapshots_and_drifts_back_slowly() {
        let mut c = Clock::new(HZ);
        assert_eq!(c.server_tick(at_s(1.0)), None);
        c.on_snapshot(60, at_s(1.1)); // 100 ms late
        assert!((c.server_tick(at_s(1.1)).unwrap_or(0.0) - 60.0).abs() < 1e-9);
        c.on_snapshot(62, at_s(1.0 + 2.0 / 60.0 + 0.02)); // 20 ms late: jump
        let t = c.server_tick(at_s(1.0 + 2.0 / 60.0 + 0.02)).unwrap_or(0.0);
        assert!((t - 62.0).abs() < 1e-9);
        // A much later one moves it back by 2 % of its gap only.
        let now = 1.0 + 4.0 / 60.0 + 0.5;
        let before = c.server_tick(at_s(now)).unwrap_or(0.0);
        c.on_snapshot(64, at_s(now));
        let after = c.server_tick(at_s(now)).unwrap_or(0.0);
        assert!((before - after - 0.02 * (before - 64.0)).abs() < 1e-6);
    }
}
