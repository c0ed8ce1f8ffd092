//! The skinning kernel on its own, for profilers: a generated car-like mesh
//! of about `vertices` vertices, 60 control points, k = 8, alpha = 4; `reps`
//! full rebuilds (positions only), then `reps` incremental updates after a
//! 3-point dent, then `reps` full rebuilds with normals. Prints the digests
//! (which an optimisation must not change) and the best times.
//!
//! ```text
//! cargo run --release -p crumple-shared --example skin_kernel -- 900000 7
//! valgrind --tool=callgrind --toggle-collect='*rebuild_full_threaded*' \
//!     target/release/examples/skin_kernel 100000 2
//! ```

#[path = "../tests/skin_support/mod.rs"]
mod skin_support;

use std::hint::black_box;
use std::time::Instant;

use crumple_shared::quant::QDisp;
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use skin_support::{car_setup, Lcg};

fn best(reps: u32, mut f: impl FnMut()) -> f64 {
    (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let target: f64 = args.next().map_or(Ok(900_000.0), |a| a.parse())?;
    let reps: u32 = args.next().map_or(Ok(5), |a| a.parse())?;
    // car_setup(g) has 6 (g + 1)^2 vertices.
    let grid = ((target / 6.0).sqrt() - 1.0).max(1.0) as u32;
    let (mesh, cps) = car_setup(grid);
    let w = SkinWeights::compute(&cps, &mesh.positions, &SkinParams::default())?;
    let mut rng = Lcg::new(2015);
    let disp: Vec<QDisp> = (0..cps.len()).map(|_| rng.disp(250)).collect();
    let mut dented = disp.clone();
    for i in [0usize, 1, 5] {
        dented[i] = QDisp([dented[i].0[0] + 100, dented[i].0[1], dented[i].0[2] + 150]);
    }
    let mut s = Skinner::positions_only(&mesh, w.clone())?;
    let full = best(reps, || {
        let _ = s.rebuild_full(black_box(&disp));
    });
    let d_full = s.digest();
    let mut flip = false;
    let inc = best(reps, || {
        flip = !flip;
        let _ = s.update(black_box(if flip { &dented } else { &disp }));
    });
    let mut n = Skinner::new(&mesh, w)?;
    let normals = best(reps, || {
        let _ = n.rebuild_full(black_box(&disp));
    });
    println!(
        "{} vertices, {} B/vertex: full {full:.3} ms, update {inc:.3} ms, full with normals {normals:.3} ms; digests {d_full} {}",
        mesh.positions.len(),
        s.kernel_bytes_per_vertex(),
        n.digest()
    );
    Ok(())
}
