//! How a car leaves the wall in the crash scene (`scenario::run_crash`, the
//! same run as the crash demo): the rebound speed over the impact speed when
//! the contact ends (the restitution, from `scenario::run_rebound`, where the
//! car coasts until it has left the wall), and, over the first second, the
//! largest upward speed and pitch-or-roll rate of the body, then the run's
//! largest tilt; and the impulse the barrier gave the body until the
//! contact ended (`World::contact_impulse`): its size, its vertical part
//! (the lift) and how far below the centre of mass it acted (its nose-down
//! angular impulse over its size: the lever arm that pitches the car over).
//! One line per speed.
//!
//! `cargo run --release -p crumple-shared --example rebound -- --car .cache/cars/vehicles/fox_wrc/fox_wrc.vehicle --speed-kmh 56 --speed-kmh 160`

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use crumple_shared::asset::{load_car, CarAsset, Overrides};
use crumple_shared::scenario::{run_crash_with, run_rebound, CrashConfig};
use crumple_shared::world::{CarId, CarInput, World};

#[derive(Parser, Debug)]
#[command(about = "Rebound, lift and pitch of a car after a head-on wall impact")]
struct Args {
    /// A car file (description, Trigger Rally `.vehicle` or mesh); default:
    /// the embedded car.
    #[arg(long)]
    car: Option<PathBuf>,
    /// Impact speeds, km/h (repeatable).
    #[arg(long = "speed-kmh", default_values_t = [56.0, 160.0])]
    speeds: Vec<f32>,
}

/// What one run showed.
#[derive(Default)]
struct Watch {
    touched: bool,
    /// Whether the contact has ended.
    left: bool,
    max_up_m_s: f32,
    max_turn_rad_s: f32,
    ticks: u32,
    /// Sum of the contact impulses until the contact ended, N·s.
    impulse_ns: glam::Vec3,
    /// Sum of their nose-down angular impulses, N·m·s.
    nose_down_nms: f32,
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rebound: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let car = match &args.car {
        Some(path) => load_car(path, &Overrides::default())?,
        None => CarAsset::embedded(),
    };
    for &speed_kmh in &args.speeds {
        let cfg = CrashConfig {
            speed_kmh,
            mass_kg: car.mass_kg,
            ..CrashConfig::default()
        };
        let mut w = Watch::default();
        let mut step = |world: &mut World, inputs: &[(CarId, CarInput)]| {
            let stats = world.step(inputs);
            w.ticks += 1;
            if let Ok(s) = world.snapshot(CarId(0)) {
                w.touched |= stats.contacts > 0;
                if w.touched && !w.left {
                    if let Ok(j) = world.contact_impulse(CarId(0)) {
                        w.impulse_ns += j.linear_ns;
                        // Nose up turns +X (forward) towards +Y about +Z
                        // (the car's left-to-right axis).
                        w.nose_down_nms -= j.angular_nms.dot(s.rotation * glam::Vec3::Z);
                    }
                    if stats.contacts == 0 {
                        w.left = true;
                    }
                }
                if w.ticks <= 60 {
                    w.max_up_m_s = w.max_up_m_s.max(s.linvel.y);
                    let horizontal = glam::Vec3::new(s.angvel.x, 0.0, s.angvel.z);
                    w.max_turn_rad_s = w.max_turn_rad_s.max(horizontal.length());
                }
            }
            stats
        };
        let report = run_crash_with(&car.mesh, &cfg, &mut step)?;
        let restitution = run_rebound(&car.mesh, &cfg)?
            .restitution()
            .map_or("still touching".to_string(), |e| format!("{e:.3}"));
        let j = w.impulse_ns.length();
        let arm = if j > 0.0 { w.nose_down_nms / j } else { 0.0 };
        println!(
            "{} {speed_kmh} km/h: restitution {restitution}, up to {:.2} m/s upwards, \
             pitch/roll rate up to {:.2} rad/s, largest tilt {:.1} deg, residual crush {:.3} m; \
             barrier impulse {j:.0} N·s, {:.0} N·s of it upwards, {arm:.3} m below the centre of mass",
            car.name,
            w.max_up_m_s,
            w.max_turn_rad_s,
            report.max_roll_pitch_deg,
            report.residual_crush_m,
            w.impulse_ns.y,
        );
    }
    Ok(())
}
