//! Position-based dynamics on a car's control mesh (paper section 5).
//!
//! XPBD with substeps (plain PBD selectable) over distance constraints along
//! hull edges, from each point to the rigid core, and across shared edges
//! (bending). Each constraint is elastic up to its material's yield strain;
//! beyond it the rest length is reset (plastic: a new rest shape), and past an
//! optional break strain it fails. Every point may deviate at most a set
//! distance from its rest position. Everything runs in the car's local frame
//! with the core fixed; the world ([`crate::world`]) adds contacts between the
//! substep phases and couples the result to the car's rigid body.
//!
//! Parameters are data ([`SimParams`], [`Material`]); nothing reads a clock.

mod constraints;
mod deform;
mod material;
mod params;

pub use constraints::{core_anchors, Constraint, ConstraintKind, ANCHORS};
pub use deform::{DeformError, Deformable};
pub use material::{Material, MaterialId, MaterialTable};
pub use params::{SimParams, SolverKind};
