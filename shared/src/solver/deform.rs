//! The deformable state of one car's control mesh and the substep phases
//! that advance it.
//!
//! One substep of length `h`, as the world calls it:
//! 1. [`Deformable::predict`]: remember positions, move points by velocity.
//! 2. contacts (world): push points out of obstacles.
//! 3. [`Deformable::solve`]: project the distance constraints (XPBD or PBD).
//! 4. contacts again (world), so nothing ends the substep inside an obstacle.
//! 5. [`Deformable::finish`]: deviation clamp, plastic flow and breaks,
//!    velocities from positions, damping.

use glam::Vec3;

use super::constraints::{self, Constraint};
use super::material::{MaterialId, MaterialTable};
use super::params::{SimParams, SolverKind};
use crate::control::ControlMesh;

/// Why a deformable could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeformError {
    /// The solver parameters are unusable.
    #[error("invalid simulation parameters: {0}")]
    Params(String),
    /// The material assignment does not match the control points.
    #[error("{given} material ids for {points} control points")]
    MaterialCount {
        /// Ids given.
        given: usize,
        /// Control points.
        points: usize,
    },
    /// A material has unusable constants.
    #[error("material {0} has invalid constants")]
    Material(usize),
}

/// Deformation state of one car, in its local frame. Indices from `len()` on
/// are the rigid core's anchors: they have no inverse mass and never move.
#[derive(Clone, Debug, PartialEq)]
pub struct Deformable {
    rest: Vec<Vec3>,
    pos: Vec<Vec3>,
    prev: Vec<Vec3>,
    /// Positions after [`Deformable::predict`], before the constraints.
    pred: Vec<Vec3>,
    vel: Vec<Vec3>,
    inv_mass: Vec<f32>,
    max_deviation: Vec<f32>,
    constraints: Vec<Constraint>,
    lambda: Vec<f32>,
    /// Per-constraint XPBD compliance over h² for the cached substep.
    alpha: Vec<f32>,
    /// Per-constraint projection gain for the cached substep.
    gain: Vec<f32>,
    /// `(h bits, iterations, method)` that `alpha` and `gain` are for.
    gains_for: Option<(u32, u32, SolverKind)>,
}

impl Deformable {
    /// Sets up the undamaged state of a control mesh with a material per point.
    pub fn new(
        cm: &ControlMesh,
        materials: &[MaterialId],
        table: &MaterialTable,
        params: &SimParams,
    ) -> Result<Self, DeformError> {
        params.validate().map_err(DeformError::Params)?;
        if materials.len() != cm.len() {
            return Err(DeformError::MaterialCount {
                given: materials.len(),
                points: cm.len(),
            });
        }
        if let Some(i) = table.0.iter().position(|m| !m.is_valid()) {
            return Err(DeformError::Material(i));
        }
        let mut pos = cm.rest.clone();
        pos.extend(constraints::core_anchors(cm));
        let mut inv_mass: Vec<f32> = cm.mass.iter().map(|m| 1.0 / m).collect();
        inv_mass.resize(pos.len(), 0.0);
        let constraints = constraints::build(cm, materials, table, params.bending);
        Ok(Self {
            rest: cm.rest.clone(),
            prev: pos.clone(),
            pred: pos.clone(),
            vel: vec![Vec3::ZERO; pos.len()],
            pos,
            inv_mass,
            max_deviation: vec![params.max_deviation_m; cm.len()],
            lambda: vec![0.0; constraints.len()],
            alpha: Vec::new(),
            gain: Vec::new(),
            gains_for: None,
            constraints,
        })
    }

    /// Number of control points (the core not counted).
    pub fn len(&self) -> usize {
        self.rest.len()
    }

    /// Whether there are no control points.
    pub fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }

    /// Current control-point positions (local frame).
    pub fn positions(&self) -> &[Vec3] {
        &self.pos[..self.rest.len()]
    }

    /// Rest positions of the undamaged car.
    pub fn rest(&self) -> &[Vec3] {
        &self.rest
    }

    /// Current velocities of the control points relative to the car.
    pub fn velocities(&self) -> &[Vec3] {
        &self.vel[..self.rest.len()]
    }

    /// Mass of point `i` in kg.
    pub fn mass(&self, i: usize) -> f32 {
        1.0 / self.inv_mass[i]
    }

    /// Largest deviation allowed for point `i`.
    pub fn max_deviation(&self, i: usize) -> f32 {
        self.max_deviation[i]
    }

    /// Overrides the largest deviation of point `i` (metres, clamped to
    /// 0..=3.9 so the quantised state stays in range).
    pub fn set_max_deviation(&mut self, i: usize, metres: f32) {
        if let Some(d) = self.max_deviation.get_mut(i) {
            *d = if metres.is_finite() {
                metres.clamp(0.0, 3.9)
            } else {
                0.0
            };
        }
    }

    /// The constraints (for inspection and tests).
    pub fn constraints(&self) -> &[Constraint] {
        &self.constraints
    }

    /// Where point `i` was after [`Deformable::predict`] in this substep;
    /// the constraints then moved it by `Δx`, and `m·Δx/h²` is the force the
    /// structure exerted on it.
    pub fn predicted(&self, i: usize) -> Vec3 {
        self.pred[i]
    }

    /// Moves point `i` to `p` (a contact correction). Non-finite input is ignored.
    pub fn set_position(&mut self, i: usize, p: Vec3) {
        if i < self.rest.len() && p.is_finite() {
            self.pos[i] = p;
        }
    }

    /// Phase 1: remember positions, advance by velocity.
    pub fn predict(&mut self, h: f32) {
        self.prev.copy_from_slice(&self.pos);
        let n = self.rest.len();
        for (p, v) in self.pos[..n].iter_mut().zip(&self.vel[..n]) {
            *p += *v * h;
        }
        self.pred.copy_from_slice(&self.pos);
        self.lambda.iter_mut().for_each(|l| *l = 0.0);
    }

    /// Phase 3: project every unbroken constraint, `params.iterations` times.
    pub fn solve(&mut self, h: f32, params: &SimParams) {
        let iters = params.iterations.max(1);
        self.refresh_gains(h, iters, params.solver);
        let xpbd = params.solver == SolverKind::Xpbd;
        for _ in 0..iters {
            let factors = self
                .alpha
                .iter()
                .zip(&self.gain)
                .zip(self.lambda.iter_mut());
            for (c, ((&alpha, &gain), lambda)) in self.constraints.iter().zip(factors) {
                if c.broken {
                    continue;
                }
                let (a, b) = (c.a as usize, c.b as usize);
                let d = self.pos[a] - self.pos[b];
                let len = d.length();
                if len < 1e-9 {
                    continue;
                }
                let err = len - c.rest;
                let dl = if xpbd {
                    let dl = (-err - alpha * *lambda) * gain;
                    *lambda += dl;
                    dl
                } else {
                    -err * gain
                };
                let step = d * (dl / len);
                self.pos[a] += step * self.inv_mass[a];
                self.pos[b] -= step * self.inv_mass[b];
            }
        }
    }

    /// Per-constraint factors for substep length `h`, recomputed only when
    /// `h`, the iteration count or the method changes. XPBD: `alpha =
    /// 1/(k h²)` and `gain = 1/(w + alpha)`; PBD: `gain = s/w` with the
    /// iteration-corrected stiffness `s = 1 - (1 - min(1, k h² w))^(1/n)`.
    fn refresh_gains(&mut self, h: f32, iters: u32, solver: SolverKind) {
        let key = (h.to_bits(), iters, solver);
        if self.gains_for == Some(key) {
            return;
        }
        self.gains_for = Some(key);
        self.alpha.clear();
        self.gain.clear();
        for c in &self.constraints {
            let w = self.inv_mass[c.a as usize] + self.inv_mass[c.b as usize];
            let kh2 = c.stiffness * h * h;
            let (alpha, gain) = match solver {
                SolverKind::Xpbd => {
                    let alpha = 1.0 / kh2;
                    (alpha, if w > 0.0 { 1.0 / (w + alpha) } else { 0.0 })
                }
                SolverKind::Pbd => {
                    let s0 = (kh2 * w).min(1.0);
                    let s = 1.0 - libm::powf(1.0 - s0, 1.0 / iters as f32);
                    (0.0, if w > 0.0 { s / w } else { 0.0 })
                }
            };
            self.alpha.push(alpha);
            self.gain.push(gain);
        }
    }

    /// Phase 5: clamp deviations, plastic flow and breaks, velocities and
    /// damping. Returns whether the clamp held any point back.
    pub fn finish(&mut self, h: f32, params: &SimParams) -> bool {
        let n = self.rest.len();
        let mut clamped = false;
        for i in 0..n {
            if !self.pos[i].is_finite() {
                self.pos[i] = self.prev[i];
            }
            let dev = self.pos[i] - self.rest[i];
            let max = self.max_deviation[i];
            let len2 = dev.length_squared();
            if len2 > max * max {
                self.pos[i] = self.rest[i] + dev * (max / len2.sqrt());
                // Crushed solid: the point stops moving relative to the car.
                self.prev[i] = self.pos[i];
                clamped = true;
            }
        }
        for c in &mut self.constraints {
            if c.broken {
                continue;
            }
            let len = self.pos[c.a as usize].distance(self.pos[c.b as usize]);
            let limit = (c.yield_strain * c.rest).max(c.elastic_limit_m)
                + c.hardening * (c.rest - c.original).abs();
            if len - c.rest > limit {
                c.rest = len - limit;
            } else if c.rest - len > limit {
                c.rest = (len + limit).max(1e-4);
            }
            if ((len - c.original) / c.original).abs() > c.break_strain {
                c.broken = true;
            }
        }
        let keep = 1.0 / (1.0 + params.damping_per_s * h);
        for i in 0..n {
            self.vel[i] = (self.pos[i] - self.prev[i]) * (keep / h);
        }
        clamped
    }

    /// Stops all relative motion (used when a car falls asleep).
    pub fn freeze(&mut self) {
        self.vel.iter_mut().for_each(|v| *v = Vec3::ZERO);
    }

    /// Whether every point lies within its deviation bound (plus `tol` m).
    pub fn within_deviation(&self, tol: f32) -> bool {
        self.positions()
            .iter()
            .zip(&self.rest)
            .zip(&self.max_deviation)
            .all(|((p, r), m)| p.distance(*r) <= m + tol)
    }
}
