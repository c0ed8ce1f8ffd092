//! The embedded default car, generated in code (no files).
//!
//! A saloon about 4.2 m long (X, front at +X), 1.8 m wide (Z) and 1.4 m high
//! (Y), bounding-box centre at the origin. The body is a closed tube: 161
//! stations along X, each a 64-point rounded (superellipse, exponent 4)
//! cross-section whose top follows a bumper/hood/windscreen/roof/rear
//! window/trunk profile, which narrows above the beltline (the cabin's
//! tumblehome), whose plan view is rounded at the corners, and whose lower
//! edge rises in a half-circle over each wheel (the arches); both ends are
//! closed by flat caps. Four closed wheels (rounded cylinders) sit in the
//! arches. Every surface is closed with outward, counter-clockwise winding.
//!
//! Pure `f32` arithmetic plus `libm`'s sine and cosine (no platform libm),
//! so every platform builds the same bits.

use glam::Vec3;

use super::RenderMesh;

/// Mass of the default car, kilograms.
pub const DEFAULT_CAR_MASS_KG: f32 = 1270.0;

/// Stations along the body (X).
const STATIONS: usize = 161;
/// Points around each body cross-section.
const RING: usize = 64;
/// Points around each wheel.
const WHEEL_SEGMENTS: usize = 40;

const HALF_LENGTH: f32 = 2.1;
const HALF_WIDTH: f32 = 0.9;
const ROOF_HALF_WIDTH: f32 = 0.62;
const ROOF_HEIGHT: f32 = 1.4;
/// Height above which the cabin narrows.
const BELT: f32 = 0.92;
/// Ground clearance of the body's lower edge.
const CLEARANCE: f32 = 0.2;

const WHEEL_RADIUS: f32 = 0.32;
const WHEEL_HALF_WIDTH: f32 = 0.11;
const WHEEL_X: f32 = 1.3;
const WHEEL_Z: f32 = 0.74;
const ARCH_RADIUS: f32 = 0.37;

/// Top-profile knots `(x, height)`, rear to front: rear bumper, trunk,
/// rear window, roof, windscreen, hood, nose, front bumper.
const PROFILE: [(f32, f32); 9] = [
    (-2.1, 0.70),
    (-1.95, 0.98),
    (-1.55, 1.00),
    (-0.95, 1.40),
    (0.10, 1.40),
    (0.85, 0.98),
    (1.70, 0.90),
    (1.95, 0.80),
    (2.1, 0.62),
];

/// The built-in car (see the module docs): 10,954 vertices and 21,888
/// triangles, deterministic, valid by construction.
pub fn default_car() -> RenderMesh {
    let mut positions = Vec::with_capacity(STATIONS * RING + 2 + 4 * (4 * WHEEL_SEGMENTS + 2));
    let mut triangles = Vec::new();
    body(&mut positions, &mut triangles);
    for (x, z) in [
        (WHEEL_X, WHEEL_Z),
        (WHEEL_X, -WHEEL_Z),
        (-WHEEL_X, WHEEL_Z),
        (-WHEEL_X, -WHEEL_Z),
    ] {
        wheel(
            &mut positions,
            &mut triangles,
            Vec3::new(x, WHEEL_RADIUS, z),
        );
    }
    super::to_car_origin(&mut positions);
    RenderMesh::from_valid(positions, triangles)
}

/// Smoothstep interpolation of the top profile at `x`.
fn top_height(x: f32) -> f32 {
    for w in PROFILE.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if x <= x1 {
            let s = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
            return y0 + (y1 - y0) * (s * s * (3.0 - 2.0 * s));
        }
    }
    PROFILE[PROFILE.len() - 1].1
}

/// Height of the body's lower edge at `x`: the clearance, lifted towards
/// the bumpers, and a half-circle arch over each wheel.
fn bottom_height(x: f32) -> f32 {
    let e = ((x.abs() - 1.8) / 0.3).max(0.0);
    let mut y = CLEARANCE + 0.1 * e * e;
    for wx in [WHEEL_X, -WHEEL_X] {
        let dx = x - wx;
        if dx.abs() < ARCH_RADIUS {
            y = y.max(WHEEL_RADIUS + (ARCH_RADIUS * ARCH_RADIUS - dx * dx).sqrt());
        }
    }
    y
}

/// Body half-width at `x` (plan view rounded at the corners) and height `y`
/// (narrowing above the beltline).
fn half_width(x: f32, y: f32) -> f32 {
    let e = ((x.abs() - 1.7) / 0.4).max(0.0);
    let w = HALF_WIDTH * (1.0 - 0.22 * e * e);
    if y <= BELT {
        w
    } else {
        let t = ((y - BELT) / (ROOF_HEIGHT - BELT)).min(1.0);
        w - (w - ROOF_HALF_WIDTH) * t
    }
}

/// `sign(c) * sqrt(|c|)`: the exponent-4 superellipse parameterisation.
fn signed_sqrt(c: f32) -> f32 {
    if c < 0.0 {
        -(-c).sqrt()
    } else {
        c.sqrt()
    }
}

fn body(positions: &mut Vec<Vec3>, triangles: &mut Vec<[u32; 3]>) {
    let first = positions.len() as u32;
    // Unit superellipse (u -> Z, v -> Y), counter-clockwise from +Z to +Y.
    let ring: Vec<(f32, f32)> = (0..RING)
        .map(|k| {
            let a = core::f32::consts::TAU * k as f32 / RING as f32;
            (signed_sqrt(libm::cosf(a)), signed_sqrt(libm::sinf(a)))
        })
        .collect();
    let mut centres = [Vec3::ZERO; 2];
    for i in 0..STATIONS {
        let x = -HALF_LENGTH + 2.0 * HALF_LENGTH * i as f32 / (STATIONS - 1) as f32;
        let (top, bottom) = (top_height(x), bottom_height(x));
        let (mid, half) = ((top + bottom) * 0.5, (top - bottom) * 0.5);
        for &(u, v) in &ring {
            let y = mid + half * v;
            positions.push(Vec3::new(x, y, u * half_width(x, y)));
        }
        if i == 0 {
            centres[0] = Vec3::new(x, mid, 0.0);
        } else if i == STATIONS - 1 {
            centres[1] = Vec3::new(x, mid, 0.0);
        }
    }
    let at = |i: usize, k: usize| first + (i * RING + k % RING) as u32;
    for i in 0..STATIONS - 1 {
        for k in 0..RING {
            let (a, b, c, d) = (at(i, k), at(i + 1, k), at(i + 1, k + 1), at(i, k + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    let rear = positions.len() as u32;
    positions.push(centres[0]);
    let front = rear + 1;
    positions.push(centres[1]);
    for k in 0..RING {
        triangles.push([rear, at(0, k), at(0, k + 1)]);
        triangles.push([front, at(STATIONS - 1, k + 1), at(STATIONS - 1, k)]);
    }
}

/// A closed wheel (axis along Z) centred at `c`: four rings (inner rim,
/// tread edges, outer rim) and two flat caps.
fn wheel(positions: &mut Vec<Vec3>, triangles: &mut Vec<[u32; 3]>, c: Vec3) {
    let first = positions.len() as u32;
    let rings = [
        (-WHEEL_HALF_WIDTH, 0.82 * WHEEL_RADIUS),
        (-0.8 * WHEEL_HALF_WIDTH, WHEEL_RADIUS),
        (0.8 * WHEEL_HALF_WIDTH, WHEEL_RADIUS),
        (WHEEL_HALF_WIDTH, 0.82 * WHEEL_RADIUS),
    ];
    for &(dz, r) in &rings {
        for m in 0..WHEEL_SEGMENTS {
            let a = core::f32::consts::TAU * m as f32 / WHEEL_SEGMENTS as f32;
            positions.push(Vec3::new(
                c.x + r * libm::cosf(a),
                c.y + r * libm::sinf(a),
                c.z + dz,
            ));
        }
    }
    let at = |j: usize, m: usize| first + (j * WHEEL_SEGMENTS + m % WHEEL_SEGMENTS) as u32;
    for j in 0..rings.len() - 1 {
        for m in 0..WHEEL_SEGMENTS {
            let (a, b, cc, d) = (at(j, m), at(j + 1, m), at(j + 1, m + 1), at(j, m + 1));
            triangles.push([a, d, cc]);
            triangles.push([a, cc, b]);
        }
    }
    let inner = positions.len() as u32;
    positions.push(Vec3::new(c.x, c.y, c.z - WHEEL_HALF_WIDTH));
    let outer = inner + 1;
    positions.push(Vec3::new(c.x, c.y, c.z + WHEEL_HALF_WIDTH));
    let last = rings.len() - 1;
    for m in 0..WHEEL_SEGMENTS {
        triangles.push([inner, at(0, m + 1), at(0, m)]);
        triangles.push([outer, at(last, m), at(last, m + 1)]);
    }
}
