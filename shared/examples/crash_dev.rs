use crumple_shared::scenario::{run_crash, CrashConfig};

fn main() {
    let mesh = crumple_shared::mesh::default_car();
    let env = |k: &str, d: f32| {
        std::env::var(k)
            .ok()
            .map(|v| v.parse().unwrap())
            .unwrap_or(d)
    };
    for v in std::env::args().skip(1) {
        let speed: f32 = v.parse().unwrap();
        let mut cfg = CrashConfig {
            speed_kmh: speed,
            ..Default::default()
        };
        cfg.materials.0[0].modulus_pa = env("ES", cfg.materials.0[0].modulus_pa);
        cfg.materials.0[0].yield_strain = env("YS", cfg.materials.0[0].yield_strain);
        cfg.materials.0[1].modulus_pa = env("EB", cfg.materials.0[1].modulus_pa);
        cfg.materials.0[1].yield_strain = env("YB", cfg.materials.0[1].yield_strain);
        cfg.sim.damping_per_s = env("DAMP", cfg.sim.damping_per_s);
        cfg.control_points = env("N", 60.0) as u32;
        let t = std::time::Instant::now();
        let r = run_crash(&mesh, &cfg).unwrap();
        let maxd = r
            .damage
            .iter()
            .map(|q| q.to_metres().length())
            .fold(0.0f32, f32::max);
        println!("{speed:5.0} km/h crush {:.3} m front {:.3} rear {:.4} max {:.4} dev_ok {} peak {:.1} g ticks {} [{:?}]", r.residual_crush_m, r.front_displacement_m, r.rear_displacement_m, maxd, r.max_deviation_ok, r.peak_decel_g, r.ticks, t.elapsed());
    }
}
