//! Deterministic test inputs for the skin tests and bench: generated meshes
//! (IEEE basic operations only, so the same bits everywhere), control-point
//! grids and a small LCG (no OS randomness).

#![allow(dead_code, unreachable_pub)]

use crumple_shared::mesh::{MeshLimits, RenderMesh};
use crumple_shared::quant::QDisp;
use glam::Vec3;

/// An axis-aligned box centred on the origin with `size`, each face a grid of
/// `n x n` quads (faces are not welded: `6 (n+1)^2` vertices), outward
/// counter-clockwise triangles.
pub fn box_mesh(n: u32, size: Vec3) -> RenderMesh {
    let (positions, triangles) = box_data(n, size);
    let limits = MeshLimits::default();
    match RenderMesh::new(positions, triangles, &limits) {
        Ok(m) => m,
        Err(e) => panic!("generated mesh invalid: {e}"),
    }
}

/// Positions and triangles of [`box_mesh`].
pub fn box_data(n: u32, size: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let h = [size.x * 0.5, size.y * 0.5, size.z * 0.5];
    let mut positions = Vec::with_capacity(6 * (n as usize + 1).pow(2));
    let mut triangles = Vec::with_capacity(12 * (n as usize).pow(2));
    // (normal axis, sign, u axis, v axis) with u x v = sign * normal.
    let faces = [
        (0usize, 1.0f32, 1usize, 2usize),
        (0, -1.0, 2, 1),
        (1, 1.0, 2, 0),
        (1, -1.0, 0, 2),
        (2, 1.0, 0, 1),
        (2, -1.0, 1, 0),
    ];
    for (axis, sign, ua, va) in faces {
        let base = positions.len() as u32;
        for j in 0..=n {
            for i in 0..=n {
                let mut p = [0.0f32; 3];
                p[axis] = sign * h[axis];
                p[ua] = -h[ua] + (i as f32) * (2.0 * h[ua] / n as f32);
                p[va] = -h[va] + (j as f32) * (2.0 * h[va] / n as f32);
                positions.push(Vec3::new(p[0], p[1], p[2]));
            }
        }
        let row = n + 1;
        for j in 0..n {
            for i in 0..n {
                let a = base + j * row + i;
                let b = a + 1;
                let c = a + row;
                let d = c + 1;
                triangles.push([a, b, d]);
                triangles.push([a, d, c]);
            }
        }
    }
    (positions, triangles)
}

/// A grid of `nx * ny * nz` points spanning `[lo, hi]`.
pub fn control_grid(nx: u32, ny: u32, nz: u32, lo: Vec3, hi: Vec3) -> Vec<Vec3> {
    let step = |l: f32, h: f32, n: u32, i: u32| {
        if n <= 1 {
            (l + h) * 0.5
        } else {
            l + (i as f32) * ((h - l) / (n - 1) as f32)
        }
    };
    let mut out = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                out.push(Vec3::new(
                    step(lo.x, hi.x, nx, i),
                    step(lo.y, hi.y, ny, j),
                    step(lo.z, hi.z, nz, k),
                ));
            }
        }
    }
    out
}

/// The car-sized test setup: a 4.0 x 1.4 x 1.8 m box and 60 control points
/// (5 x 3 x 4) on a slightly larger box.
pub fn car_setup(n: u32) -> (RenderMesh, Vec<Vec3>) {
    let mesh = box_mesh(n, Vec3::new(4.0, 1.4, 1.8));
    let cps = control_grid(
        5,
        3,
        4,
        Vec3::new(-2.2, -0.8, -1.0),
        Vec3::new(2.2, 0.8, 1.0),
    );
    (mesh, cps)
}

/// A 64-bit LCG (Knuth's MMIX constants), for seeded test data.
#[derive(Clone, Debug)]
pub struct Lcg(u64);

impl Lcg {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    /// The next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 32) as u32
    }

    /// Uniform-ish integer in `[lo, hi]`.
    pub fn range(&mut self, lo: i32, hi: i32) -> i32 {
        let span = (hi as i64 - lo as i64 + 1) as u64;
        (lo as i64 + (u64::from(self.next_u32()) % span) as i64) as i32
    }

    /// A random displacement with components in `[-limit, limit]`.
    pub fn disp(&mut self, limit: i32) -> QDisp {
        QDisp([
            self.range(-limit, limit),
            self.range(-limit, limit),
            self.range(-limit, limit),
        ])
    }
}

/// Bit patterns of a slice of vectors.
pub fn bits(v: &[Vec3]) -> Vec<[u32; 3]> {
    v.iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}
