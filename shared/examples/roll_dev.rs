use crumple_shared::mesh::{MeshLimits, RenderMesh};
use crumple_shared::world::*;
use glam::Vec3;
use std::sync::Arc;
fn main() {
    let mut pts = Vec::new();
    let mut tris = Vec::new();
    let (nu, nv) = (40u32, 20u32);
    for i in 0..nu {
        for j in 0..nv {
            let th = i as f32 / nu as f32 * std::f32::consts::TAU;
            let ph = (j as f32 + 0.5) / nv as f32 * std::f32::consts::PI;
            let s = |x: f32| x.signum() * x.abs().powf(0.4);
            pts.push(Vec3::new(
                2.1 * s(ph.sin() * th.cos()),
                0.7 * s(ph.cos()),
                0.9 * s(ph.sin() * th.sin()),
            ));
            if j + 1 < nv {
                let a = i * nv + j;
                let b = ((i + 1) % nu) * nv + j;
                tris.push([a, b, a + 1]);
                tris.push([b, b + 1, a + 1]);
            }
        }
    }
    let mesh = RenderMesh::new(pts, tris, &MeshLimits::default()).unwrap();
    let model = Arc::new(CarModel::new(&mesh, 60, 1270.0).unwrap());
    let mut w = World::new(WorldParams::default()).unwrap();
    let car = w
        .spawn_car(
            model,
            Spawn {
                position: Vec3::ZERO,
                yaw: 0.0,
                speed_m_s: 1.39,
            },
        )
        .unwrap();
    let thr: f32 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.0);
    for t in 0..300 {
        let st = w.step(&[(
            car,
            CarInput {
                throttle: thr,
                ..Default::default()
            },
        )]);
        let s = w.snapshot(car).unwrap();
        if t % 10 == 0 || t < 5 {
            println!(
                "{t} pos {:.3} {:.3} {:.3} v {:.3} {:.3} {:.3} rest {} asleep {} {:?}",
                s.position.x,
                s.position.y,
                s.position.z,
                s.linvel.x,
                s.linvel.y,
                s.linvel.z,
                s.at_rest,
                w.is_asleep(car).unwrap(),
                st
            );
        }
    }
}
