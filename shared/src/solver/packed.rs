//! The elements packed four to a quad, in an order that projects a quad's
//! four lanes at once with the same result as index order, and with the
//! constants the batched kernels (`batch`) read laid out lane by lane, so a
//! quad's step loads them instead of gathering them from four elements.
//!
//! Gauss-Seidel over the elements is sequential: each element reads the
//! positions the earlier ones wrote. But two elements that share no node
//! commute exactly (neither reads what the other writes), so any order that
//! keeps, for every node, the original order of the elements touching it
//! gives the same result. Only nodes that move count: the inner layer has no
//! inverse mass and is never written (`Tet::project` skips it), so elements
//! that share only inner nodes commute too. The quads are such an order: an
//! element goes into a quad only once every earlier element it shares a
//! moving node with is in an earlier quad, so the four lanes of a quad write
//! disjoint nodes. Which of the ready elements go first is free; taking
//! those with the longest chain of dependants after them (list scheduling)
//! comes close to the fewest quads possible, the length of the longest
//! chain: for the default car's 348 elements at N = 60 it needs 93, the
//! longest chain's length (103 with the inner nodes counted; filling quads
//! level by level took 122). The spare lanes of a part-filled quad repeat its first
//! element and write nothing.
//!
//! What changes while a car deforms is kept in step with the elements: an
//! element that yields gets its new rest shape through
//! [`Packed::refresh`], and one that breaks is masked out of its lane. The
//! node indices, compliances and inverse masses never change.

use wide::f32x4;

use super::tet::Tet;

/// Up to four mutually independent elements, lane by lane.
#[derive(Clone, Copy, Debug)]
pub(super) struct Quad {
    /// Node index of each corner, per lane: `nodes[corner][lane]`.
    pub nodes: [[u32; 4]; 4],
    /// Element index per lane.
    pub tets: [u32; 4],
    /// Lanes that hold an element of their own (the others repeat lane 0).
    pub used: u32,
    /// All bits set in the lanes whose element is unbroken.
    pub live: f32x4,
    /// The inverse rest shape, column `c`, component `j` at `3·c + j`.
    pub rest_inv: [f32x4; 9],
    /// Deviatoric, then hydrostatic compliance.
    pub compliance: [f32x4; 2],
    /// Inverse mass of each corner's node.
    pub inv_mass: [f32x4; 4],
}

/// Equal when every field has the same bits (the live mask's set lanes are
/// NaNs, which `==` on floats would call unequal).
impl PartialEq for Quad {
    fn eq(&self, o: &Self) -> bool {
        let bits = |q: &Self| {
            let lanes = std::iter::once(&q.live)
                .chain(&q.rest_inv)
                .chain(&q.compliance)
                .chain(&q.inv_mass);
            lanes
                .flat_map(|v| v.to_array().map(f32::to_bits))
                .collect::<Vec<u32>>()
        };
        self.nodes == o.nodes && self.tets == o.tets && self.used == o.used && bits(self) == bits(o)
    }
}

/// Every element in quads, in projection order (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Packed {
    quads: Vec<Quad>,
    /// Where each element sits: `quad · 4 + lane`.
    slot: Vec<u32>,
}

/// Lanes of `f32x4` from a function of the lane.
#[inline(always)]
pub(super) fn lanes(f: impl Fn(usize) -> f32) -> f32x4 {
    f32x4::new([f(0), f(1), f(2), f(3)])
}

/// All bits set for `true`, none for `false` (the mask `select` takes).
fn mask(b: bool) -> f32 {
    f32::from_bits(if b { u32::MAX } else { 0 })
}

/// The elements in quads of mutually independent elements such that every
/// element comes after the earlier elements it shares a node with (see the
/// module docs): list scheduling on four lanes, the ready elements with the
/// longest chain of dependants after them first (ties: lower index).
fn schedule(tets: &[Tet], inv_mass: &[f32]) -> Vec<Vec<u32>> {
    // Each element's dependants: the next element touching each of its
    // nodes that move (a node without inverse mass is never written).
    let mut last: Vec<Option<u32>> = vec![None; inv_mass.len()];
    let mut next: Vec<Vec<u32>> = vec![Vec::new(); tets.len()];
    let mut waiting = vec![0u32; tets.len()];
    for (j, t) in tets.iter().enumerate() {
        let moving = t.nodes.iter().filter(|&&n| inv_mass[n as usize] != 0.0);
        let mut preds: Vec<u32> = moving.filter_map(|&n| last[n as usize]).collect();
        preds.sort_unstable();
        preds.dedup();
        for &i in &preds {
            next[i as usize].push(j as u32);
        }
        waiting[j] = preds.len() as u32;
        for &n in &t.nodes {
            last[n as usize] = Some(j as u32);
        }
    }
    let mut height = vec![0u32; tets.len()];
    for i in (0..tets.len()).rev() {
        height[i] = 1 + next[i]
            .iter()
            .map(|&j| height[j as usize])
            .max()
            .unwrap_or(0);
    }
    let key = |t: u32| (height[t as usize], std::cmp::Reverse(t));
    let mut ready: std::collections::BinaryHeap<_> = (0..tets.len() as u32)
        .filter(|&t| waiting[t as usize] == 0)
        .map(key)
        .collect();
    let mut quads = Vec::with_capacity(tets.len() / 4 + 1);
    while !ready.is_empty() {
        let mut quad = Vec::with_capacity(4);
        while quad.len() < 4 {
            match ready.pop() {
                Some((_, std::cmp::Reverse(t))) => quad.push(t),
                None => break,
            }
        }
        for &i in &quad {
            for &j in &next[i as usize] {
                waiting[j as usize] -= 1;
                if waiting[j as usize] == 0 {
                    ready.push(key(j));
                }
            }
        }
        quads.push(quad);
    }
    quads
}

impl Packed {
    /// Packs `tets` over `inv_mass.len()` nodes.
    pub(super) fn new(tets: &[Tet], inv_mass: &[f32]) -> Self {
        let mut quads = Vec::with_capacity(tets.len() / 4 + 1);
        let mut slot = vec![0u32; tets.len()];
        for four in schedule(tets, inv_mass) {
            let lane = |l: usize| four.get(l).copied().unwrap_or(four[0]);
            let ids = [lane(0), lane(1), lane(2), lane(3)];
            for (l, &t) in four.iter().enumerate() {
                slot[t as usize] = (quads.len() * 4 + l) as u32;
            }
            let el = |l: usize| &tets[ids[l] as usize];
            let mut q = Quad {
                nodes: [0, 1, 2, 3].map(|c| ids.map(|t| tets[t as usize].nodes[c])),
                tets: ids,
                used: four.len() as u32,
                live: f32x4::splat(0.0),
                rest_inv: [f32x4::splat(0.0); 9],
                compliance: [
                    lanes(|l| el(l).compliance_dev),
                    lanes(|l| el(l).compliance_vol),
                ],
                inv_mass: [0, 1, 2, 3].map(|c| lanes(|l| inv_mass[el(l).nodes[c] as usize])),
            };
            for l in 0..4 {
                q.load_lane(l, el(l));
            }
            quads.push(q);
        }
        Self { quads, slot }
    }

    /// The quads in projection order.
    pub(super) fn quads(&self) -> &[Quad] {
        &self.quads
    }

    /// Takes element `t`'s current rest shape and broken flag from `tets`
    /// (after it yielded or broke).
    pub(super) fn refresh(&mut self, tets: &[Tet], t: usize) {
        let s = self.slot[t] as usize;
        let q = &mut self.quads[s / 4];
        q.load_lane(s % 4, &tets[t]);
        if s % 4 == 0 {
            // The spare lanes repeat lane 0.
            for l in q.used as usize..4 {
                q.load_lane(l, &tets[t]);
            }
        }
    }
}

impl Quad {
    /// Puts element `tet`'s rest shape and live flag into lane `l`.
    fn load_lane(&mut self, l: usize, tet: &Tet) {
        let m = tet.rest_inv.to_cols_array();
        for (v, &x) in self.rest_inv.iter_mut().zip(&m) {
            v.as_mut_array()[l] = x;
        }
        self.live.as_mut_array()[l] = mask(!tet.broken);
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::super::material::Material;
    use super::*;

    /// A strip of elements along x, each sharing a face with the next, and
    /// one apart from them all.
    fn strip() -> (Vec<Tet>, Vec<f32>) {
        // A helix: no four points in a plane.
        let p = |i: u32| {
            let a = i as f32 * 1.3;
            Vec3::new(i as f32 * 0.5, a.cos(), a.sin())
        };
        let mut tets = Vec::new();
        for n in [[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5], [10, 11, 12, 13]] {
            let x = n.map(p);
            let t = Tet::new(n, x, 1.0, &Material::STEEL).or_else(|| {
                let flipped = [x[0], x[2], x[1], x[3]];
                Tet::new([n[0], n[2], n[1], n[3]], flipped, 1.0, &Material::STEEL)
            });
            tets.push(t.unwrap());
        }
        (tets, vec![1.0; 14])
    }

    #[test]
    fn elements_that_share_a_node_go_to_later_quads_in_index_order() {
        let (tets, inv_mass) = strip();
        let p = Packed::new(&tets, &inv_mass);
        let per_quad: Vec<&[u32]> = p
            .quads()
            .iter()
            .map(|q| &q.tets[..q.used as usize])
            .collect();
        // Element 3 shares nothing: it rides with element 0.
        assert_eq!(per_quad, [&[0, 3][..], &[1], &[2]]);
        for (t, &s) in p.slot.iter().enumerate() {
            assert_eq!(p.quads[s as usize / 4].tets[s as usize % 4], t as u32);
        }
    }

    #[test]
    fn a_refresh_takes_the_new_rest_shape_and_the_broken_flag() {
        let (mut tets, inv_mass) = strip();
        let mut p = Packed::new(&tets, &inv_mass);
        tets[3].rest_inv *= 2.0;
        tets[3].broken = true;
        p.refresh(&tets, 3);
        let q = &p.quads()[0];
        assert_eq!(q.rest_inv[0].to_array()[1], tets[3].rest_inv.col(0).x);
        assert_eq!(q.live.to_array()[1].to_bits(), 0);
        assert_eq!(q.live.to_array()[0].to_bits(), u32::MAX);
    }
}
