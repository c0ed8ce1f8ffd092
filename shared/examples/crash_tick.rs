//! The crash tick on its own, for profilers: `n` default cars (N = 60) on a
//! grid, each driving at 50 km/h into its own wall, stepped from the first
//! contact for `ticks` ticks, the islands on `threads` threads (default 1).
//! Prints the µs per crashing car per tick and the world's full digest (which
//! neither an optimisation nor the thread count may change).
//!
//! ```text
//! cargo run --release -p crumple-shared --example crash_tick -- 8 10
//! cargo run --release -p crumple-shared --example crash_tick -- 8 10 2
//! perf record -g target/release/examples/crash_tick 8 10
//! valgrind --tool=callgrind target/release/examples/crash_tick 1 4
//! ```

use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

use crumple_shared::mesh::default_car;
use crumple_shared::world::{CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(8), |a| a.parse())?;
    let ticks: u32 = args.next().map_or(Ok(10), |a| a.parse())?;
    let threads: usize = args.next().map_or(Ok(1), |a| a.parse())?;
    let model = Arc::new(CarModel::new(&default_car(), 60, 1270.0)?);
    let mut w = World::new(WorldParams::default())?;
    w.set_threads(threads);
    let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
    for i in 0..n {
        let (row, col) = (i / cols, i % cols);
        let pos = Vec3::new(row as f32 * 15.0, 0.0, col as f32 * 6.0);
        w.add_obstacle(Obstacle::Wall {
            centre: pos + Vec3::new(model.bounds.1.x + 1.0, 0.0, 0.0),
            half_extents: Vec3::new(0.5, 1.5, 2.0),
            yaw: 0.0,
        })?;
        w.spawn_car(
            model.clone(),
            Spawn {
                position: pos,
                yaw: 0.0,
                speed_m_s: 50.0 / 3.6,
            },
        )?;
    }
    for _ in 0..120 {
        if w.step(&[]).contacts > 0 {
            break;
        }
    }
    let mut substeps = 0;
    let start = Instant::now();
    for _ in 0..ticks {
        substeps += black_box(w.step(&[])).substeps;
    }
    let s = start.elapsed().as_secs_f64();
    println!(
        "{n} cars, {ticks} ticks, {threads} threads, {} substeps per car per tick: {:.1} µs per car per tick; full digest {}",
        substeps / (ticks * n as u32).max(1),
        s * 1e6 / (f64::from(ticks) * n as f64),
        w.full_digest()
    );
    Ok(())
}
