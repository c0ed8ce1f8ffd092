use crumple_shared::mesh::{MeshLimits, RenderMesh};
use crumple_shared::scenario::{run_crash, CrashConfig};
use glam::Vec3;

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
    for v in std::env::args().skip(1) {
        let speed: f32 = v.parse().unwrap();
        let t = std::time::Instant::now();
        let r = run_crash(
            &mesh,
            &CrashConfig {
                speed_kmh: speed,
                ..Default::default()
            },
        )
        .unwrap();
        if std::env::var("DUMP").is_ok() {
            dump(&r);
        }
        println!("{speed:5.0} km/h crush {:.3} m front {:.3} rear {:.4} dev_ok {} peak {:.1} g ticks {} [{:?}]", r.residual_crush_m, r.front_displacement_m, r.rear_displacement_m, r.max_deviation_ok, r.peak_decel_g, r.ticks, t.elapsed());
    }
}
#[allow(dead_code)]
fn dump(r: &crumple_shared::scenario::CrashReport) {
    let mut idx: Vec<usize> = (0..r.rest_points.len()).collect();
    idx.sort_by(|&a, &b| r.rest_points[a].x.total_cmp(&r.rest_points[b].x));
    for i in idx {
        let d = r.damage[i].to_metres();
        println!(
            "  rest {:6.2} {:6.2} {:6.2}  disp {:7.3} {:7.3} {:7.3}",
            r.rest_points[i].x, r.rest_points[i].y, r.rest_points[i].z, d.x, d.y, d.z
        );
    }
}
