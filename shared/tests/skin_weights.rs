//! Skin weights: Eq. 1, exact quantisation, top-k, determinism, errors.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

mod skin_support;

use crumple_shared::skin::{SkinError, SkinParams, SkinWeights, WEIGHT_ONE};
use glam::Vec3;
use skin_support::{car_setup, control_grid};

fn weights(cps: &[Vec3], verts: &[Vec3], alpha: f32, k: u16) -> SkinWeights {
    SkinWeights::compute(cps, verts, &SkinParams::new(alpha, k).unwrap()).unwrap()
}

/// Eq. 1 in plain f64 with powf (reference only; the library must not use it).
fn reference(cps: &[Vec3], v: Vec3, alpha: f32) -> Vec<f64> {
    let phi: Vec<f64> = cps
        .iter()
        .map(|c| {
            1.0 / (c.as_dvec3() - v.as_dvec3())
                .length()
                .powf(f64::from(alpha))
        })
        .collect();
    let s: f64 = phi.iter().sum();
    phi.iter().map(|p| p / s).collect()
}

#[test]
fn skin_every_vertex_sums_to_exactly_2_pow_15() {
    let (mesh, cps) = car_setup(12);
    for (alpha, k) in [(4.0, 8), (3.0, 4), (1.0, 1), (2.5, 0), (16.0, 8), (0.5, 60)] {
        let w = weights(&cps, &mesh.positions, alpha, k);
        let per = SkinParams::new(alpha, k)
            .unwrap()
            .influences_per_vertex(cps.len());
        assert_eq!(w.influences_per_vertex(), per);
        assert_eq!(w.influences().len(), per * mesh.positions.len());
        assert_eq!(w.bytes_per_vertex(), 4 * per);
        for v in 0..mesh.positions.len() {
            let inf = w.of_vertex(v);
            let sum: u32 = inf.iter().map(|i| u32::from(i.weight)).sum();
            assert_eq!(sum, WEIGHT_ONE, "alpha {alpha} k {k} vertex {v}");
            assert!(
                inf.windows(2).all(|p| p[0].index < p[1].index),
                "ascending, distinct"
            );
        }
    }
}

#[test]
fn skin_dense_weights_follow_eq1() {
    let (mesh, cps) = car_setup(6);
    for alpha in [1.0f32, 3.0, 4.0, 3.7] {
        let w = weights(&cps, &mesh.positions, alpha, 0);
        for (v, p) in mesh.positions.iter().enumerate() {
            let r = reference(&cps, *p, alpha);
            for inf in w.of_vertex(v) {
                let exact = r[inf.index as usize] * f64::from(WEIGHT_ONE);
                assert!(
                    (f64::from(inf.weight) - exact).abs() <= 1.0 + 1e-9,
                    "alpha {alpha} vertex {v} cp {}: {} vs {exact}",
                    inf.index,
                    inf.weight
                );
            }
        }
    }
}

#[test]
fn skin_nearer_points_weigh_more_and_larger_alpha_concentrates() {
    let cps = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(3.0, 0.0, 0.0),
    ];
    let v = [Vec3::new(0.25, 0.5, 0.0)];
    let mut prev_nearest = 0;
    for alpha in [1.0f32, 2.0, 3.0, 4.0, 6.0, 8.0] {
        let w = weights(&cps, &v, alpha, 0);
        let ws: Vec<u16> = w.of_vertex(0).iter().map(|i| i.weight).collect();
        assert!(ws[0] > ws[1] && ws[1] > ws[2], "alpha {alpha}: {ws:?}");
        assert!(
            ws[0] > prev_nearest,
            "alpha {alpha}: nearest must dominate more"
        );
        prev_nearest = ws[0];
    }
}

#[test]
fn skin_vertex_on_a_control_point_takes_all_weight() {
    let cps = vec![Vec3::ZERO, Vec3::X, Vec3::X, Vec3::Y];
    let verts = [Vec3::X, Vec3::new(0.5, 0.0, 0.0)];
    for k in [0u16, 2, 8] {
        let w = weights(&cps, &verts, 4.0, k);
        let on: Vec<(u16, u16)> = w
            .of_vertex(0)
            .iter()
            .filter(|i| i.weight > 0)
            .map(|i| (i.index, i.weight))
            .collect();
        assert_eq!(
            on,
            vec![(1, WEIGHT_ONE as u16)],
            "lowest coincident index wins, k {k}"
        );
        // Equidistant from 0 and 1 (and 2): ties are broken by index.
        let mid = w.of_vertex(1);
        assert!(mid.iter().all(|i| i.index <= 3));
    }
    // k = 2 at the midpoint of 0 and 1 (2 coincides with 1): points 0 and 1
    // are kept, 2 loses the tie by index.
    let w = weights(&cps, &verts, 4.0, 2);
    let idx: Vec<u16> = w.of_vertex(1).iter().map(|i| i.index).collect();
    assert_eq!(idx, vec![0, 1]);
    let ws: Vec<u16> = w.of_vertex(1).iter().map(|i| i.weight).collect();
    assert_eq!(ws, vec![1 << 14, 1 << 14]);
}

#[test]
fn skin_top_k_keeps_the_nearest_and_renormalises() {
    let (mesh, cps) = car_setup(8);
    let dense = weights(&cps, &mesh.positions, 4.0, 0);
    let sparse = weights(&cps, &mesh.positions, 4.0, 4);
    for v in 0..mesh.positions.len() {
        let p = mesh.positions[v];
        let mut d: Vec<(f64, u16)> = cps
            .iter()
            .enumerate()
            .map(|(i, c)| ((c.as_dvec3() - p.as_dvec3()).length_squared(), i as u16))
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let kept: Vec<u16> = sparse.of_vertex(v).iter().map(|i| i.index).collect();
        let mut want: Vec<u16> = d[..4].iter().map(|x| x.1).collect();
        want.sort_unstable();
        // Only exact distance ties could reorder; the grid has ties, so
        // compare sets of distances instead of indices.
        let kept_d: Vec<f64> = {
            let mut x: Vec<f64> = kept
                .iter()
                .map(|&i| d.iter().find(|e| e.1 == i).unwrap().0)
                .collect();
            x.sort_by(f64::total_cmp);
            x
        };
        let want_d: Vec<f64> = d[..4].iter().map(|x| x.0).collect();
        assert_eq!(kept_d, want_d, "vertex {v}");
        if kept == want {
            // Renormalised: each kept weight is at least its dense weight.
            for inf in sparse.of_vertex(v) {
                let dw = dense.of_vertex(v)[inf.index as usize].weight;
                assert!(inf.weight + 1 >= dw);
            }
        }
    }
}

#[test]
fn skin_k_at_or_above_point_count_equals_dense() {
    let (mesh, cps) = car_setup(6);
    let dense = weights(&cps, &mesh.positions, 4.0, 0);
    for k in [60u16, 61, 1000, u16::MAX] {
        let w = weights(&cps, &mesh.positions, 4.0, k);
        assert_eq!(w.influences_per_vertex(), 60);
        assert_eq!(w, dense, "k {k}");
        assert_eq!(w.digest(), dense.digest());
    }
}

#[test]
fn skin_inverted_index_matches_forward_table() {
    let (mesh, cps) = car_setup(10);
    let w = weights(&cps, &mesh.positions, 4.0, 8);
    let mut count = 0usize;
    for i in 0..cps.len() {
        let (vs, ws) = w.influenced_by(i);
        assert_eq!(vs.len(), ws.len());
        assert!(vs.windows(2).all(|p| p[0] < p[1]), "ascending vertices");
        for (&v, &wt) in vs.iter().zip(ws) {
            assert!(wt > 0);
            let f = w
                .of_vertex(v as usize)
                .iter()
                .find(|x| x.index as usize == i)
                .unwrap();
            assert_eq!(f.weight, wt);
        }
        count += vs.len();
    }
    let nonzero = w.influences().iter().filter(|i| i.weight > 0).count();
    assert_eq!(count, nonzero);
    assert_eq!(w.influenced_by(cps.len()), (&[][..], &[][..]));
    assert!(w.of_vertex(mesh.positions.len()).is_empty());
}

#[test]
fn skin_weights_are_identical_across_computations() {
    let (mesh, cps) = car_setup(14);
    for alpha in [4.0f32, 3.3] {
        let a = weights(&cps, &mesh.positions, alpha, 8);
        let b = weights(&cps, &mesh.positions, alpha, 8);
        assert_eq!(a, b);
        assert_eq!(a.digest(), b.digest());
    }
}

#[test]
fn skin_non_integer_alpha_lies_between_its_neighbours() {
    let cps = control_grid(3, 2, 2, Vec3::splat(-1.0), Vec3::splat(1.0));
    let v = [Vec3::new(-0.6, 0.3, 0.9)];
    let nearest = |alpha: f32| -> u16 {
        weights(&cps, &v, alpha, 0)
            .of_vertex(0)
            .iter()
            .map(|i| i.weight)
            .max()
            .unwrap()
    };
    let (a3, a35, a4) = (nearest(3.0), nearest(3.5), nearest(4.0));
    assert!(a3 < a35 && a35 < a4, "{a3} {a35} {a4}");
}

#[test]
fn skin_bad_inputs_are_typed_errors() {
    let cps = [Vec3::ZERO, Vec3::X];
    let verts = [Vec3::Y];
    for alpha in [
        0.0f32,
        -1.0,
        16.01,
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ] {
        assert!(matches!(
            SkinParams::new(alpha, 8),
            Err(SkinError::InvalidAlpha { .. })
        ));
        let p = SkinParams { alpha, k: 8 };
        assert!(matches!(
            SkinWeights::compute(&cps, &verts, &p),
            Err(SkinError::InvalidAlpha { .. })
        ));
    }
    assert!(SkinParams::new(16.0, 0).is_ok());
    assert!(SkinParams::new(1e-3, 0).is_ok());
    assert_eq!(SkinParams::default(), SkinParams { alpha: 4.0, k: 8 });
    let p = SkinParams::default();
    assert_eq!(
        SkinWeights::compute(&[], &verts, &p),
        Err(SkinError::NoControlPoints)
    );
    let many = vec![Vec3::ZERO; 65_536];
    assert_eq!(
        SkinWeights::compute(&many, &verts, &p),
        Err(SkinError::TooManyControlPoints { count: 65_536 })
    );
    assert_eq!(
        SkinWeights::compute(&[Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)], &verts, &p),
        Err(SkinError::NonFiniteControlPoint { index: 1 })
    );
    assert_eq!(
        SkinWeights::compute(&cps, &[Vec3::ZERO, Vec3::splat(f32::INFINITY)], &p),
        Err(SkinError::NonFiniteVertex { index: 1 })
    );
    // Many control points work (k clamps, u16 indices).
    let ok = vec![Vec3::X; 65_535];
    let w = SkinWeights::compute(&ok, &verts, &p).unwrap();
    assert_eq!(w.influences_per_vertex(), 8);
    // Huge coordinates do not overflow the powers (scaled by the nearest).
    let far = [Vec3::splat(-3e38), Vec3::splat(3e38)];
    let w = SkinWeights::compute(
        &far,
        &[Vec3::splat(1e38)],
        &SkinParams::new(16.0, 0).unwrap(),
    )
    .unwrap();
    let sum: u32 = w.of_vertex(0).iter().map(|i| u32::from(i.weight)).sum();
    assert_eq!(sum, WEIGHT_ONE);
}
