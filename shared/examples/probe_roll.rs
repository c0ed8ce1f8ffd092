use crumple_shared::mesh::default_car;
use crumple_shared::scenario::{run_rollover_on, CrashConfig, Ramp};
fn main() {
    for (h, l) in [
        (1.0f32, 10.0f32),
        (1.0, 5.0),
        (1.2, 4.0),
        (1.5, 5.0),
        (1.5, 3.0),
    ] {
        for v in [60.0f32, 80.0] {
            let cfg = CrashConfig {
                speed_kmh: v,
                ..CrashConfig::default()
            };
            let ramp = Ramp {
                height_m: h,
                length_m: l,
                ..Ramp::default()
            };
            let r = run_rollover_on(&default_car(), &cfg, &ramp).unwrap();
            println!(
                "h {h} l {l} v {v}: rolled {} tilt {:.0} roof {:.4} finite {} clamped {}",
                r.rolled,
                r.run.max_roll_pitch_deg,
                r.rollover_roof_crush_m,
                r.rollover_finite,
                r.run.clamped_points
            );
        }
    }
}
