//! The control mesh type and its construction.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::error::ControlError;
use super::tetra::{self, ShellSplit};
use super::{centroid, reduce, topology, MAX_CONTROL_POINTS, MIN_CONTROL_POINTS};

/// How to build a control mesh.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlParams {
    /// Number of control points (level of detail).
    pub points: u32,
    /// The car's total mass in kg, distributed over the control points.
    pub total_mass_kg: f32,
    /// How the shell's prisms are split into tetrahedra.
    #[serde(default)]
    pub split: ShellSplit,
}

impl Default for ControlParams {
    fn default() -> Self {
        Self {
            points: super::DEFAULT_CONTROL_POINTS,
            total_mass_kg: 1270.0,
            split: ShellSplit::default(),
        }
    }
}

/// A car's coarse control mesh at rest, in the car's local frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlMesh {
    /// Control points at rest.
    pub rest: Vec<Vec3>,
    /// The rigid core (the hull's volume centroid).
    pub core: Vec3,
    /// The rigid inner layer: point `i`'s copy moved towards the core
    /// (node `len() + i` of [`ControlMesh::tets`]).
    pub inner: Vec<Vec3>,
    /// Mass of each control point in kg (they sum to the total mass): the
    /// shell's volume around it times the shell's density.
    pub mass: Vec<f32>,
    /// The shell's tetrahedra: node `i < len()` is control point `i`, node
    /// `len() + i` its inner-layer copy; positive volume in this order.
    pub tets: Vec<[u32; 4]>,
    /// Mass of each tetrahedron, kg.
    pub tet_mass: Vec<f32>,
    /// The prism each tetrahedron splits: the index of its surface triangle
    /// in [`ControlMesh::triangles`] (a prism's elements are consecutive).
    pub tet_prism: Vec<u32>,
    /// The share of its prism each tetrahedron stands for (1 for one split;
    /// see [`ShellSplit`]).
    pub tet_share: Vec<f32>,
    /// Surface triangles over the control points (outward winding).
    pub triangles: Vec<[u32; 3]>,
    /// Unique surface edges `(a, b)` with `a < b`, ascending.
    pub edges: Vec<[u32; 2]>,
    /// Surface area of the triangulated control hull in m².
    pub area: f32,
    /// How the prisms are split into the tetrahedra.
    pub split: ShellSplit,
}

impl ControlMesh {
    /// Builds the control mesh of a set of points (a render mesh's vertices).
    pub fn build(points: &[Vec3], params: &ControlParams) -> Result<Self, ControlError> {
        if !(MIN_CONTROL_POINTS..=MAX_CONTROL_POINTS).contains(&params.points) {
            return Err(ControlError::PointCount {
                requested: params.points,
                min: MIN_CONTROL_POINTS,
                max: MAX_CONTROL_POINTS,
            });
        }
        if !(params.total_mass_kg.is_finite() && params.total_mass_kg > 0.0) {
            return Err(ControlError::Mass(params.total_mass_kg));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(ControlError::Hull(format!("point {i} is not finite")));
        }
        let (hull_pts, hull_tris) = parry3d::transformation::try_convex_hull(points)
            .map_err(|e| ControlError::Hull(format!("{e:?}")))?;
        let core = centroid::hull_centroid(&hull_pts, &hull_tris)
            .ok_or_else(|| ControlError::Hull("zero volume".into()))?;
        let rest = reduce::select_points(&hull_pts, &hull_tris, core, params.points as usize);
        Self::shell(rest, core, params.total_mass_kg, params.split)
    }

    /// The same control points numbered in another order: point `k` of the
    /// result is point `order[k]` of this mesh, with the same core and total
    /// mass. The shell is rebuilt from the renumbered points, and its prisms
    /// are split into tetrahedra by the numbering (see `tetra`), so a run on
    /// both shows how much the model depends on that arbitrary choice.
    pub fn relabeled(&self, order: &[u32]) -> Result<Self, ControlError> {
        let n = self.rest.len();
        let mut seen = vec![false; n];
        let is_permutation = order.len() == n
            && order.iter().all(|&i| {
                let fresh = seen.get(i as usize).is_some_and(|s| !s);
                if fresh {
                    seen[i as usize] = true;
                }
                fresh
            });
        if !is_permutation {
            return Err(ControlError::Order { points: n });
        }
        let rest = order.iter().map(|&i| self.rest[i as usize]).collect();
        Self::shell(rest, self.core, self.mass.iter().sum(), self.split)
    }

    /// The same control points with the prisms split as `split` says (the
    /// same core and total mass).
    pub fn resplit(&self, split: ShellSplit) -> Result<Self, ControlError> {
        Self::shell(self.rest.clone(), self.core, self.mass.iter().sum(), split)
    }

    /// The mesh over chosen control points: triangles, the inner layer, the
    /// tetrahedra and the masses.
    fn shell(
        rest: Vec<Vec3>,
        core: Vec3,
        total_mass_kg: f32,
        split: ShellSplit,
    ) -> Result<Self, ControlError> {
        let triangles = topology::triangulate(&rest, core)?;
        let edges = topology::edges(&triangles, &rest);
        let inner = tetra::inner_layer(&rest, core);
        let nodes: Vec<Vec3> = rest.iter().chain(&inner).copied().collect();
        let (tets, tet_prism, tet_share) =
            tetra::tetrahedra(&triangles, rest.len() as u32, &nodes, split);
        let (mass, tet_mass) = tetra::masses(
            &tets,
            &tet_prism,
            &tet_share,
            &triangles,
            &nodes,
            total_mass_kg,
        );
        let area = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| rest[i as usize]);
                0.5 * (b - a).cross(c - a).length()
            })
            .sum();
        Ok(Self {
            rest,
            core,
            inner,
            mass,
            tets,
            tet_mass,
            tet_prism,
            tet_share,
            triangles,
            edges,
            area,
            split,
        })
    }

    /// Number of control points.
    pub fn len(&self) -> usize {
        self.rest.len()
    }

    /// Every node of the tetrahedra: the control points, then the inner layer.
    pub fn nodes(&self) -> Vec<Vec3> {
        self.rest.iter().chain(&self.inner).copied().collect()
    }

    /// Whether there are no control points (never true for a built mesh).
    pub fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }
}
