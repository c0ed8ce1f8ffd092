//! Skinning benchmarks on a ~900,000-vertex generated mesh with 60 control
//! points (the paper's headline case), seeded inputs.
//!
//! Run: `cargo bench -p crumple-shared --bench skin -- --warm-up-time 1 --measurement-time 3`

#[path = "../tests/skin_support/mod.rs"]
mod skin_support;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use crumple_shared::quant::QDisp;
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use skin_support::{car_setup, Lcg};

/// 6 * 388^2 = 903,264 vertices.
const GRID: u32 = 387;

fn bench(c: &mut Criterion) {
    let (mesh, cps) = car_setup(GRID);
    let nv = mesh.positions.len();
    let params = SkinParams::default();
    let mut rng = Lcg::new(2015);
    let disp: Vec<QDisp> = (0..cps.len()).map(|_| rng.disp(250)).collect();

    let mut g = c.benchmark_group("skin_weights");
    g.sampling_mode(SamplingMode::Flat).sample_size(10);
    g.bench_function("compute_900k_60cp_k8", |b| {
        b.iter(|| SkinWeights::compute(black_box(&cps), black_box(&mesh.positions), &params))
    });
    g.finish();

    let weights = match SkinWeights::compute(&cps, &mesh.positions, &params) {
        Ok(w) => w,
        Err(e) => panic!("{e}"),
    };
    let mut pos_only = match Skinner::positions_only(&mesh, weights.clone()) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    // Bytes the full positions kernel reads and writes per vertex (packed
    // weights and rest position read, position written; 48 B for k = 8).
    // The 60 displacements stay in L1.
    let bytes_per_vertex = pos_only.kernel_bytes_per_vertex();
    let kernel_bytes = (bytes_per_vertex * nv) as u64;

    let mut g = c.benchmark_group("skin_full");
    g.throughput(Throughput::Bytes(kernel_bytes));
    g.bench_function("positions_900k_60cp_k8", |b| {
        b.iter(|| pos_only.rebuild_full(black_box(&disp)))
    });
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    g.bench_function("positions_900k_60cp_k8_all_cores", |b| {
        b.iter(|| pos_only.rebuild_full_threaded(black_box(&disp), threads))
    });
    let mut full = match Skinner::new(&mesh, weights.clone()) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    g.bench_function("positions_normals_900k_60cp_k8", |b| {
        b.iter(|| full.rebuild_full(black_box(&disp)))
    });
    // Memory-bandwidth reference: a plain copy moving the same number of
    // bytes (reads half, writes half).
    let half = kernel_bytes as usize / 2;
    let src = vec![1u8; half];
    let mut dst = vec![0u8; half];
    g.bench_function("memcpy_reference_same_bytes", |b| {
        b.iter(|| {
            dst.copy_from_slice(black_box(&src));
            black_box(&dst);
        })
    });
    g.finish();

    // One dent: three neighbouring control points pushed in, alternating
    // with the undented state so that every iteration changes 3 points.
    let mut dented = disp.clone();
    for i in [0usize, 1, 5] {
        dented[i] = QDisp([dented[i].0[0] + 100, dented[i].0[1], dented[i].0[2] + 150]);
    }
    let mut g = c.benchmark_group("skin_update");
    if let Err(e) = full.rebuild_full(&disp) {
        panic!("{e}");
    }
    let stats = match full.update(&dented) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    eprintln!(
        "skin bench: {nv} vertices, {} control points, k = {}; weights {} B/vertex; \
         full kernel {bytes_per_vertex} B/vertex read+written; \
         one dent: {stats:?}",
        cps.len(),
        weights.influences_per_vertex(),
        weights.bytes_per_vertex()
    );
    let mut flip = false;
    g.bench_function("dent_3cp_positions_normals", |b| {
        b.iter(|| {
            flip = !flip;
            full.update(black_box(if flip { &disp } else { &dented }))
        })
    });
    let mut flip = false;
    if let Err(e) = pos_only.rebuild_full(&disp) {
        panic!("{e}");
    }
    g.bench_function("dent_3cp_positions", |b| {
        b.iter(|| {
            flip = !flip;
            pos_only.update(black_box(if flip { &dented } else { &disp }))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
