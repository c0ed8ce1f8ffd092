//! Position-based dynamics on a car's control mesh (paper section 5).
//!
//! XPBD with substeps (plain PBD selectable) over the tetrahedra of the
//! control mesh's shell: a stable Neo-Hookean energy per element with
//! compliance from the material's specific modulus and the element's mass
//! (a reduced finite-element model: refining the control mesh converges, no
//! constant depends on the level of detail). Each element is elastic up to
//! its material's yield strain; beyond it, once the prism it splits is past
//! its limit too (`prism_flow`), the rest shape flows (plastic, with
//! hardening), and past an optional break strain it fails. Every point may
//! deviate at most a set distance from its rest position. Everything runs in the car's local frame
//! with the core fixed; the world ([`crate::world`]) adds contacts between the
//! substep phases and couples the result to the car's rigid body.
//!
//! Parameters are data ([`SimParams`], [`Material`]); nothing reads a clock.

mod batch;
mod deform;
mod material;
mod packed;
mod params;
mod prism_flow;
mod tet;

pub use deform::{DeformError, Deformable};
pub use material::{Material, MaterialId, MaterialTable};
pub use params::{SimParams, SolverKind};
pub use tet::Tet;
