//! Plastic flow gated by the prism: an element yields only when the prism
//! it splits (one surface triangle over its inner-layer copy) is itself past
//! its elastic limit, on the mean strain of its elements weighted by their
//! rest volumes (the elastic strain is measured on the plastic rest shape,
//! so its volume is the measure; weighting by the elements' fixed masses
//! instead gave one irregular run in 40 of a speed sweep, the Fox at
//! N = 1000 crushing 0.366 m at 56 km/h between 0.400 and 0.430).
//!
//! The three tetrahedra of a prism are an artefact of the split: the one
//! with a single surface corner over the small inner triangle (the layer
//! lies at 30 % of the distance to the core) can be a sliver whose strain per
//! millimetre of its surface corner's travel is several times its
//! siblings'. Judged alone it yielded where the structure around it was
//! far inside its elastic range: on the Cordo WRC at 5 km/h one such
//! element (a fifteenth of its prism's volume) kept 1.1 mm of permanent
//! displacement, over issue 7's 1 mm. Judged with its prism, nothing
//! yields below the prism's own limit unless it is strained past twice its
//! own ([`OVERSTRAIN`]); once a prism is past it, each element flows by its
//! own excess, as before.

use glam::Vec3;

use super::tet::Tet;

/// An element strained past this many times its own limit yields whatever
/// its prism does. Held elastic beyond that, an element stores over four times
/// the elastic energy density of its limit, and the structure's large
/// corrections of it passed energy into the contacts: the Cordo WRC left a
/// 150 km/h wall with 1.64 times its impact energy at the 1/60 s tick
/// (`crumple-lab stability --car`), and is clean with the cap (at 1.5, 2
/// and 3 alike; the crush figures of every car within 1 % of each other).
const OVERSTRAIN: f32 = 2.0;

/// The prisms as start indices into the elements, plus the end, from each
/// element's prism (`ControlMesh::tet_prism`, a prism's elements
/// consecutive).
pub(super) fn prism_starts(prism: &[u32]) -> Vec<u32> {
    let mut starts: Vec<u32> = (0..prism.len())
        .filter(|&i| i == 0 || prism[i - 1] != prism[i])
        .map(|i| i as u32)
        .collect();
    starts.push(prism.len() as u32);
    starts
}

/// Plastic flow of the unbroken elements (strain norms `norms` from
/// `batch::strain_norms` at `pos`) of every prism (`starts` from
/// [`prism_starts`]) whose mean strain passes its mean limit, both weighted
/// by the elements' rest volumes: each of its elements past its own limit
/// flows by its own excess (and an element past [`OVERSTRAIN`] times its
/// limit flows whatever its prism does). Writes only the elements, and
/// appends the index of every element that flowed to `yielded` (no
/// allocation once it has grown to the most that flow in a substep).
pub(super) fn flow_prisms(
    tets: &mut [Tet],
    norms: &[f32],
    starts: &[u32],
    pos: &[Vec3],
    yielded: &mut Vec<u32>,
) {
    for w in starts.windows(2) {
        let range = w[0] as usize..w[1] as usize;
        let (mut strain_sum, mut limit_sum) = (0.0f32, 0.0f32);
        for (t, &e) in tets[range.clone()].iter().zip(&norms[range.clone()]) {
            if !t.broken {
                // Six times the volume of the current (plastic) rest shape,
                // on which the elastic strain is measured.
                let v = t.rest.determinant() * t.share;
                strain_sum += v * e;
                limit_sum += v * t.limit();
            }
        }
        // The same weights on both sides: the means compare as the sums do
        // (and a NaN strain yields nothing, as in `Tet::flow`).
        let prism_yields = strain_sum > limit_sum;
        for (i, (t, &e)) in tets[range.clone()]
            .iter_mut()
            .zip(&norms[range.clone()])
            .enumerate()
        {
            let own = t.limit();
            if !t.broken && e > own && (prism_yields || e > OVERSTRAIN * own) {
                t.yield_to(t.edges_at(pos), e, own);
                yielded.push((range.start + i) as u32);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::batch::strain_norms;
    use super::super::material::Material;
    use super::super::packed::Packed;
    use super::*;

    /// One prism as the control mesh splits it: surface triangle 0, 1, 2
    /// over its inner copy 3, 4, 5, 30 % of the way to `core`.
    fn prism(core: Vec3) -> (Vec<Vec3>, Vec<Tet>, Vec<f32>) {
        let surface = [
            Vec3::ZERO,
            Vec3::new(0.6, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 0.6),
        ];
        let mut pos = surface.to_vec();
        pos.extend(surface.map(|p| core + (p - core) * 0.3));
        let mut tets = Vec::new();
        let mut mass = Vec::new();
        for nodes in [[0, 1, 2, 5], [0, 1, 4, 5], [0, 3, 4, 5]] {
            let x = nodes.map(|i: u32| pos[i as usize]);
            let vol = (x[1] - x[0]).cross(x[2] - x[0]).dot(x[3] - x[0]) / 6.0;
            let nodes = if vol > 0.0 {
                nodes
            } else {
                [nodes[0], nodes[2], nodes[1], nodes[3]]
            };
            let x = nodes.map(|i| pos[i as usize]);
            let m = 1000.0 * vol.abs();
            tets.push(Tet::new(nodes, x, m, &Material::STEEL).unwrap());
            mass.push(m);
        }
        (pos, tets, mass)
    }

    fn flow(tets: &mut [Tet], pos: &[Vec3]) {
        let mut norms = vec![0.0; tets.len()];
        strain_norms(&Packed::new(tets, &vec![1.0; pos.len()]), pos, &mut norms);
        let starts = prism_starts(&vec![0; tets.len()]);
        assert_eq!(starts, [0, 3], "one prism of three elements");
        flow_prisms(tets, &norms, &starts, pos, &mut Vec::new());
    }

    #[test]
    fn a_sliver_past_its_limit_does_not_flow_while_its_prism_holds() {
        // A triangle seen at a grazing angle from the core (as a floor
        // triangle at a car's front corner is): the element with one
        // surface corner is a sliver, under a tenth of the prism.
        let (mut pos, mut tets, mass) = prism(Vec3::new(1.0, -0.1, 0.0));
        // Its surface corner is pushed 12 mm, its neighbours are not.
        pos[0].y += 0.012;
        let sliver = (tets.iter())
            .position(|t| t.nodes.iter().filter(|&&i| i < 3).count() == 1)
            .unwrap();
        assert!(mass[sliver] < 0.1 * mass.iter().sum::<f32>());
        let strains: Vec<f32> = tets.iter().map(|t| t.strain(&pos).1).collect();
        assert!(
            strains[sliver] > Material::STEEL.yield_strain,
            "{strains:?}"
        );
        let mean =
            (strains.iter().zip(&mass)).map(|(e, m)| e * m).sum::<f32>() / mass.iter().sum::<f32>();
        assert!(
            mean < Material::STEEL.yield_strain,
            "the prism holds: {mean}"
        );
        flow(&mut tets, &pos);
        assert!(tets.iter().all(|t| t.plastic_strain == 0.0));
        // Judged alone, it would have kept a dent.
        tets[sliver].flow(&pos);
        assert!(tets[sliver].plastic_strain > 0.0);
    }

    #[test]
    fn a_sliver_past_twice_its_limit_flows_whatever_its_prism_does() {
        let (mut pos, mut tets, mass) = prism(Vec3::new(1.0, -0.1, 0.0));
        pos[0].y += 0.016;
        let strains: Vec<f32> = tets.iter().map(|t| t.strain(&pos).1).collect();
        let sliver = (tets.iter())
            .position(|t| t.nodes.iter().filter(|&&i| i < 3).count() == 1)
            .unwrap();
        let limit = Material::STEEL.yield_strain;
        assert!(strains[sliver] > OVERSTRAIN * limit, "{strains:?}");
        let mean =
            (strains.iter().zip(&mass)).map(|(e, m)| e * m).sum::<f32>() / mass.iter().sum::<f32>();
        assert!(mean < limit, "the prism holds: {mean}");
        flow(&mut tets, &pos);
        for (k, t) in tets.iter().enumerate() {
            assert_eq!(t.plastic_strain > 0.0, k == sliver, "{k}: {strains:?}");
        }
    }

    #[test]
    fn a_crushed_prism_flows_in_every_element() {
        let (mut pos, mut tets, _) = prism(Vec3::new(0.0, -1.0, 0.0));
        for p in &mut pos[..3] {
            p.y -= 0.4;
        }
        flow(&mut tets, &pos);
        for t in &tets {
            assert!(t.plastic_strain > 0.0, "{:?} did not flow", t.nodes);
        }
    }
}
