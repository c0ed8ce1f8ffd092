//! The viewer's scene state and the binary messages it sends to pages.
//!
//! The scene holds every model's triangles and rest positions and every
//! car's current (skinned, car-frame) positions, per-vertex displacement
//! from rest and pose. It is fed by whatever mirrors the server (see
//! [`super::feed`]) and tests feed it by hand. Each change comes back as
//! the message that tells a page about it: only the vertex ranges that
//! changed, poses at a modest rate; [`Scene::full_state`] gives a page
//! that connects late everything at once.
//!
//! # Messages (WebSocket binary frames, little-endian, 4-byte aligned)
//!
//! Every message starts with a 4-byte header `u8 kind, u8 a, u16 b`.
//!
//! | kind | name | header a, b | body |
//! |---:|---|---|---|
//! | 0 | `INFO` | version, 0 | `u32 tick_hz, u32 own_car (u32::MAX: none), f32 disp_unit_m, f32 auto_max_step_m, f32 pos_unit_m` (see [`super::heat::auto_max`]) |
//! | 1 | `MODEL` | index width 2 or 4, 0 | `u32 model, u32 vertices, u32 indices`, the indices (u16 padded to 4 bytes, or u32) |
//! | 2 | `CAR` | 0, 0 | `u32 car, u32 model, u32 vertices`, `vertices × i16 x, y, z`, `vertices × u16 disp` |
//! | 3 | `RANGES` | 0, 0 | `u32 car, u32 ranges`, then per range `u32 start, u32 len, len × i16 x, y, z, len × u16 disp` |
//! | 4 | `POSES` | 0, count | per car `u32 car, f32 px, py, pz, f32 qx, qy, qz, qw, u32 flags (1: at rest)` |
//! | 5 | `READY` | 0, 0 | none: the full state is complete |
//!
//! Positions are in the car's frame in units of [`POS_UNIT_M`] (2^-12 m,
//! ±8 m); a pose places it in the world. A vertex is sent when its
//! quantised position changes, so 8 bytes a vertex carry a change. `disp` is the vertex's distance from its rest position in units of
//! [`DISP_UNIT_M`] (0.1 mm, saturating at 6.55 m).

use std::collections::BTreeMap;

use glam::{Quat, Vec3};

use super::heat::AUTO_MAX_STEP_M;

/// Version of the page protocol (the `INFO` message's header byte).
pub const PAGE_PROTOCOL: u8 = 1;
/// The unit of per-vertex displacement, m.
pub const DISP_UNIT_M: f32 = 1.0e-4;
/// Most vertices of one model the viewer takes.
pub const MAX_VERTICES: usize = 1 << 20;
/// Most triangles of one model.
pub const MAX_TRIANGLES: usize = 1 << 21;
/// The unit of positions on the page's wire, m (2^-12: a vertex is within
/// 0.12 mm of the mirror's, and within ±8 m of the car's origin).
pub const POS_UNIT_M: f32 = 1.0 / 4096.0;
/// Most cars in a scene.
pub const MAX_CARS: usize = 1024;

/// Message kinds.
pub mod kind {
    /// Scene parameters.
    pub const INFO: u8 = 0;
    /// A model's triangles.
    pub const MODEL: u8 = 1;
    /// A car's whole mesh.
    pub const CAR: u8 = 2;
    /// Changed vertex ranges of one car.
    pub const RANGES: u8 = 3;
    /// Car poses.
    pub const POSES: u8 = 4;
    /// End of the full state.
    pub const READY: u8 = 5;
}

/// Why the scene refused a change.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SceneError {
    /// The model has more vertices or triangles than the viewer takes.
    #[error("model {model}: {vertices} vertices, {triangles} triangles is too large")]
    TooLarge {
        /// The model.
        model: u32,
        /// Its vertices.
        vertices: usize,
        /// Its triangles.
        triangles: usize,
    },
    /// A triangle names a vertex the model does not have.
    #[error("model {0}: triangle index out of range")]
    IndexOutOfRange(u32),
    /// A car names a model the scene does not have.
    #[error("unknown model {0}")]
    UnknownModel(u32),
    /// The car is not in the scene.
    #[error("unknown car {0}")]
    UnknownCar(u32),
    /// The scene already has [`MAX_CARS`] cars.
    #[error("too many cars")]
    TooManyCars,
    /// Positions given for a car do not match its model's vertex count.
    #[error("car {car}: {got} positions for {want} vertices")]
    VertexCount {
        /// The car.
        car: u32,
        /// Positions given.
        got: usize,
        /// Its model's vertices.
        want: usize,
    },
}

/// Where a car is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position of the car frame's origin, m.
    pub position: Vec3,
    /// Orientation.
    pub rotation: Quat,
    /// At rest.
    pub at_rest: bool,
}

#[derive(Debug)]
struct Model {
    rest: Vec<Vec3>,
    indices: Vec<u32>,
}

#[derive(Debug)]
struct Car {
    model: u32,
    /// What pages hold: `codes` in metres.
    positions: Vec<Vec3>,
    codes: Vec<[i16; 3]>,
    disp: Vec<u16>,
    pose: Option<Pose>,
    /// The pose the last [`Scene::poses_message`] carried.
    sent_pose: Option<Pose>,
}

/// The scene every page is shown (see the module docs).
#[derive(Debug, Default)]
pub struct Scene {
    tick_hz: u32,
    own_car: Option<u32>,
    models: BTreeMap<u32, Model>,
    cars: BTreeMap<u32, Car>,
}

/// What one car looks like, for summaries and tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarSummary {
    /// The car.
    pub car: u32,
    /// Its model.
    pub model: u32,
    /// Vertices.
    pub vertices: usize,
    /// Largest vertex displacement from rest, m.
    pub max_disp_m: f32,
    /// Vertices displaced by at least a millimetre.
    pub dented_vertices: usize,
}

impl Scene {
    /// An empty scene of a server ticking at `tick_hz`.
    pub fn new(tick_hz: u32) -> Self {
        Self {
            tick_hz,
            ..Self::default()
        }
    }

    /// The server's tick rate and the car this client drives, if any
    /// (shown to the page).
    pub fn set_info(&mut self, tick_hz: u32, own_car: Option<u32>) {
        self.tick_hz = tick_hz;
        self.own_car = own_car;
    }

    /// Forgets every model and car (a new session: its models may differ).
    pub fn clear(&mut self) {
        self.models.clear();
        self.cars.clear();
    }

    /// Whether the scene has `model`.
    pub fn has_model(&self, model: u32) -> bool {
        self.models.contains_key(&model)
    }

    /// Adds (or replaces) a model: its rest positions and triangles.
    /// Returns its `MODEL` message.
    pub fn add_model(
        &mut self,
        model: u32,
        rest: Vec<Vec3>,
        triangles: &[[u32; 3]],
    ) -> Result<Vec<u8>, SceneError> {
        if rest.len() > MAX_VERTICES || triangles.len() > MAX_TRIANGLES {
            return Err(SceneError::TooLarge {
                model,
                vertices: rest.len(),
                triangles: triangles.len(),
            });
        }
        let n = rest.len() as u32;
        let indices: Vec<u32> = triangles.iter().flatten().copied().collect();
        if indices.iter().any(|&i| i >= n) {
            return Err(SceneError::IndexOutOfRange(model));
        }
        let m = Model { rest, indices };
        let msg = encode_model(model, &m);
        self.models.insert(model, m);
        Ok(msg)
    }

    /// Adds (or resets) `car` of `model`, at rest shape. Returns its `CAR`
    /// message.
    pub fn add_car(&mut self, car: u32, model: u32) -> Result<Vec<u8>, SceneError> {
        let m = self
            .models
            .get(&model)
            .ok_or(SceneError::UnknownModel(model))?;
        if !self.cars.contains_key(&car) && self.cars.len() >= MAX_CARS {
            return Err(SceneError::TooManyCars);
        }
        let codes: Vec<[i16; 3]> = m.rest.iter().map(|&p| pos_code(p)).collect();
        let c = Car {
            model,
            positions: codes.iter().map(|&c| pos_of(c)).collect(),
            codes,
            disp: vec![0; m.rest.len()],
            pose: None,
            sent_pose: None,
        };
        let msg = encode_car(car, &c);
        self.cars.insert(car, c);
        Ok(msg)
    }

    /// Moves `car`'s vertices to `positions` (car frame). Returns the
    /// `RANGES` message of the vertices whose quantised position
    /// ([`POS_UNIT_M`]) changed from what the scene (and so every page)
    /// holds (`None`: none did).
    pub fn update_car(
        &mut self,
        car: u32,
        positions: &[Vec3],
    ) -> Result<Option<Vec<u8>>, SceneError> {
        let c = self.cars.get_mut(&car).ok_or(SceneError::UnknownCar(car))?;
        if positions.len() != c.positions.len() {
            return Err(SceneError::VertexCount {
                car,
                got: positions.len(),
                want: c.positions.len(),
            });
        }
        let rest = &self
            .models
            .get(&c.model)
            .ok_or(SceneError::UnknownModel(c.model))?
            .rest;
        let mut ranges: Vec<(u32, u32)> = Vec::new();
        for (i, (&new, code)) in positions.iter().zip(c.codes.iter_mut()).enumerate() {
            let q = pos_code(new);
            if q == *code {
                continue;
            }
            *code = q;
            c.positions[i] = pos_of(q);
            c.disp[i] = disp_units(new, rest[i]);
            let i = i as u32;
            match ranges.last_mut() {
                Some((start, len)) if *start + *len == i => *len += 1,
                _ => ranges.push((i, 1)),
            }
        }
        if ranges.is_empty() {
            return Ok(None);
        }
        Ok(Some(encode_ranges(car, c, &ranges)))
    }

    /// Sets `car`'s pose (sent with the next [`Self::poses_message`]).
    pub fn set_pose(&mut self, car: u32, pose: Pose) -> Result<(), SceneError> {
        let c = self.cars.get_mut(&car).ok_or(SceneError::UnknownCar(car))?;
        c.pose = Some(pose);
        Ok(())
    }

    /// The `POSES` message of the cars whose pose changed since the last
    /// call (`None`: none did).
    pub fn poses_message(&mut self) -> Option<Vec<u8>> {
        let changed: Vec<(u32, Pose)> = self
            .cars
            .iter_mut()
            .filter_map(|(&id, c)| {
                let p = c.pose?;
                if c.sent_pose == Some(p) {
                    return None;
                }
                c.sent_pose = Some(p);
                Some((id, p))
            })
            .collect();
        (!changed.is_empty()).then(|| encode_poses(&changed))
    }

    /// Everything a page that connects now needs, in order: `INFO`, every
    /// `MODEL`, every `CAR` as it is now, `POSES` of every car with a
    /// pose, `READY`.
    pub fn full_state(&self) -> Vec<Vec<u8>> {
        let mut out = vec![encode_info(self.tick_hz, self.own_car)];
        out.extend(self.models.iter().map(|(&id, m)| encode_model(id, m)));
        out.extend(self.cars.iter().map(|(&id, c)| encode_car(id, c)));
        let poses: Vec<(u32, Pose)> = self
            .cars
            .iter()
            .filter_map(|(&id, c)| Some((id, c.pose?)))
            .collect();
        if !poses.is_empty() {
            out.push(encode_poses(&poses));
        }
        out.push(vec![kind::READY, 0, 0, 0]);
        out
    }

    /// Every car, in id order.
    pub fn summary(&self) -> Vec<CarSummary> {
        self.cars
            .iter()
            .map(|(&car, c)| CarSummary {
                car,
                model: c.model,
                vertices: c.positions.len(),
                max_disp_m: f32::from(c.disp.iter().copied().max().unwrap_or(0)) * DISP_UNIT_M,
                dented_vertices: c.disp.iter().filter(|&&d| d >= 10).count(),
            })
            .collect()
    }

    /// `car`'s positions (car frame).
    pub fn positions(&self, car: u32) -> Option<&[Vec3]> {
        self.cars.get(&car).map(|c| c.positions.as_slice())
    }

    /// `car`'s displacements in [`DISP_UNIT_M`].
    pub fn displacements(&self, car: u32) -> Option<&[u16]> {
        self.cars.get(&car).map(|c| c.disp.as_slice())
    }
}

/// `p` in [`POS_UNIT_M`], saturating (NaN is 0).
fn pos_code(p: Vec3) -> [i16; 3] {
    p.to_array()
        .map(|v| (v / POS_UNIT_M).round().clamp(-32768.0, 32767.0) as i16)
}

fn pos_of(c: [i16; 3]) -> Vec3 {
    Vec3::from_array(c.map(|v| f32::from(v) * POS_UNIT_M))
}

/// `p`'s distance from `rest` in [`DISP_UNIT_M`], saturating (a
/// non-finite distance is the maximum).
fn disp_units(p: Vec3, rest: Vec3) -> u16 {
    let d = p.distance(rest) / DISP_UNIT_M;
    if d.is_finite() {
        d.round().clamp(0.0, f32::from(u16::MAX)) as u16
    } else {
        u16::MAX
    }
}

fn header(out: &mut Vec<u8>, kind: u8, a: u8, b: u16) {
    out.push(kind);
    out.push(a);
    out.extend_from_slice(&b.to_le_bytes());
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_f32(out: &mut Vec<u8>, v: f32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn pad4(out: &mut Vec<u8>) {
    while out.len() % 4 != 0 {
        out.push(0);
    }
}

fn put_vertices(out: &mut Vec<u8>, codes: &[[i16; 3]], disp: &[u16]) {
    for c in codes {
        for v in c {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for d in disp {
        out.extend_from_slice(&d.to_le_bytes());
    }
    pad4(out);
}

fn encode_info(tick_hz: u32, own_car: Option<u32>) -> Vec<u8> {
    let mut out = Vec::with_capacity(24);
    header(&mut out, kind::INFO, PAGE_PROTOCOL, 0);
    put_u32(&mut out, tick_hz);
    put_u32(&mut out, own_car.unwrap_or(u32::MAX));
    put_f32(&mut out, DISP_UNIT_M);
    put_f32(&mut out, AUTO_MAX_STEP_M);
    put_f32(&mut out, POS_UNIT_M);
    out
}

fn encode_model(model: u32, m: &Model) -> Vec<u8> {
    let wide = m.rest.len() > usize::from(u16::MAX);
    let width = if wide { 4 } else { 2 };
    let mut out = Vec::with_capacity(16 + m.indices.len() * width);
    header(&mut out, kind::MODEL, width as u8, 0);
    put_u32(&mut out, model);
    put_u32(&mut out, m.rest.len() as u32);
    put_u32(&mut out, m.indices.len() as u32);
    for &i in &m.indices {
        if wide {
            put_u32(&mut out, i);
        } else {
            out.extend_from_slice(&(i as u16).to_le_bytes());
        }
    }
    pad4(&mut out);
    out
}

fn encode_car(car: u32, c: &Car) -> Vec<u8> {
    let mut out = Vec::with_capacity(16 + c.positions.len() * 8 + 2);
    header(&mut out, kind::CAR, 0, 0);
    put_u32(&mut out, car);
    put_u32(&mut out, c.model);
    put_u32(&mut out, c.positions.len() as u32);
    put_vertices(&mut out, &c.codes, &c.disp);
    out
}

fn encode_ranges(car: u32, c: &Car, ranges: &[(u32, u32)]) -> Vec<u8> {
    let vertices: u32 = ranges.iter().map(|r| r.1).sum();
    let mut out = Vec::with_capacity(12 + ranges.len() * 12 + vertices as usize * 8);
    header(&mut out, kind::RANGES, 0, 0);
    put_u32(&mut out, car);
    put_u32(&mut out, ranges.len() as u32);
    for &(start, len) in ranges {
        put_u32(&mut out, start);
        put_u32(&mut out, len);
        let r = start as usize..(start + len) as usize;
        put_vertices(&mut out, &c.codes[r.clone()], &c.disp[r]);
    }
    out
}

fn encode_poses(poses: &[(u32, Pose)]) -> Vec<u8> {
    let mut out = Vec::with_capacity(4 + poses.len() * 36);
    // At most MAX_CARS (1024) poses, within u16.
    header(&mut out, kind::POSES, 0, poses.len().min(MAX_CARS) as u16);
    for (id, p) in poses.iter().take(MAX_CARS) {
        put_u32(&mut out, *id);
        for v in p.position.to_array() {
            put_f32(&mut out, v);
        }
        for v in p.rotation.to_array() {
            put_f32(&mut out, v);
        }
        put_u32(&mut out, u32::from(p.at_rest));
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn u32_at(b: &[u8], at: usize) -> u32 {
        u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
    }

    fn f32_at(b: &[u8], at: usize) -> f32 {
        f32::from_le_bytes(b[at..at + 4].try_into().unwrap())
    }

    fn u16_at(b: &[u8], at: usize) -> u16 {
        u16::from_le_bytes(b[at..at + 2].try_into().unwrap())
    }

    fn pos_at(b: &[u8], at: usize) -> Vec3 {
        let c = |k: usize| f32::from(u16_at(b, at + k * 2) as i16) * POS_UNIT_M;
        Vec3::new(c(0), c(1), c(2))
    }

    /// A model of `n` vertices on a 1/16 m grid (exact in position units)
    /// and a fan of triangles.
    fn scene(n: u32) -> Scene {
        let rest: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new((i % 100) as f32 * 0.0625, (i / 100) as f32 * 0.0625, 0.0))
            .collect();
        let tris: Vec<[u32; 3]> = (1..n - 1).map(|i| [0, i, i + 1]).collect();
        let mut s = Scene::new(60);
        s.add_model(7, rest, &tris).unwrap();
        s.add_car(3, 7).unwrap();
        s
    }

    /// Decodes a `RANGES` message into (start, positions, disps) per range.
    fn ranges(msg: &[u8]) -> Vec<(u32, Vec<Vec3>, Vec<u16>)> {
        assert_eq!(msg[0], kind::RANGES);
        let n = u32_at(msg, 8);
        let mut at = 12;
        let mut out = Vec::new();
        for _ in 0..n {
            let start = u32_at(msg, at);
            let len = u32_at(msg, at + 4) as usize;
            at += 8;
            let pos: Vec<Vec3> = (0..len).map(|i| pos_at(msg, at + i * 6)).collect();
            at += len * 6;
            let disp: Vec<u16> = (0..len).map(|i| u16_at(msg, at + i * 2)).collect();
            at += len * 2;
            out.push((start, pos, disp));
        }
        assert_eq!(at, msg.len(), "trailing bytes");
        out
    }

    fn near(a: Vec3, b: Vec3) -> bool {
        (a - b).abs().max_element() <= POS_UNIT_M / 2.0
    }

    #[test]
    fn an_update_carries_only_the_changed_ranges() {
        let mut s = scene(1000);
        let mut p = s.positions(3).unwrap().to_vec();
        // Two dents: vertices 10..13 by 5 cm up, 500 by 2 mm.
        for v in &mut p[10..13] {
            v.y += 0.05;
        }
        p[500].z -= 0.002;
        let msg = s.update_car(3, &p).unwrap().unwrap();
        let r = ranges(&msg);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].0, 10);
        for (got, want) in r[0].1.iter().zip(&p[10..13]) {
            assert!(near(*got, *want), "{got} {want}");
        }
        assert_eq!(r[0].2, vec![500, 500, 500]);
        assert_eq!(r[1].0, 500);
        assert_eq!(r[1].2, vec![20]);
        // 12 header + 2 × 8 range heads + 4 vertices × (6 + 2).
        assert_eq!(msg.len(), 12 + 16 + 4 * 8);
        // The same positions again: nothing to send; nor for a move within
        // the position quantum (0.1 mm of 0.24), which pages do not get.
        assert_eq!(s.update_car(3, &p).unwrap(), None);
        let held = s.positions(3).unwrap()[11];
        let mut q = p.clone();
        q[11].y += 0.0001;
        assert_eq!(s.update_car(3, &q).unwrap(), None);
        assert_eq!(s.positions(3).unwrap()[11], held, "held, not moved");
        q[11].y += 0.0002;
        let r = ranges(&s.update_car(3, &q).unwrap().unwrap());
        assert_eq!((r.len(), r[0].0, r[0].2[0]), (1, 11, 503));
        assert!(near(r[0].1[0], q[11]));
        p[11] = q[11];
        // Moving one dent back sends just it, and its displacement is 0.
        p[500].z += 0.002;
        let r = ranges(&s.update_car(3, &p).unwrap().unwrap());
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].0, 500);
        assert_eq!(r[0].2, vec![0]);
        let sum = s.summary();
        assert_eq!(sum[0].dented_vertices, 3);
        assert!((sum[0].max_disp_m - 0.0503).abs() < 1e-4);
    }

    #[test]
    fn a_late_page_gets_the_full_current_state() {
        let mut s = scene(100);
        let mut p = s.positions(3).unwrap().to_vec();
        p[42].x += 0.25;
        s.update_car(3, &p).unwrap();
        s.set_pose(
            3,
            Pose {
                position: Vec3::new(1.0, 0.5, -2.0),
                rotation: Quat::from_rotation_y(0.5),
                at_rest: true,
            },
        )
        .unwrap();
        let full = s.full_state();
        let kinds: Vec<u8> = full.iter().map(|m| m[0]).collect();
        assert_eq!(
            kinds,
            vec![kind::INFO, kind::MODEL, kind::CAR, kind::POSES, kind::READY]
        );
        let info = &full[0];
        assert_eq!((info[1], u32_at(info, 4)), (PAGE_PROTOCOL, 60));
        assert_eq!(f32_at(info, 12), DISP_UNIT_M);
        assert_eq!(f32_at(info, 20), POS_UNIT_M);
        // The model: 98 triangles of u16 indices.
        let model = &full[1];
        assert_eq!((model[1], u32_at(model, 4), u32_at(model, 8)), (2, 7, 100));
        assert_eq!(u32_at(model, 12), 98 * 3);
        assert_eq!(model.len(), 16 + 98 * 3 * 2);
        // The car: every vertex as it is now, with vertex 42's 25 cm dent.
        let car = &full[2];
        assert_eq!(
            (u32_at(car, 4), u32_at(car, 8), u32_at(car, 12)),
            (3, 7, 100)
        );
        assert!(near(
            pos_at(car, 16 + 42 * 6),
            Vec3::new(42.0 * 0.0625 + 0.25, 0.0, 0.0)
        ));
        assert!(near(
            pos_at(car, 16 + 41 * 6),
            Vec3::new(41.0 * 0.0625, 0.0, 0.0)
        ));
        assert_eq!(u16_at(car, 16 + 600 + 42 * 2), 2500);
        assert_eq!(u16_at(car, 16 + 600 + 41 * 2), 0);
        assert_eq!(car.len(), 16 + 100 * 8);
        // The pose.
        let poses = &full[3];
        assert_eq!((u16_at(poses, 2), u32_at(poses, 4)), (1, 3));
        assert_eq!(f32_at(poses, 8), 1.0);
        assert_eq!(u32_at(poses, 36), 1);
    }

    #[test]
    fn poses_go_out_only_when_they_change() {
        let mut s = scene(10);
        s.add_car(4, 7).unwrap();
        assert_eq!(s.poses_message(), None);
        let pose = Pose {
            position: Vec3::ZERO,
            rotation: Quat::IDENTITY,
            at_rest: false,
        };
        s.set_pose(3, pose).unwrap();
        s.set_pose(4, pose).unwrap();
        let m = s.poses_message().unwrap();
        assert_eq!((u16_at(&m, 2), m.len()), (2, 4 + 2 * 36));
        assert_eq!(s.poses_message(), None);
        s.set_pose(
            4,
            Pose {
                position: Vec3::X,
                ..pose
            },
        )
        .unwrap();
        let m = s.poses_message().unwrap();
        assert_eq!((u16_at(&m, 2), u32_at(&m, 4)), (1, 4));
    }

    #[test]
    fn bad_input_is_refused_not_a_panic() {
        let mut s = scene(10);
        assert_eq!(
            s.add_model(1, vec![Vec3::ZERO; 3], &[[0, 1, 3]]),
            Err(SceneError::IndexOutOfRange(1))
        );
        assert_eq!(s.add_car(1, 99), Err(SceneError::UnknownModel(99)));
        assert_eq!(
            s.update_car(3, &[Vec3::ZERO; 9]),
            Err(SceneError::VertexCount {
                car: 3,
                got: 9,
                want: 10
            })
        );
        assert_eq!(s.update_car(9, &[]), Err(SceneError::UnknownCar(9)));
        // A NaN position saturates its displacement.
        let mut p = s.positions(3).unwrap().to_vec();
        p[2] = Vec3::new(f32::NAN, 1.0, 0.0);
        s.update_car(3, &p).unwrap().unwrap();
        assert_eq!(s.displacements(3).unwrap()[2], u16::MAX);
        // A vertex 10 m away saturates too, and its position stops at 8 m.
        p[2] = Vec3::new(0.1, 10.0, 0.0);
        s.update_car(3, &p).unwrap().unwrap();
        assert_eq!(s.displacements(3).unwrap()[2], u16::MAX);
        assert!((s.positions(3).unwrap()[2].y - 8.0).abs() < 1e-3);
    }
}
