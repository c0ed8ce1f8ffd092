//! The embedded default car and midpoint subdivision.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::collections::BTreeSet;

use crumple_shared::mesh::{default_car, MeshLimits, RenderMesh, DEFAULT_CAR_MASS_KG};
use glam::Vec3;

fn edges(m: &RenderMesh) -> BTreeSet<(u32, u32)> {
    m.triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect()
}

/// Every directed edge appears once and its reverse once: closed,
/// consistently oriented.
fn assert_closed(m: &RenderMesh) {
    let mut directed = BTreeSet::new();
    for t in &m.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            assert!(directed.insert((a, b)), "edge {a}-{b} used twice");
        }
    }
    for &(a, b) in &directed {
        assert!(directed.contains(&(b, a)), "edge {a}-{b} is on a boundary");
    }
}

fn signed_volume(m: &RenderMesh) -> f64 {
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn digest(m: &RenderMesh) -> Vec<u32> {
    m.positions
        .iter()
        .chain(&m.normals)
        .flat_map(|v| v.to_array().map(f32::to_bits))
        .chain(m.triangles.iter().flatten().copied())
        .collect()
}

#[test]
fn mesh_default_car_size_and_counts() {
    let car = default_car();
    let (v, t) = (car.positions.len(), car.triangles.len());
    eprintln!("default car: {v} vertices, {t} triangles");
    assert!((5_000..=20_000).contains(&v), "{v} vertices");
    assert_eq!((v, t), (10_954, 21_888), "as documented on default_car()");
    assert_eq!(car.normals.len(), v);
    let (lo, hi) = car.bounds();
    let size = hi - lo;
    eprintln!("default car: size {size}");
    for (got, want) in [(size.x, 4.2f32), (size.z, 1.8), (size.y, 1.4)] {
        assert!(
            (got - want).abs() <= want * 0.05,
            "{size} vs 4.2 x 1.4 x 1.8"
        );
    }
    // The origin is the assumed centre of mass: centred in length and
    // width, CENTRE_OF_MASS_HEIGHT of the height above the bottom.
    let centre = (lo + hi) * 0.5;
    assert!(
        centre.x.abs() < 1e-4 && centre.z.abs() < 1e-4,
        "centre {centre}"
    );
    let h = crumple_shared::mesh::CENTRE_OF_MASS_HEIGHT;
    assert!((-lo.y / (hi.y - lo.y) - h).abs() < 1e-4, "origin {lo} {hi}");
    assert_eq!(DEFAULT_CAR_MASS_KG, 1270.0);
}

#[test]
fn mesh_default_car_is_valid_closed_and_outward() {
    let car = default_car();
    // Passes full validation unchanged (no triangle dropped).
    let again = RenderMesh::new(
        car.positions.clone(),
        car.triangles.clone(),
        &MeshLimits::default(),
    )
    .unwrap();
    assert_eq!(again, car);
    assert_closed(&car);
    assert!(signed_volume(&car) > 3.0, "volume {}", signed_volume(&car));
    let outward = car
        .positions
        .iter()
        .zip(&car.normals)
        .filter(|(p, n)| n.dot(**p) > 0.0)
        .count();
    let share = outward as f64 / car.positions.len() as f64;
    eprintln!(
        "default car: {:.1}% of normals point away from the centre",
        share * 100.0
    );
    assert!(share > 0.85, "{share}");
}

#[test]
fn mesh_default_car_looks_like_a_car() {
    let car = default_car();
    let (lo, _) = car.bounds();
    let ground = lo.y;
    // Highest body point near the given x (|dz| < 0.3).
    let top = |x: f32| {
        car.positions
            .iter()
            .filter(|p| (p.x - x).abs() < 0.05 && p.z.abs() < 0.3)
            .map(|p| p.y - ground)
            .fold(f32::MIN, f32::max)
    };
    let (hood, roof, trunk) = (top(1.3), top(-0.4), top(-1.75));
    assert!(roof > 1.35, "roof {roof}");
    assert!(hood < 1.05 && hood > 0.8, "hood {hood}");
    assert!(trunk < 1.1 && trunk > 0.85, "trunk {trunk}");
    // The windscreen slopes: height rises steadily from hood to roof.
    let screen: Vec<f32> = (0..6).map(|i| top(0.8 - 0.12 * i as f32)).collect();
    assert!(screen.windows(2).all(|w| w[1] > w[0]), "{screen:?}");
    // Wheel arches: at the wheel centres the body's lowest point (|z| < 0.5,
    // away from the wheels) is well above the ground, elsewhere it is low.
    let bottom = |x: f32| {
        car.positions
            .iter()
            .filter(|p| (p.x - x).abs() < 0.03 && p.z.abs() < 0.5)
            .map(|p| p.y - ground)
            .fold(f32::MAX, f32::min)
    };
    for wx in [1.3f32, -1.3] {
        assert!(bottom(wx) > 0.6, "arch at {wx}: {}", bottom(wx));
    }
    assert!(bottom(0.0) < 0.25, "sill {}", bottom(0.0));
    // Wheels touch the ground.
    assert!(car
        .positions
        .iter()
        .any(|p| (p.x - 1.3).abs() < 0.02 && p.y - ground < 1e-3));
}

#[test]
fn mesh_default_car_is_deterministic_and_cheap() {
    let a = default_car();
    let b = default_car();
    assert_eq!(digest(&a), digest(&b));
    let start = std::time::Instant::now();
    for _ in 0..10 {
        std::hint::black_box(default_car());
    }
    let each = start.elapsed() / 10;
    eprintln!("default car: {each:?} per build");
    // Generous bound (debug builds, shared CI cores); release is ~1 ms.
    assert!(each.as_millis() < 100, "{each:?}");
}

#[test]
fn mesh_subdivision_counts_and_bounds() {
    let car = default_car();
    let e = edges(&car).len();
    let s = car.subdivided();
    assert_eq!(s.positions.len(), car.positions.len() + e, "V' = V + E");
    assert_eq!(e * 2, car.triangles.len() * 3, "closed: E = 3F/2");
    assert_eq!(s.triangles.len(), car.triangles.len() * 4);
    assert_eq!(s.bounds(), car.bounds());
    assert_eq!(s.positions[..car.positions.len()], car.positions[..]);
    assert_closed(&s);
    assert!((signed_volume(&s) - signed_volume(&car)).abs() < 0.05 * signed_volume(&car));
    // Deterministic.
    assert_eq!(digest(&s), digest(&car.subdivided()));
    // Valid.
    RenderMesh::new(
        s.positions.clone(),
        s.triangles.clone(),
        &MeshLimits::default(),
    )
    .unwrap();
}

#[test]
fn mesh_subdivision_of_a_tetrahedron() {
    let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let m = RenderMesh::new(p, t, &MeshLimits::default()).unwrap();
    let s = m.subdivided();
    assert_eq!(s.positions.len(), 4 + 6);
    assert_eq!(s.triangles.len(), 16);
    // First triangle [0, 2, 1]: midpoints 0-2, 2-1, 1-0 are vertices 4, 5, 6.
    assert_eq!(s.positions[4], Vec3::new(0.0, 0.5, 0.0));
    assert_eq!(s.positions[5], Vec3::new(0.5, 0.5, 0.0));
    assert_eq!(s.positions[6], Vec3::new(0.5, 0.0, 0.0));
    assert_eq!(
        &s.triangles[..4],
        &[[0, 4, 6], [4, 2, 5], [6, 5, 1], [4, 5, 6]]
    );
    let s2 = m.subdivided_to(100);
    assert_eq!(s2.positions.len(), 130, "4 -> 10 -> 34 -> 130");
    assert_eq!(m.subdivided_to(3), m);
}

#[test]
fn mesh_subdivided_to_benchmark_size() {
    let car = default_car();
    let big = car.subdivided_to(900_000);
    eprintln!(
        "default car subdivided: {} vertices, {} triangles",
        big.positions.len(),
        big.triangles.len()
    );
    assert!(big.positions.len() >= 900_000);
    assert_eq!(big.bounds(), car.bounds());
}
