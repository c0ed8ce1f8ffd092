//! The deformable state of one car's control mesh and the substep phases
//! that advance it.
//!
//! One substep of length `h`, as the world calls it:
//! 1. [`Deformable::predict`]: remember positions, move points by velocity.
//! 2. contacts (world): push points out of obstacles.
//! 3. [`Deformable::solve`]: project the elements' constraints (XPBD or PBD).
//! 4. contacts again (world), so nothing ends the substep inside an obstacle.
//! 5. [`Deformable::finish`]: deviation clamp, plastic flow and breaks,
//!    velocities from positions, damping.

use glam::Vec3;

use super::batch;
use super::material::{Material, MaterialId, MaterialTable};
use super::packed::Packed;
use super::params::{SimParams, SolverKind};
use super::prism_flow;
use super::tet::Tet;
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

/// Deformation state of one car, in its local frame. Nodes from `len()` on
/// are the rigid inner layer: they have no inverse mass and never move.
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
    /// Per point: its material's [`Material::spring_back_m_s`].
    spring_back: Vec<f32>,
    tets: Vec<Tet>,
    lambda: Vec<[f32; 2]>,
    /// The elements four to a quad, in an order that projects a quad at
    /// once with the same result as index order (see `packed`).
    packed: Packed,
    /// Where each prism's elements start (plus the end), for the plastic
    /// flow (`prism_flow`).
    prisms: Vec<u32>,
    /// Scratch: each element's strain norm in this substep's flow.
    norms: Vec<f32>,
    /// Scratch: the elements that yielded in this substep's flow.
    yielded: Vec<u32>,
    /// Highest angular frequency of any element at rest, rad/s.
    omega_max: f32,
}

impl Deformable {
    /// Sets up the undamaged state of a control mesh with a material per
    /// point (an element takes the mean of its control points' materials).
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
        let n = cm.len();
        let pos = cm.nodes();
        let mut inv_mass: Vec<f32> = cm.mass.iter().map(|m| 1.0 / m).collect();
        inv_mass.resize(pos.len(), 0.0);
        let (tets, prism): (Vec<Tet>, Vec<u32>) = cm
            .tets
            .iter()
            .zip(&cm.tet_mass)
            .zip(&cm.tet_prism)
            .zip(&cm.tet_share)
            .filter_map(|(((nodes, &mass), &prism), &share)| {
                let corners: Vec<&Material> = nodes
                    .iter()
                    .filter(|&&i| (i as usize) < n)
                    .map(|&i| table.get(materials[i as usize]))
                    .collect();
                let x = nodes.map(|i| pos[i as usize]);
                Tet::new(*nodes, x, mass, &Material::mean(&corners))
                    .map(|t| (Tet { share, ..t }, prism))
            })
            .unzip();
        let omega_max = tets
            .iter()
            .map(|t| t.omega_squared(t.nodes.map(|i| inv_mass[i as usize])))
            .fold(0.0f32, f32::max)
            .sqrt();
        let packed = Packed::new(&tets, &inv_mass);
        let prisms = prism_flow::prism_starts(&prism);
        Ok(Self {
            prisms,
            rest: cm.rest.clone(),
            packed,
            prev: pos.clone(),
            pred: pos.clone(),
            vel: vec![Vec3::ZERO; pos.len()],
            pos,
            inv_mass,
            max_deviation: vec![params.max_deviation_m; n],
            spring_back: materials
                .iter()
                .map(|&id| table.get(id).spring_back_m_s())
                .collect(),
            lambda: vec![[0.0; 2]; tets.len()],
            norms: vec![0.0; tets.len()],
            yielded: Vec::new(),
            tets,
            omega_max,
        })
    }

    /// Longest substep for which every element is resolved: `h·ω ≤ β`
    /// (`β = params.stability_beta`, ω the highest element frequency), s.
    pub fn stable_substep_s(&self, params: &SimParams) -> f32 {
        if self.omega_max > 0.0 {
            params.stability_beta / self.omega_max
        } else {
            f32::INFINITY
        }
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

    /// The fastest the structure at point `i` can spring back, m/s
    /// ([`Material::spring_back_m_s`] of its material).
    pub fn spring_back(&self, i: usize) -> f32 {
        self.spring_back[i]
    }

    /// Whether point `i` is held at its largest deviation (crushed solid):
    /// within a micrometre of it.
    pub fn at_clamp(&self, i: usize) -> bool {
        self.pos[i].distance(self.rest[i]) >= self.max_deviation[i] - 1e-6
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

    /// The volume elements (for inspection, tests and the lab's baselines).
    pub fn tets(&self) -> &[Tet] {
        &self.tets
    }

    /// Mass of every moving node (the control points), kg.
    pub fn masses(&self) -> Vec<f32> {
        self.inv_mass[..self.rest.len()]
            .iter()
            .map(|w| 1.0 / w)
            .collect()
    }

    /// Where point `i` was after [`Deformable::predict`] in this substep;
    /// the constraints then moved it by `Δx`, and `m·Δx/h²` is the force the
    /// structure exerted on it.
    pub fn predicted(&self, i: usize) -> Vec3 {
        self.pred[i]
    }

    /// Where point `i` was at the start of this substep (before
    /// [`Deformable::predict`]).
    pub fn previous(&self, i: usize) -> Vec3 {
        self.prev[i]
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
        self.lambda.iter_mut().for_each(|l| *l = [0.0; 2]);
    }

    /// Phase 3: project every unbroken element, `params.iterations` times.
    pub fn solve(&mut self, h: f32, params: &SimParams) {
        let iters = params.iterations.max(1);
        let inv_h2 = 1.0 / (h * h);
        let pbd = (params.solver == SolverKind::Pbd).then_some(iters);
        for _ in 0..iters {
            if pbd.is_none() {
                // XPBD: four elements at a time, the same bits as index order.
                batch::project_all(&self.packed, &mut self.lambda, &mut self.pos, inv_h2);
                continue;
            }
            for (t, lambda) in self.tets.iter().zip(self.lambda.iter_mut()) {
                if !t.broken {
                    t.project(&mut self.pos, &self.inv_mass, lambda, inv_h2, pbd);
                }
            }
        }
    }

    /// Phase 5: clamp deviations, plastic flow and breaks of the elements,
    /// velocities and damping. Returns whether the clamp held any point back.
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
        batch::strain_norms(&self.packed, &self.pos, &mut self.norms);
        self.yielded.clear();
        prism_flow::flow_prisms(
            &mut self.tets,
            &self.norms,
            &self.prisms,
            &self.pos,
            &mut self.yielded,
        );
        for &t in &self.yielded {
            self.packed.refresh(&self.tets, t as usize);
        }
        // Damping per second: the same decay per tick at any substep count.
        let keep = libm::expf(-params.damping_per_s * h);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::default_car;
    use crate::rng::SplitMix64;
    use crate::scenario::{crash_model, CrashConfig};

    /// The default car's deformable at `n` control points, every node moved
    /// by up to `jiggle_m` from rest (a seeded shake, as in a crash).
    fn shaken(n: u32, jiggle_m: f32, seed: u64) -> Deformable {
        let cfg = CrashConfig {
            control_points: n,
            ..CrashConfig::default()
        };
        let model = crash_model(&default_car(), &cfg).unwrap();
        let mut d =
            Deformable::new(&model.control, &model.materials, &model.table, &cfg.sim).unwrap();
        let mut rng = SplitMix64::new(seed);
        for i in 0..d.len() {
            let kick = Vec3::new(rng.unit(), rng.unit(), rng.unit()) * 2.0 - Vec3::ONE;
            d.pos[i] += kick * jiggle_m;
        }
        d
    }

    /// Projects every unbroken element once in index order with the scalar
    /// `Tet::project` (what the batched quads must reproduce).
    fn scalar_pass(d: &mut Deformable, inv_h2: f32) {
        for (t, lambda) in d.tets.iter().zip(d.lambda.iter_mut()) {
            if !t.broken {
                t.project(&mut d.pos, &d.inv_mass, lambda, inv_h2, None);
            }
        }
    }

    fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
        v.iter()
            .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
            .collect()
    }

    #[test]
    fn the_quads_give_the_bits_of_index_order_at_every_level_of_detail() {
        let params = SimParams::default();
        let h = 1.0 / 60.0 / 14.0;
        for (n, seed) in [(12, 1), (60, 2), (250, 3)] {
            let mut batched = shaken(n, 0.08, seed);
            // Some elements yielded and one broken, as after a hit.
            batched.finish(h, &params);
            let yielded = batched
                .tets
                .iter()
                .filter(|t| t.plastic_strain > 0.0)
                .count();
            assert!(yielded > 0, "N = {n}: the shake yields elements");
            batched.tets[3].broken = true;
            batched.packed.refresh(&batched.tets, 3);
            let mut scalar = batched.clone();
            for _ in 0..3 {
                batched.solve(h, &params);
                scalar_pass(&mut scalar, 1.0 / (h * h));
                assert_eq!(bits(&batched.pos), bits(&scalar.pos), "N = {n}");
                let lb = |d: &Deformable| -> Vec<[u32; 2]> {
                    d.lambda.iter().map(|l| l.map(f32::to_bits)).collect()
                };
                assert_eq!(lb(&batched), lb(&scalar), "N = {n}");
                batched.finish(h, &params);
                scalar.finish(h, &params);
                assert_eq!(batched, scalar, "N = {n}: the flow keeps the quads in step");
            }
        }
    }
}
