//! Simulation parameters.

use serde::{Deserialize, Serialize};

/// Which position-based method solves the constraints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolverKind {
    /// Extended PBD (Macklin 2016): compliance gives physical stiffness that
    /// does not depend on the iteration count.
    Xpbd,
    /// Plain PBD (Müller 2007): a per-iteration stiffness factor, so the
    /// effective stiffness grows with iterations and substeps.
    Pbd,
}

/// Parameters of the deformation solver and the fixed tick.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimParams {
    /// Tick length in seconds (default 1/60).
    pub dt: f32,
    /// Fewest substeps per tick (default 4). More are taken automatically
    /// for the stability bound (`stability_beta`) and when a car moves fast,
    /// so that no point travels more than `max_substep_travel_m`.
    pub substeps: u32,
    /// Constraint iterations per substep (default 1).
    pub iterations: u32,
    /// XPBD or PBD.
    pub solver: SolverKind,
    /// Largest distance a point may move in one substep before the tick is
    /// split into more substeps (tunnelling guard), metres.
    pub max_substep_travel_m: f32,
    /// Upper bound on substeps per tick.
    pub max_substeps: u32,
    /// Default largest distance a control point may deviate from its rest
    /// position (visual constraint), metres.
    pub max_deviation_m: f32,
    /// Velocity damping of the control points, 1/s (applied as
    /// `exp(-c·h)` per substep, so the same per tick at any substep count).
    pub damping_per_s: f32,
    /// Stability bound: substeps are taken so that `h·ω ≤ stability_beta`
    /// for the stiffest element's angular frequency ω ("Small Steps",
    /// Macklin et al. 2019).
    pub stability_beta: f32,
    /// A car's deformation sleeps once no point (and, while it touches
    /// something or shares an island, not its body either) has moved
    /// further than this speed allows (m/s; 1 cm/s, Box2D's linear sleep
    /// tolerance; at 5 mm/s a car braked against a wall, pivoting at its
    /// corner, kept changing its damage 2.7 s after it had visibly
    /// stopped)...
    pub sleep_speed_m_s: f32,
    /// ...over a window of this many ticks (trembling in place passes,
    /// creeping anywhere does not).
    pub sleep_ticks: u32,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            dt: 1.0 / 60.0,
            substeps: 4,
            iterations: 1,
            solver: SolverKind::Xpbd,
            max_substep_travel_m: 0.05,
            max_substeps: 256,
            max_deviation_m: 1.2,
            damping_per_s: 8.0,
            stability_beta: 1.0,
            sleep_speed_m_s: 0.01,
            sleep_ticks: 30,
        }
    }
}

impl SimParams {
    /// Checks that every field is usable; returns the first problem.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f32| v.is_finite() && v > 0.0;
        if !pos(self.dt) || self.dt > 0.25 {
            return Err(format!("dt {} s is not in (0, 0.25]", self.dt));
        }
        if self.substeps == 0 || self.substeps > self.max_substeps {
            return Err(format!(
                "substeps {} not in 1..={}",
                self.substeps, self.max_substeps
            ));
        }
        if self.iterations == 0 || self.iterations > 64 {
            return Err(format!("iterations {} not in 1..=64", self.iterations));
        }
        if !pos(self.max_substep_travel_m) {
            return Err("max_substep_travel_m must be positive".into());
        }
        if !pos(self.max_deviation_m) || self.max_deviation_m > 3.9 {
            return Err(format!(
                "max_deviation_m {} not in (0, 3.9]",
                self.max_deviation_m
            ));
        }
        if !(self.damping_per_s.is_finite() && self.damping_per_s >= 0.0) {
            return Err("damping_per_s must be finite and non-negative".into());
        }
        if !pos(self.stability_beta) {
            return Err("stability_beta must be positive".into());
        }
        if !(self.sleep_speed_m_s.is_finite() && self.sleep_speed_m_s >= 0.0) {
            return Err("sleep_speed_m_s must be finite and non-negative".into());
        }
        Ok(())
    }
}
