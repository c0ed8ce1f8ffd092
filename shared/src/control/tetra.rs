//! The volume elements of a control mesh: every surface triangle and its
//! copy on the rigid inner layer bound a prism (a frustum: the inner
//! triangle is the surface one scaled towards the core). Surface point `i`
//! has index `i`, its inner copy `n + i`.
//!
//! A prism splits into three tetrahedra in six ways (one per order of its
//! corners), and each split is stiffer along the diagonals it cuts.
//! [`ShellSplit::ByNumbering`] (the default) takes the split of the points'
//! numbering: each quad side is cut from its lower-index surface corner to
//! its higher-index inner corner, so neighbouring prisms share their cuts
//! and the tetrahedra fill the shell once. The damage then depends on that
//! arbitrary numbering: the same 60 points numbered in four other orders
//! crush 7-24 % apart at 56 km/h (`crumple-lab crush`, every car).
//! [`ShellSplit::Averaged`] is every split at once: the prism's twelve
//! distinct tetrahedra, each weighted by the share of the splits it is in
//! (a share scales its mass, hence its stiffness, and its weight in the
//! prism's strain), so nothing depends on the numbering, for four times the
//! elements. Each tetrahedron is ordered to have a positive volume.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// How each prism of the shell is split into tetrahedra.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ShellSplit {
    /// The one split the points' numbering gives (three elements a prism).
    #[default]
    ByNumbering,
    /// All six splits, averaged (twelve weighted elements a prism).
    Averaged,
}

/// Where the rigid inner layer lies, as a fraction of each surface point's
/// distance from the core. The shell between it and the surface is the
/// deformable structure (deepest at the car's ends, thinnest at its sides
/// and roof, as crumple zones and the passenger cell are).
pub const INNER_LAYER_SCALE: f32 = 0.3;

/// The inner layer: each surface point moved towards the core.
pub(super) fn inner_layer(rest: &[Vec3], core: Vec3) -> Vec<Vec3> {
    rest.iter()
        .map(|p| core + (*p - core) * INNER_LAYER_SCALE)
        .collect()
}

/// Signed volume of the tetrahedron (a, b, c, d), in f64.
pub(super) fn signed_volume(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> f64 {
    let (u, v, w) = ((b - a).as_dvec3(), (c - a).as_dvec3(), (d - a).as_dvec3());
    u.dot(v.cross(w)) / 6.0
}

/// The shell's tetrahedra over `triangles` of `n` surface points, with the
/// positions of all `2n` nodes (surface, then inner) in `nodes`, split as
/// `split` says: the elements, the prism (triangle index) each belongs to,
/// and the share of the prism it stands for. Averaged, the six elements
/// with three corners on one layer are each in two of the six splits
/// (share 1/3), the six with two on each in one (1/6); the shares of a
/// prism's elements sum to three, the elements of one split.
pub(super) fn tetrahedra(
    triangles: &[[u32; 3]],
    n: u32,
    nodes: &[Vec3],
    split: ShellSplit,
) -> (Vec<[u32; 4]>, Vec<u32>, Vec<f32>) {
    let len = triangles.len()
        * match split {
            ShellSplit::ByNumbering => 3,
            ShellSplit::Averaged => 12,
        };
    let (mut out, mut prism, mut share) = (
        Vec::with_capacity(len),
        Vec::with_capacity(len),
        Vec::with_capacity(len),
    );
    for (k, t) in triangles.iter().enumerate() {
        let (numbered, all);
        let elements: &[([u32; 4], f32)] = match split {
            ShellSplit::ByNumbering => {
                numbered = numbered_split(*t, n);
                &numbered
            }
            ShellSplit::Averaged => {
                all = all_splits(*t, n);
                &all
            }
        };
        for &(tet, w) in elements {
            let [p, q, r, s] = tet.map(|i| nodes[i as usize]);
            let v = signed_volume(p, q, r, s);
            if v.abs() < 1e-12 {
                continue;
            }
            out.push(if v > 0.0 {
                tet
            } else {
                [tet[0], tet[2], tet[1], tet[3]]
            });
            prism.push(k as u32);
            share.push(w);
        }
    }
    (out, prism, share)
}

/// The split of the corners' numbering, each element the whole prism's.
fn numbered_split(t: [u32; 3], n: u32) -> [([u32; 4], f32); 3] {
    let mut s = t;
    s.sort_unstable();
    let [a, b, c] = s;
    let (a2, b2, c2) = (a + n, b + n, c + n);
    [
        ([a, b, c, c2], 1.0),
        ([a, b, b2, c2], 1.0),
        ([a, a2, b2, c2], 1.0),
    ]
}

/// The twelve distinct elements of the six splits, with their shares.
fn all_splits(t: [u32; 3], n: u32) -> [([u32; 4], f32); 12] {
    let [a, b, c] = t;
    let (a2, b2, c2) = (a + n, b + n, c + n);
    let (third, sixth) = (1.0 / 3.0, 1.0 / 6.0);
    [
        // The surface triangle over one inner corner, and the inner
        // triangle under one surface corner.
        ([a, b, c, a2], third),
        ([a, b, c, b2], third),
        ([a, b, c, c2], third),
        ([a2, b2, c2, a], third),
        ([a2, b2, c2, b], third),
        ([a2, b2, c2, c], third),
        // One surface edge over an inner edge sharing one corner with it
        // (the middle element of the split of one order of the corners).
        ([a, b, b2, c2], sixth),
        ([a, b, a2, c2], sixth),
        ([b, c, c2, a2], sixth),
        ([b, c, b2, a2], sixth),
        ([c, a, a2, b2], sixth),
        ([c, a, c2, b2], sixth),
    ]
}

/// Mass of every surface point: the shell's density (`total_kg` over its
/// volume) times each tetrahedron's volume and `share`, shared equally by
/// the three surface corners of its prism (the inner layer is rigid and
/// carries none). Sharing it by the prism, not by the tetrahedron's own surface
/// corners, keeps the masses independent of how the prism is split (the
/// split gives one corner a tetrahedron with no other surface node): at
/// N = 1000 the heaviest point is 12-16× the lightest on every car, not
/// 16-24×, and the stiffest element, a heavy one on a light point, is
/// 9-14 % slower (fewer substeps). Returns the point masses and each
/// tetrahedron's mass.
pub(super) fn masses(
    tets: &[[u32; 4]],
    prism: &[u32],
    share: &[f32],
    triangles: &[[u32; 3]],
    nodes: &[Vec3],
    total_kg: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = nodes.len() / 2;
    let vols: Vec<f64> = tets
        .iter()
        .zip(share)
        .map(|(t, &w)| {
            let [a, b, c, d] = t.map(|i| nodes[i as usize]);
            signed_volume(a, b, c, d).abs() * f64::from(w)
        })
        .collect();
    let total_vol: f64 = vols.iter().sum();
    let rho = f64::from(total_kg) / total_vol.max(1e-12);
    let mut point = vec![0.0f64; n];
    for (&k, v) in prism.iter().zip(&vols) {
        for &i in &triangles[k as usize] {
            point[i as usize] += rho * v / 3.0;
        }
    }
    // A point that no element reaches still needs a finite mass.
    let floor = f64::from(total_kg) / n as f64 * 0.02;
    let sum: f64 = point.iter().map(|m| m.max(floor)).sum();
    let scale = f64::from(total_kg) / sum;
    (
        point
            .iter()
            .map(|m| (m.max(floor) * scale) as f32)
            .collect(),
        vols.iter().map(|v| (rho * v * scale) as f32).collect(),
    )
}
