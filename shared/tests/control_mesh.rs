//! Control-mesh construction: level of detail, masses, determinism.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use crumple_shared::control::{ControlError, ControlMesh, ControlParams, ShellSplit};
use glam::Vec3;

/// A car-sized ellipsoid-ish point cloud (4.2 x 1.4 x 1.8 m).
fn blob() -> Vec<Vec3> {
    let mut pts = Vec::new();
    for i in 0..40 {
        for j in 0..20 {
            let th = i as f32 / 40.0 * std::f32::consts::TAU;
            let ph = (j as f32 + 0.5) / 20.0 * std::f32::consts::PI;
            pts.push(Vec3::new(
                2.1 * ph.sin() * th.cos(),
                0.7 * ph.cos(),
                0.9 * ph.sin() * th.sin(),
            ));
        }
    }
    pts
}

fn params(points: u32) -> ControlParams {
    ControlParams {
        points,
        total_mass_kg: 1270.0,
        ..ControlParams::default()
    }
}

#[test]
fn builds_requested_level_of_detail() {
    let pts = blob();
    for (n, split) in [8u32, 12, 60, 250, 1000]
        .into_iter()
        .flat_map(|n| [(n, ShellSplit::ByNumbering), (n, ShellSplit::Averaged)])
    {
        let cm = ControlMesh::build(&pts, &ControlParams { split, ..params(n) }).unwrap();
        assert_eq!(cm.split, split);
        assert_eq!(cm.len(), n as usize);
        let m: f32 = cm.mass.iter().sum();
        assert!((m - 1270.0).abs() < 0.5, "n={n}: mass {m}");
        // A closed triangulation of n points: 2n - 4 triangles, 3n - 6 edges.
        assert_eq!(cm.triangles.len(), 2 * n as usize - 4, "n={n}");
        assert_eq!(cm.edges.len(), 3 * n as usize - 6, "n={n}");
        // Three tetrahedra per surface triangle (one split), or twelve (the
        // prism's six splits), each of positive volume; weighted by their
        // shares they fill the shell between the surface and the inner
        // layer once.
        let per_prism = match split {
            ShellSplit::ByNumbering => 3,
            ShellSplit::Averaged => 12,
        };
        assert_eq!(cm.tets.len(), per_prism * cm.triangles.len(), "n={n}");
        assert_eq!(cm.tet_share.len(), cm.tets.len(), "n={n}");
        let nodes = cm.nodes();
        let volume = |t: &[u32; 4]| {
            let [a, b, c, d] = t.map(|i| nodes[i as usize]);
            (b - a).dot((c - a).cross(d - a)) / 6.0
        };
        assert!(cm.tets.iter().all(|t| volume(t) > 0.0), "n={n}");
        let shell: f32 = cm
            .tets
            .iter()
            .zip(&cm.tet_share)
            .map(|(t, w)| volume(t) * w)
            .sum();
        // The control hull's volume, as cones from the core to each triangle.
        let hull: f32 = cm
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| cm.rest[i as usize] - cm.core);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        let scale3 = crumple_shared::control::INNER_LAYER_SCALE.powi(3);
        assert!(
            (shell / (hull * (1.0 - scale3)) - 1.0).abs() < 1e-3,
            "n={n}: shell volume {shell}, hull {hull}"
        );
        // Points evenly spread: no point carries 20x another's mass.
        let (lo, hi) = cm
            .mass
            .iter()
            .fold((f32::MAX, 0.0f32), |(lo, hi), &m| (lo.min(m), hi.max(m)));
        assert!(hi / lo < 20.0, "n={n}: masses {lo}..{hi} kg");
        assert!(cm.core.length() < 0.05, "core {:?}", cm.core);
        // Outward winding.
        for t in &cm.triangles {
            let [a, b, c] = t.map(|i| cm.rest[i as usize]);
            let n = (b - a).cross(c - a);
            assert!(n.dot((a + b + c) / 3.0 - cm.core) > 0.0);
        }
    }
}

#[test]
fn same_input_same_bits() {
    let pts = blob();
    let a = ControlMesh::build(&pts, &params(60)).unwrap();
    let b = ControlMesh::build(&pts, &params(60)).unwrap();
    assert_eq!(a, b);
    let bits = |m: &ControlMesh| -> Vec<u32> {
        m.rest
            .iter()
            .flat_map(|v| v.to_array().map(f32::to_bits))
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn rejects_bad_requests() {
    let pts = blob();
    assert!(matches!(
        ControlMesh::build(&pts, &params(3)),
        Err(ControlError::PointCount { requested: 3, .. })
    ));
    let nan_mass = ControlParams {
        points: 60,
        total_mass_kg: f32::NAN,
        ..ControlParams::default()
    };
    assert!(matches!(
        ControlMesh::build(&pts, &nan_mass),
        Err(ControlError::Mass(_))
    ));
    let flat: Vec<Vec3> = (0..50)
        .map(|i| Vec3::new(i as f32, (i % 7) as f32, 0.0))
        .collect();
    assert!(matches!(
        ControlMesh::build(&flat, &params(60)),
        Err(ControlError::Hull(_))
    ));
    let mut nan = pts.clone();
    nan[3].x = f32::NAN;
    assert!(matches!(
        ControlMesh::build(&nan, &params(60)),
        Err(ControlError::Hull(_))
    ));
}

/// A renumbering keeps the car: the same points (each where its number
/// now says), the same core, mass and shell volume, a closed shell of
/// positive tetrahedra; only the split of the prisms follows the numbers.
/// The elements of a control mesh as sets of corner positions, sorted,
/// each with its share and mass.
fn elements(m: &ControlMesh) -> Vec<([[u32; 3]; 4], f32, f32)> {
    let nodes = m.nodes();
    let mut e: Vec<_> = m
        .tets
        .iter()
        .zip(&m.tet_share)
        .zip(&m.tet_mass)
        .map(|((t, &w), &kg)| {
            let mut k = t.map(|i| nodes[i as usize].to_array().map(f32::to_bits));
            k.sort();
            (k, w, kg)
        })
        .collect();
    e.sort_by_key(|x| x.0);
    e
}

/// With every split averaged, nothing of the shell follows the numbering:
/// a renumbered mesh has the same elements (as corner positions) with the
/// same shares and masses, and every point keeps its mass.
#[test]
fn an_averaged_shell_does_not_depend_on_the_numbering() {
    let averaged = ControlParams {
        split: ShellSplit::Averaged,
        ..params(60)
    };
    let cm = ControlMesh::build(&blob(), &averaged).unwrap();
    let order = crumple_shared::rng::SplitMix64::new(7).permutation(60);
    let re = cm.relabeled(&order).unwrap();
    assert_eq!(re.split, ShellSplit::Averaged);
    for (k, &i) in order.iter().enumerate() {
        let (a, b) = (re.mass[k], cm.mass[i as usize]);
        assert!((a - b).abs() <= 1e-5 * b, "point {k}: {a} vs {b} kg");
    }
    let (a, b) = (elements(&re), elements(&cm));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.0, y.0, "the same corners");
        assert_eq!(x.1, y.1, "the same share");
        assert!(
            (x.2 - y.2).abs() <= 1e-5 * y.2,
            "mass {} vs {} kg",
            x.2,
            y.2
        );
    }
    // The same points split by their numbering: other elements.
    let numbered = re.resplit(ShellSplit::ByNumbering).unwrap();
    assert_eq!(numbered.tets.len() * 4, re.tets.len());
    let back = numbered.resplit(ShellSplit::Averaged).unwrap();
    assert_eq!(back.tets, re.tets);
}

#[test]
fn a_renumbered_mesh_is_the_same_shell_over_the_same_points() {
    let cm = ControlMesh::build(&blob(), &params(60)).unwrap();
    let order = crumple_shared::rng::SplitMix64::new(7).permutation(60);
    assert_ne!(order, (0..60).collect::<Vec<u32>>());
    let re = cm.relabeled(&order).unwrap();
    for (k, &i) in order.iter().enumerate() {
        assert_eq!(re.rest[k], cm.rest[i as usize]);
        assert_eq!(re.inner[k], cm.inner[i as usize]);
    }
    assert_eq!(re.core, cm.core);
    assert_eq!(re.triangles.len(), cm.triangles.len());
    assert_eq!(re.tets.len(), cm.tets.len());
    let total = |m: &ControlMesh| m.mass.iter().sum::<f32>();
    assert!((total(&re) - total(&cm)).abs() < 0.01);
    // The same surface: every triangle, as a set of positions, is one of
    // the original's.
    let key = |m: &ControlMesh, t: &[u32; 3]| {
        let mut k = t.map(|i| m.rest[i as usize].to_array().map(f32::to_bits));
        k.sort();
        k
    };
    let mut a: Vec<_> = cm.triangles.iter().map(|t| key(&cm, t)).collect();
    let mut b: Vec<_> = re.triangles.iter().map(|t| key(&re, t)).collect();
    a.sort();
    b.sort();
    assert_eq!(a, b);
    let volume = |m: &ControlMesh| -> f32 {
        let nodes = m.nodes();
        m.tets
            .iter()
            .map(|t| {
                let [a, b, c, d] = t.map(|i| nodes[i as usize]);
                (b - a).dot((c - a).cross(d - a)) / 6.0
            })
            .inspect(|v| assert!(*v > 0.0))
            .sum()
    };
    assert!((volume(&re) - volume(&cm)).abs() < 1e-3 * volume(&cm));
    assert_ne!(
        elements(&re),
        elements(&cm),
        "the split follows the numbers"
    );
    // Renumbering back gives the original shell.
    let mut back = vec![0u32; 60];
    for (k, &i) in order.iter().enumerate() {
        back[i as usize] = k as u32;
    }
    let again = re.relabeled(&back).unwrap();
    assert_eq!(again.rest, cm.rest);
    assert_eq!(again.tets, cm.tets);
    assert_eq!(again.triangles, cm.triangles);
}

#[test]
fn a_renumbering_must_list_every_point_once() {
    let cm = ControlMesh::build(&blob(), &params(12)).unwrap();
    let mut twice: Vec<u32> = (0..12).collect();
    twice[3] = 4;
    let out_of_range: Vec<u32> = (1..=12).collect();
    for bad in [twice, out_of_range, (0..11).collect(), Vec::new()] {
        assert_eq!(
            cm.relabeled(&bad),
            Err(ControlError::Order { points: 12 }),
            "{bad:?}"
        );
    }
}
