//! Mass-spring integrators on the control mesh, for the stability
//! experiment: explicit (forward) Euler and symplectic (semi-implicit) Euler,
//! the latter being what Rigs of Rods integrates its node-beam cars with.
//!
//! The same control mesh, masses and element stiffnesses as the crate's
//! solver: a spring along every edge of the shell's tetrahedra (to the rigid
//! inner layer where an edge reaches it), each tetrahedron lending its six
//! edges the stiffness `ê·m/(3·L²)` of its own compliance `1/(ê·m)` (a
//! Van Gelder-style lumping), each with a dashpot of damping ratio
//! [`DAMPING_RATIO`] (Rigs of Rods' beams carry one too). The core and its
//! inner layer are a rigid body of the car's whole mass that translates (no
//! rotation, no gravity, no ground). The wall is a penalty spring of stiffness
//! [`WALL_STIFFNESS_FACTOR`] times the mean spring stiffness on every point
//! past its plane. No plasticity: the springs are elastic, so the energy can
//! only fall; growth is the integrator's.

use std::collections::BTreeMap;

use crumple_shared::solver::{Deformable, SimParams};
use crumple_shared::world::CarModel;
use glam::Vec3;

use crate::LabError;

/// Damping ratio of each spring's dashpot.
pub const DAMPING_RATIO: f32 = 0.1;
/// Wall penalty stiffness over the mean spring stiffness.
pub const WALL_STIFFNESS_FACTOR: f32 = 4.0;

/// The two integrators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// `x += v dt; v += a dt` (both from the old state).
    ExplicitEuler,
    /// `v += a dt; x += v dt` (Rigs of Rods style).
    SymplecticEuler,
}

#[derive(Clone, Copy, Debug)]
struct Spring {
    a: usize,
    /// A point index, or `n + j` for inner-layer node `j`.
    b: usize,
    rest: f32,
    k: f32,
    c: f32,
}

/// A mass-spring car moving along +X towards a wall.
#[derive(Clone, Debug)]
pub struct MassSpring {
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    m: Vec<f32>,
    rest_rel: Vec<Vec3>,
    anchors_rel: Vec<Vec3>,
    core_x: Vec3,
    core_v: Vec3,
    core_m: f32,
    springs: Vec<Spring>,
    wall_x: f32,
    k_wall: f32,
    max_dev: f32,
    f: Vec<Vec3>,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// 0 stable, 1 energy growth > 10 %, 2 deviation bound, 3 NaN/Inf
    /// (indices into [`crate::chart::CLASSES`]).
    pub class: usize,
    /// Largest energy over the initial energy.
    pub max_energy_ratio: f64,
}

impl MassSpring {
    /// Sets up the car of `model` (its material table already applied) at
    /// speed `speed` m/s, its nose `gap_m` from the wall.
    pub fn new(model: &CarModel, speed: f32, gap_m: f32, max_dev: f32) -> Result<Self, LabError> {
        let cm = &model.control;
        let params = SimParams::default();
        let d = Deformable::new(cm, &model.materials, &model.table, &params)
            .map_err(crumple_shared::world::WorldError::from)?;
        let n = cm.len();
        let nodes = cm.nodes();
        let mut stiffness: BTreeMap<(usize, usize), f32> = BTreeMap::new();
        for t in d.tets() {
            let v = t.nodes.map(|i| i as usize);
            for (p, q) in [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)] {
                let (a, b) = (v[p].min(v[q]), v[p].max(v[q]));
                if a >= n {
                    continue;
                }
                let len2 = nodes[a].distance_squared(nodes[b]).max(1e-8);
                *stiffness.entry((a, b)).or_default() += 1.0 / (t.compliance_dev * 3.0 * len2);
            }
        }
        let springs: Vec<Spring> = stiffness
            .into_iter()
            .map(|((a, b), k)| {
                let m_red = if b < n {
                    cm.mass[a] * cm.mass[b] / (cm.mass[a] + cm.mass[b])
                } else {
                    cm.mass[a]
                };
                Spring {
                    a,
                    b,
                    rest: nodes[a].distance(nodes[b]),
                    k,
                    c: 2.0 * DAMPING_RATIO * (k * m_red).sqrt(),
                }
            })
            .collect();
        let k_mean = springs.iter().map(|s| s.k).sum::<f32>() / springs.len().max(1) as f32;
        let nose = cm.rest.iter().map(|p| p.x).fold(f32::MIN, f32::max);
        Ok(Self {
            x: cm.rest.clone(),
            v: vec![Vec3::X * speed; n],
            m: cm.mass.clone(),
            rest_rel: cm.rest.iter().map(|p| *p - cm.core).collect(),
            anchors_rel: cm.inner.iter().map(|p| *p - cm.core).collect(),
            core_x: cm.core,
            core_v: Vec3::X * speed,
            core_m: model.mass_kg,
            springs,
            wall_x: nose + gap_m,
            k_wall: WALL_STIFFNESS_FACTOR * k_mean,
            max_dev,
            f: vec![Vec3::ZERO; n],
        })
    }

    /// An upper estimate of the highest angular frequency, rad/s: the largest
    /// `sqrt(sum k / m)` over the points (Gershgorin's bound of the
    /// stiffness matrix over the mass).
    pub fn omega_max(&self) -> f64 {
        let mut ksum = vec![0.0f64; self.x.len()];
        for s in &self.springs {
            ksum[s.a] += f64::from(s.k);
            if s.b < self.x.len() {
                ksum[s.b] += f64::from(s.k);
            }
        }
        ksum.iter()
            .zip(&self.m)
            .map(|(k, m)| (2.0 * k / f64::from(*m)).sqrt())
            .fold(0.0, f64::max)
    }

    fn point(&self, i: usize) -> (Vec3, Vec3) {
        let n = self.x.len();
        if i < n {
            (self.x[i], self.v[i])
        } else {
            (self.core_x + self.anchors_rel[i - n], self.core_v)
        }
    }

    /// Forces on the points (into `self.f`) and on the core; the energy.
    fn forces(&mut self) -> (Vec3, f64) {
        let n = self.x.len();
        self.f.iter_mut().for_each(|f| *f = Vec3::ZERO);
        let mut core_f = Vec3::ZERO;
        let mut pe = 0.0f64;
        for s in &self.springs {
            let (xa, va) = self.point(s.a);
            let (xb, vb) = self.point(s.b);
            let d = xb - xa;
            let len = d.length();
            if len < 1e-9 {
                continue;
            }
            let dir = d / len;
            let stretch = len - s.rest;
            pe += 0.5 * f64::from(s.k) * f64::from(stretch) * f64::from(stretch);
            let f = dir * (s.k * stretch + s.c * (vb - va).dot(dir));
            self.f[s.a] += f;
            if s.b < n {
                self.f[s.b] -= f;
            } else {
                core_f -= f;
            }
        }
        for i in 0..n {
            let pen = self.x[i].x - self.wall_x;
            if pen > 0.0 {
                self.f[i].x -= self.k_wall * pen;
                pe += 0.5 * f64::from(self.k_wall) * f64::from(pen) * f64::from(pen);
            }
        }
        (core_f, pe)
    }

    fn kinetic(&self) -> f64 {
        let pts: f64 = self
            .v
            .iter()
            .zip(&self.m)
            .map(|(v, m)| 0.5 * f64::from(*m) * f64::from(v.length_squared()))
            .sum();
        pts + 0.5 * f64::from(self.core_m) * f64::from(self.core_v.length_squared())
    }

    /// Runs `steps` steps of `dt` and classifies the outcome.
    pub fn run(&mut self, integrator: Integrator, dt: f32, steps: u64) -> Outcome {
        let e0 = self.kinetic();
        let mut max_ratio = 1.0f64;
        for _ in 0..steps {
            let (core_f, pe) = self.forces();
            let e = self.kinetic() + pe;
            max_ratio = max_ratio.max(e / e0);
            match integrator {
                Integrator::ExplicitEuler => {
                    for i in 0..self.x.len() {
                        self.x[i] += self.v[i] * dt;
                        self.v[i] += self.f[i] * (dt / self.m[i]);
                    }
                    self.core_x += self.core_v * dt;
                    self.core_v += core_f * (dt / self.core_m);
                }
                Integrator::SymplecticEuler => {
                    for i in 0..self.x.len() {
                        self.v[i] += self.f[i] * (dt / self.m[i]);
                        self.x[i] += self.v[i] * dt;
                    }
                    self.core_v += core_f * (dt / self.core_m);
                    self.core_x += self.core_v * dt;
                }
            }
            if let Some(o) = self.check(max_ratio) {
                return o;
            }
        }
        let (_, pe) = self.forces();
        max_ratio = max_ratio.max((self.kinetic() + pe) / e0);
        self.check(max_ratio).unwrap_or(Outcome {
            class: 0,
            max_energy_ratio: max_ratio,
        })
    }

    fn check(&self, ratio: f64) -> Option<Outcome> {
        let finite = self.x.iter().chain(&self.v).all(|p| p.is_finite())
            && self.core_x.is_finite()
            && ratio.is_finite();
        let class = if !finite {
            3
        } else if self
            .x
            .iter()
            .zip(&self.rest_rel)
            .any(|(x, r)| (*x - self.core_x - *r).length() > self.max_dev)
        {
            2
        } else if ratio > 1.1 {
            1
        } else {
            return None;
        };
        Some(Outcome {
            class,
            max_energy_ratio: ratio,
        })
    }
}
