//! One volume element of the control mesh: a tetrahedron with a stable
//! Neo-Hookean energy (Macklin & Müller 2021) solved as two XPBD
//! constraints, and plastic flow of its rest shape.
//!
//! With `F = D_s·D_m⁻¹` (current edge vectors over rest edge vectors):
//! - deviatoric `C_D = |F|_F − √3`, compliance `1/(μ̂·m)`;
//! - hydrostatic `C_H = det F − 1`, compliance `1/(λ̂·m)`;
//!
//! where `m` is the element's mass and `μ̂ = ê`, `λ̂ = ê·(λ/μ)` are the
//! material's specific moduli: both vanish only at rest (up to rotation), and
//! the stiffness is a property of the material and the element's mass, not
//! of the level of detail.
//!
//! Plasticity (F = F_e·F_p): when the Frobenius norm of the elastic Green
//! strain `E = (FᵀF − I)/2` passes the elastic limit `ε_y + H·ε_p`, the rest
//! metric `D_mᵀD_m` moves towards the current one by the fraction that brings
//! the strain back to the limit, and the new rest shape is its Cholesky
//! factor (an element's shape up to a rotation, which the energy ignores).

use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use super::material::Material;

const SQRT_3: f32 = 1.732_050_8;

/// A tetrahedral element of a control mesh.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tet {
    /// Its four nodes (control points, or inner-layer nodes `len() + i`).
    pub nodes: [u32; 4],
    /// The current (plastic) rest shape: its edge vectors from node 0.
    pub rest: Mat3,
    /// The inverse of `rest`.
    pub rest_inv: Mat3,
    /// Deviatoric compliance `1/(μ̂·m)`, 1/(kg·m²/s²).
    pub compliance_dev: f32,
    /// Hydrostatic compliance `1/(λ̂·m)`.
    pub compliance_vol: f32,
    /// Elastic limit on the Green strain.
    pub yield_strain: f32,
    /// Rise of the elastic limit per unit of plastic strain.
    pub hardening: f32,
    /// Plastic strain at which the element breaks.
    pub break_strain: f32,
    /// Accumulated plastic strain.
    pub plastic_strain: f32,
    /// Whether it has broken (it then exerts nothing).
    pub broken: bool,
    /// The share of its prism it stands for (its weight in the prism's
    /// mean strain; its mass already carries it).
    pub share: f32,
}

/// `x > min`, false for NaN.
fn above(x: f32, min: f32) -> bool {
    x > min
}

/// Edge vectors of four points from the first, as matrix columns.
fn edges(x: [Vec3; 4]) -> Mat3 {
    Mat3::from_cols(x[1] - x[0], x[2] - x[0], x[3] - x[0])
}

/// `∂ det F / ∂F` (the cofactor matrix).
fn det_gradient(f: Mat3) -> Mat3 {
    Mat3::from_cols(
        f.y_axis.cross(f.z_axis),
        f.z_axis.cross(f.x_axis),
        f.x_axis.cross(f.y_axis),
    )
}

/// The upper-triangular `R` with `RᵀR = g` (Cholesky), if `g` is positive
/// definite.
fn cholesky(g: Mat3) -> Option<Mat3> {
    let (g11, g12, g13) = (g.x_axis.x, g.y_axis.x, g.z_axis.x);
    let (g22, g23, g33) = (g.y_axis.y, g.z_axis.y, g.z_axis.z);
    let r11 = g11.sqrt();
    if !above(r11, 1e-6) {
        return None;
    }
    let (r12, r13) = (g12 / r11, g13 / r11);
    let d22 = g22 - r12 * r12;
    if !above(d22, 1e-12) {
        return None;
    }
    let r22 = d22.sqrt();
    let r23 = (g23 - r12 * r13) / r22;
    let d33 = g33 - r13 * r13 - r23 * r23;
    if !above(d33, 1e-12) {
        return None;
    }
    Some(Mat3::from_cols(
        Vec3::new(r11, 0.0, 0.0),
        Vec3::new(r12, r22, 0.0),
        Vec3::new(r13, r23, d33.sqrt()),
    ))
}

impl Tet {
    /// An undamaged element over `nodes` at positions `x` (positive volume),
    /// of mass `mass_kg` and material `m`; `None` if it is degenerate.
    pub fn new(nodes: [u32; 4], x: [Vec3; 4], mass_kg: f32, m: &Material) -> Option<Self> {
        let rest = edges(x);
        if !above(rest.determinant(), 1e-9) || !above(mass_kg, 0.0) {
            return None;
        }
        Some(Self {
            nodes,
            rest,
            rest_inv: rest.inverse(),
            compliance_dev: 1.0 / (m.specific_modulus * mass_kg),
            compliance_vol: 1.0 / (m.specific_modulus * m.lame_ratio * mass_kg),
            yield_strain: m.yield_strain,
            hardening: m.hardening,
            break_strain: m.break_strain,
            plastic_strain: 0.0,
            broken: false,
            share: 1.0,
        })
    }

    /// Squared angular frequency of the element's stiffest mode at rest,
    /// `Σ wᵢ|∇ᵢC|² / α` (rad²/s²), with the nodes' inverse masses `w`.
    pub fn omega_squared(&self, w: [f32; 4]) -> f32 {
        let g = self.rest_inv.transpose();
        let sum = |scale: f32| {
            let (g1, g2, g3) = (g.x_axis * scale, g.y_axis * scale, g.z_axis * scale);
            let g0 = -(g1 + g2 + g3);
            w[0] * g0.length_squared()
                + w[1] * g1.length_squared()
                + w[2] * g2.length_squared()
                + w[3] * g3.length_squared()
        };
        (sum(1.0 / SQRT_3) / self.compliance_dev).max(sum(1.0) / self.compliance_vol)
    }

    /// Projects both constraints once (Gauss-Seidel within the element).
    /// `lambda` holds their XPBD multipliers for this substep; `inv_h2` is
    /// `1/h²`; `pbd` replaces compliance with plain PBD's per-iteration
    /// stiffness factor for `iterations` iterations (the lab's baseline).
    pub fn project(
        &self,
        pos: &mut [Vec3],
        inv_mass: &[f32],
        lambda: &mut [f32; 2],
        inv_h2: f32,
        pbd: Option<u32>,
    ) {
        let idx = self.nodes.map(|i| i as usize);
        let w = idx.map(|i| inv_mass[i]);
        for (k, lambda) in lambda.iter_mut().enumerate() {
            let x = idx.map(|i| pos[i]);
            let f = edges(x) * self.rest_inv;
            let (c, p, compliance) = if k == 0 {
                let norm = (f.x_axis.length_squared()
                    + f.y_axis.length_squared()
                    + f.z_axis.length_squared())
                .sqrt();
                if norm < 1e-9 {
                    continue;
                }
                (norm - SQRT_3, f * (1.0 / norm), self.compliance_dev)
            } else {
                (f.determinant() - 1.0, det_gradient(f), self.compliance_vol)
            };
            let g = p * self.rest_inv.transpose();
            let grads = [
                -(g.x_axis + g.y_axis + g.z_axis),
                g.x_axis,
                g.y_axis,
                g.z_axis,
            ];
            let wsum: f32 = (0..4).map(|i| w[i] * grads[i].length_squared()).sum();
            if !above(wsum, 1e-12) {
                continue;
            }
            let alpha = compliance * inv_h2;
            let dl = match pbd {
                None => (-c - alpha * *lambda) / (wsum + alpha),
                Some(iters) => {
                    let s0 = (wsum / alpha).min(1.0);
                    let s = if iters <= 1 {
                        s0
                    } else {
                        1.0 - libm::powf(1.0 - s0, 1.0 / iters as f32)
                    };
                    -c * s / wsum
                }
            };
            if !dl.is_finite() {
                continue;
            }
            *lambda += dl;
            for i in 0..4 {
                // A node without inverse mass is never written (adding a
                // zero could still turn its -0.0 into +0.0).
                if w[i] != 0.0 {
                    pos[idx[i]] += grads[i] * (w[i] * dl);
                }
            }
        }
    }

    /// Plastic flow and breaking for the nodes' positions `pos`, judged on
    /// this element alone (the world judges it with its prism:
    /// `prism_flow`).
    pub fn flow(&mut self, pos: &[Vec3]) {
        let (ds, norm) = self.strain(pos);
        let limit = self.limit();
        if !above(norm, limit) {
            return;
        }
        self.yield_to(ds, norm, limit);
    }

    /// The current edge vectors at the nodes' positions `pos`, and the
    /// Frobenius norm of the elastic Green strain `(FᵀF − I)/2`.
    pub fn strain(&self, pos: &[Vec3]) -> (Mat3, f32) {
        let ds = self.edges_at(pos);
        let f = ds * self.rest_inv;
        let e = (f.transpose() * f - Mat3::IDENTITY) * 0.5;
        let norm =
            (e.x_axis.length_squared() + e.y_axis.length_squared() + e.z_axis.length_squared())
                .sqrt();
        (ds, norm)
    }

    /// The current edge vectors from node 0 at the nodes' positions `pos`.
    pub fn edges_at(&self, pos: &[Vec3]) -> Mat3 {
        edges(self.nodes.map(|i| pos[i as usize]))
    }

    /// The elastic limit now: the yield strain raised by hardening.
    pub fn limit(&self) -> f32 {
        self.yield_strain + self.hardening * self.plastic_strain
    }

    /// The rest of [`Tet::flow`] once the strain norm `norm` of the current
    /// edge vectors `ds` is known to pass the elastic limit `limit`.
    /// Nothing flows while the element is inverted (`det F <= 0`): the
    /// metric `D_sᵀD_s` of an inverted shape is that of its mirror image, so
    /// flowing towards it made the mirror image the rest shape, and the
    /// hydrostatic constraint then drove the element through itself with
    /// `det F − 1 = −2`: in `random_crashes`, with a Lamé ratio of 0.25, two
    /// 300 km/h scenes of 1,000 left with 5 % and 34 % more energy than they
    /// came in with.
    pub(super) fn yield_to(&mut self, ds: Mat3, norm: f32, limit: f32) {
        if !above((ds * self.rest_inv).determinant(), 0.0) {
            return;
        }
        let phi = 1.0 - limit / norm;
        let g_rest = self.rest.transpose() * self.rest;
        let g_now = ds.transpose() * ds;
        if let Some(r) = cholesky(g_rest + (g_now - g_rest) * phi) {
            self.rest = r;
            self.rest_inv = r.inverse();
            self.plastic_strain += phi * norm;
            if self.plastic_strain > self.break_strain {
                self.broken = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> [Vec3; 4] {
        [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z]
    }

    #[test]
    fn cholesky_recovers_a_metric() {
        let m = Mat3::from_cols(
            Vec3::new(1.0, 0.2, 0.1),
            Vec3::new(0.3, 1.1, -0.2),
            Vec3::new(0.0, 0.4, 0.9),
        );
        let g = m.transpose() * m;
        let r = cholesky(g).unwrap();
        let back = r.transpose() * r;
        for (a, b) in back.to_cols_array().iter().zip(g.to_cols_array()) {
            assert!((a - b).abs() < 1e-5);
        }
        assert!(r.determinant() > 0.0);
    }

    #[test]
    fn rest_is_at_rest() {
        let t = Tet::new([0, 1, 2, 3], unit(), 1.0, &Material::STEEL).unwrap();
        let mut pos = unit().to_vec();
        let mut lambda = [0.0; 2];
        t.project(&mut pos, &[1.0; 4], &mut lambda, 3600.0, None);
        for (p, q) in pos.iter().zip(unit()) {
            assert!(p.distance(q) < 1e-6);
        }
    }

    #[test]
    fn compression_pushes_back_and_flows_past_the_limit() {
        let mut t = Tet::new([0, 1, 2, 3], unit(), 1.0, &Material::STEEL).unwrap();
        let squashed = [Vec3::ZERO, Vec3::X * 0.5, Vec3::Y, Vec3::Z];
        let mut pos = squashed.to_vec();
        let mut lambda = [0.0; 2];
        t.project(&mut pos, &[0.0, 1.0, 0.0, 0.0], &mut lambda, 3600.0, None);
        assert!(pos[1].x > 0.5, "the element pushes back");
        t.flow(&squashed);
        assert!(t.plastic_strain > 0.0);
        // The new rest shape is shorter along x than the original.
        let len = (t.rest * Vec3::X).length();
        assert!(len < 1.0 && len > 0.5, "rest edge {len}");
    }

    #[test]
    fn an_inverted_element_does_not_flow_into_its_mirror_image() {
        let mut t = Tet::new([0, 1, 2, 3], unit(), 1.0, &Material::STEEL).unwrap();
        let before = t.rest;
        // The apex pushed through the base: as strained as a flow needs, but
        // inside out.
        let inverted = [Vec3::ZERO, Vec3::X, Vec3::Y, -Vec3::Z * 0.5];
        t.flow(&inverted);
        assert_eq!(t.rest, before);
        assert_eq!(t.plastic_strain, 0.0);
        // The same strain the right way out flows.
        t.flow(&[Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z * 0.5]);
        assert!(t.plastic_strain > 0.0);
    }

    #[test]
    fn small_strain_is_elastic() {
        let mut t = Tet::new([0, 1, 2, 3], unit(), 1.0, &Material::STEEL).unwrap();
        let before = t.rest;
        t.flow(&[Vec3::ZERO, Vec3::X * 0.99, Vec3::Y, Vec3::Z]);
        assert_eq!(t.rest, before);
        assert_eq!(t.plastic_strain, 0.0);
    }
}
