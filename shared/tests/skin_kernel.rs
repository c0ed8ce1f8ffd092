//! The skinning kernel: translation, locality, incremental == full, dense vs
//! sparse, determinism, errors.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

mod skin_support;

use crumple_shared::mesh::normals::{vertex_normal, vertex_normals, VertexTriangles};
use crumple_shared::mesh::RenderMesh;
use crumple_shared::quant::{QDisp, DISP_LIMIT_Q};
use crumple_shared::skin::{SkinError, SkinParams, SkinWeights, Skinner, UpdateStats};
use glam::Vec3;
use skin_support::{bits, car_setup, Lcg};

fn skinner(mesh: &RenderMesh, cps: &[Vec3], alpha: f32, k: u16) -> Skinner {
    let w =
        SkinWeights::compute(cps, &mesh.positions, &SkinParams::new(alpha, k).unwrap()).unwrap();
    Skinner::new(mesh, w).unwrap()
}

#[test]
fn skin_zero_displacement_is_the_rest_mesh() {
    let (mesh, cps) = car_setup(10);
    let s = skinner(&mesh, &cps, 4.0, 8);
    assert_eq!(s.positions(), &mesh.positions[..]);
    assert_eq!(bits(s.normals()), bits(&mesh.normals));
    assert_eq!(s.displacements(), &vec![QDisp::ZERO; cps.len()][..]);
}

#[test]
fn skin_common_translation_moves_every_vertex_by_exactly_that() {
    let (mesh, cps) = car_setup(10);
    for k in [0u16, 1, 8] {
        let mut s = skinner(&mesh, &cps, 4.0, k);
        for d in [
            QDisp([1, -2, 3]),
            QDisp([820, -4096, 3_345]),
            QDisp([-DISP_LIMIT_Q, DISP_LIMIT_Q, 7]),
        ] {
            s.rebuild_full(&vec![d; cps.len()]).unwrap();
            let m = d.to_metres();
            for (p, r) in s.positions().iter().zip(&mesh.positions) {
                let want = Vec3::new(r.x + m.x, r.y + m.y, r.z + m.z);
                assert_eq!(bits(&[*p]), bits(&[want]), "k {k} d {d:?}");
            }
            // A translation does not change the normals' directions.
            for (n, r) in s.normals().iter().zip(&mesh.normals) {
                assert!((*n - *r).length() < 1e-5);
            }
        }
    }
}

#[test]
fn skin_one_displaced_point_moves_near_vertices_more_than_far_ones() {
    let (mesh, cps) = car_setup(16);
    let mut s = skinner(&mesh, &cps, 4.0, 8);
    // Control point 0 is the corner (-2.2, -0.8, -1.0).
    let mut disp = vec![QDisp::ZERO; cps.len()];
    disp[0] = QDisp([0, 0, 512]); // 0.5 m
    s.rebuild_full(&disp).unwrap();
    let moved: Vec<(f32, f32)> = s
        .positions()
        .iter()
        .zip(&mesh.positions)
        .map(|(p, r)| ((*r - cps[0]).length(), (*p - *r).length()))
        .collect();
    let near: Vec<f32> = moved.iter().filter(|m| m.0 < 0.5).map(|m| m.1).collect();
    let far: Vec<f32> = moved.iter().filter(|m| m.0 > 2.0).map(|m| m.1).collect();
    assert!(!near.is_empty() && !far.is_empty());
    let near_min = near.iter().copied().fold(f32::INFINITY, f32::min);
    let far_max = far.iter().copied().fold(0.0, f32::max);
    assert!(near_min > 0.05, "near vertices move: {near_min}");
    assert!(far_max < near_min, "far {far_max} < near {near_min}");
    // Movement is along the displacement only.
    for (p, r) in s.positions().iter().zip(&mesh.positions) {
        assert_eq!((p.x, p.y), (r.x, r.y));
        assert!(p.z >= r.z && p.z - r.z <= 0.5);
    }
    // The nearest vertex to the corner follows it almost fully.
    let (j, _) = moved
        .iter()
        .enumerate()
        .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
        .unwrap();
    assert!(moved[j].1 > 0.45);
}

#[test]
fn skin_incremental_updates_equal_full_rebuilds_and_touch_only_influenced_vertices() {
    let (mesh, cps) = car_setup(14);
    for (alpha, k) in [(4.0f32, 8u16), (3.5, 3), (2.0, 0)] {
        let w = SkinWeights::compute(&cps, &mesh.positions, &SkinParams::new(alpha, k).unwrap())
            .unwrap();
        let mut inc = Skinner::new(&mesh, w.clone()).unwrap();
        let mut full = Skinner::new(&mesh, w.clone()).unwrap();
        let mut rng = Lcg::new(u64::from(k) * 31 + 7);
        let mut disp = vec![QDisp::ZERO; cps.len()];
        for step in 0..40 {
            let changes = 1 + rng.range(0, 4) as usize;
            for _ in 0..changes {
                let i = rng.range(0, cps.len() as i32 - 1) as usize;
                // Occasionally extreme values, to exercise the wrapping deltas.
                disp[i] = if rng.range(0, 9) == 0 {
                    QDisp([
                        DISP_LIMIT_Q,
                        -DISP_LIMIT_Q,
                        if step % 2 == 0 {
                            DISP_LIMIT_Q
                        } else {
                            -DISP_LIMIT_Q
                        },
                    ])
                } else {
                    rng.disp(400)
                };
            }
            let before: Vec<QDisp> = inc.displacements().to_vec();
            let prev_pos: Vec<Vec3> = inc.positions().to_vec();
            let stats = inc.update(&disp).unwrap();
            full.rebuild_full(&disp).unwrap();
            assert_eq!(
                inc.digest(),
                full.digest(),
                "alpha {alpha} k {k} step {step}"
            );
            assert_eq!(bits(inc.positions()), bits(full.positions()));
            assert_eq!(bits(inc.normals()), bits(full.normals()));

            // Count check: exactly the vertices with non-zero weight on a
            // changed point were recomputed.
            let really_changed: Vec<usize> =
                (0..cps.len()).filter(|&i| before[i] != disp[i]).collect();
            assert_eq!(stats.changed_points as usize, really_changed.len());
            let mut influenced = vec![false; mesh.positions.len()];
            for &i in &really_changed {
                for &v in w.influenced_by(i).0 {
                    influenced[v as usize] = true;
                }
            }
            let expected = influenced.iter().filter(|&&b| b).count();
            assert_eq!(stats.vertices_moved as usize, expected);
            assert!(expected < mesh.positions.len() || k == 0);
            // Vertices outside the influenced set did not move.
            for (v, &inf) in influenced.iter().enumerate() {
                if !inf {
                    assert_eq!(bits(&[inc.positions()[v]]), bits(&[prev_pos[v]]));
                }
            }
            assert!(stats.normals_recomputed as usize >= expected);
        }
        // No change: nothing is touched.
        assert_eq!(inc.update(&disp).unwrap(), UpdateStats::default());
    }
}

#[test]
fn skin_normals_match_a_from_scratch_computation() {
    let (mesh, cps) = car_setup(12);
    let mut s = skinner(&mesh, &cps, 4.0, 8);
    let mut rng = Lcg::new(99);
    let disp: Vec<QDisp> = (0..cps.len()).map(|_| rng.disp(250)).collect();
    s.update(&disp).unwrap();
    // Three ways to the same bits: the incremental update (per-vertex
    // gather of stored face normals), the one-pass sum over the triangles
    // (`vertex_normals`, the one-thread full rebuild), and each vertex from
    // its incident triangles' positions alone.
    let inc = VertexTriangles::new(mesh.positions.len(), &mesh.triangles);
    let want = vertex_normals(s.positions(), &mesh.triangles);
    assert_eq!(bits(s.normals()), bits(&want));
    let one_by_one: Vec<Vec3> = (0..mesh.positions.len())
        .map(|v| vertex_normal(s.positions(), &mesh.triangles, &inc, v))
        .collect();
    assert_eq!(bits(&one_by_one), bits(&want));
    // The full rebuild on one thread (one pass) and on several (gather per
    // vertex range) agree with the update.
    let incremental = s.digest();
    s.rebuild_full(&disp).unwrap();
    assert_eq!(s.digest(), incremental);
    for threads in [2, 3] {
        s.rebuild_full_threaded(&disp, threads).unwrap();
        assert_eq!(s.digest(), incremental, "{threads} threads");
    }
}

#[test]
fn skin_dense_equals_sparse_with_k_at_point_count_and_is_close_to_k8() {
    let (mesh, cps) = car_setup(12);
    let mut dense = skinner(&mesh, &cps, 4.0, 0);
    let mut all = skinner(&mesh, &cps, 4.0, cps.len() as u16);
    let mut k8 = skinner(&mesh, &cps, 4.0, 8);
    let mut rng = Lcg::new(5);
    let disp: Vec<QDisp> = (0..cps.len()).map(|_| rng.disp(100)).collect();
    for s in [&mut dense, &mut all, &mut k8] {
        s.rebuild_full(&disp).unwrap();
    }
    assert_eq!(dense.digest(), all.digest());
    assert_ne!(dense.digest(), k8.digest());
    // Truncating to 8 influences changes the result by little compared with
    // the displacements (≤ 100 quanta ≈ 0.1 m).
    let max_dev = dense
        .positions()
        .iter()
        .zip(k8.positions())
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(max_dev < 0.05, "dense vs k=8 deviation {max_dev}");
}

#[test]
fn skin_digests_are_identical_across_independent_computations() {
    let (mesh, cps) = car_setup(12);
    let mut rng = Lcg::new(1234);
    let disp: Vec<QDisp> = (0..cps.len()).map(|_| rng.disp(600)).collect();
    let run = || {
        let mut s = skinner(&mesh, &cps, 3.25, 8);
        s.rebuild_full(&disp).unwrap();
        s.digest()
    };
    assert_eq!(run(), run());
    let mut p = Skinner::positions_only(
        &mesh,
        SkinWeights::compute(&cps, &mesh.positions, &SkinParams::new(3.25, 8).unwrap()).unwrap(),
    )
    .unwrap();
    assert!(p.normals().is_empty());
    p.rebuild_full(&disp).unwrap();
    let mut q = skinner(&mesh, &cps, 3.25, 8);
    q.rebuild_full(&disp).unwrap();
    assert_eq!(bits(p.positions()), bits(q.positions()));
    assert_ne!(
        p.digest(),
        q.digest(),
        "positions-only digest omits normals"
    );
    assert_eq!(
        p.update(&vec![QDisp::ZERO; cps.len()])
            .unwrap()
            .normals_recomputed,
        0
    );
}

#[test]
fn skin_bad_displacements_are_rejected_without_changes() {
    let (mesh, cps) = car_setup(6);
    let mut s = skinner(&mesh, &cps, 4.0, 8);
    let good: Vec<QDisp> = vec![QDisp([10, 20, 30]); cps.len()];
    s.rebuild_full(&good).unwrap();
    let d0 = s.digest();
    assert_eq!(
        s.rebuild_full(&good[1..]),
        Err(SkinError::DisplacementCount {
            expected: 60,
            got: 59
        })
    );
    assert_eq!(
        s.update(&[]),
        Err(SkinError::DisplacementCount {
            expected: 60,
            got: 0
        })
    );
    let mut bad = good.clone();
    bad[7] = QDisp([0, DISP_LIMIT_Q + 1, 0]);
    assert_eq!(
        s.update(&bad),
        Err(SkinError::DisplacementOutOfRange { index: 7 })
    );
    assert_eq!(
        s.rebuild_full(&bad),
        Err(SkinError::DisplacementOutOfRange { index: 7 })
    );
    assert_eq!(s.digest(), d0);
    assert_eq!(s.displacements(), &good[..]);
    // Weights for another mesh.
    let (other, _) = car_setup(5);
    let w = SkinWeights::compute(&cps, &other.positions, &SkinParams::default()).unwrap();
    assert!(matches!(
        Skinner::new(&mesh, w),
        Err(SkinError::VertexCountMismatch { .. })
    ));
}
