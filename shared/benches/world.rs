//! Per-tick cost of the world: one car crashing into a wall (N = 60, XPBD, 4
//! substeps) against the same car asleep after it settled; two of those
//! cars head-on, against one into the wall, at N = 60 and 250 (the
//! car-car contact's cost: the two cars' structures are met at each
//! other's real surface, `world::car_contact`); and the floor
//! under the crashing figure: one substep's element pass alone (every
//! element's two XPBD constraints, nothing else) on the same car mid-crash,
//! which a crashing car repeats at every one of the substeps its stability
//! bound takes.
//!
//! `cargo bench -p crumple-shared --bench world`

#![allow(clippy::unwrap_used)] // benches unwrap what they set up

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use crumple_shared::control::ShellSplit;
use crumple_shared::mesh::default_car;
use crumple_shared::world::{CarId, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

/// Ticks measured through the impact (the car touches the wall on the first).
const IMPACT_TICKS: u32 = 6;

fn world_before_impact(model: &Arc<CarModel>) -> (World, CarId) {
    let mut w = World::new(WorldParams::default()).unwrap();
    w.add_obstacle(Obstacle::Wall {
        centre: Vec3::new(model.bounds.1.x + 0.75, 0.0, 0.0),
        half_extents: Vec3::new(0.5, 1.5, 6.0),
        yaw: 0.0,
    })
    .unwrap();
    let car = w
        .spawn_car(
            model.clone(),
            Spawn {
                position: Vec3::ZERO,
                yaw: 0.0,
                speed_m_s: 50.0 / 3.6,
            },
        )
        .unwrap();
    // Coast until the first contact.
    while w.step(&[]).contacts == 0 {}
    (w, car)
}

/// Two cars head-on at 50 km/h each, noses 0.5 m apart, coasted until they
/// touch.
fn pair_before_impact(model: &Arc<CarModel>) -> World {
    let mut w = World::new(WorldParams::default()).unwrap();
    for (x, yaw) in [(-1.0f32, 0.0), (1.0, std::f32::consts::PI)] {
        w.spawn_car(
            model.clone(),
            Spawn {
                position: Vec3::new(x * (model.bounds.1.x + 0.25), 0.0, 0.0),
                yaw,
                speed_m_s: 50.0 / 3.6,
            },
        )
        .unwrap();
    }
    while w.step(&[]).contacts == 0 {}
    w
}

/// Head-on pair against one car into the wall, at `n` control points.
fn bench_car_car(c: &mut Criterion, n: u32) {
    let model = Arc::new(CarModel::new(&default_car(), n, 1270.0).unwrap());
    let mut g = c.benchmark_group("car_car_tick");
    g.sample_size(20);
    g.bench_function(format!("one_car_into_wall_n{n}_x6_ticks"), |b| {
        b.iter_batched(
            || world_before_impact(&model).0,
            |mut w| {
                for _ in 0..IMPACT_TICKS {
                    black_box(w.step(&[]));
                }
                w
            },
            BatchSize::SmallInput,
        )
    });
    g.bench_function(format!("two_cars_head_on_n{n}_x6_ticks"), |b| {
        b.iter_batched(
            || pair_before_impact(&model),
            |mut w| {
                for _ in 0..IMPACT_TICKS {
                    black_box(w.step(&[]));
                }
                w
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
}

fn bench_world(c: &mut Criterion) {
    bench_car_car(c, 60);
    bench_car_car(c, 250);
    let model = Arc::new(CarModel::new(&default_car(), 60, 1270.0).unwrap());
    let mut g = c.benchmark_group("world_tick");
    // The same car with every split of its shell's prisms averaged
    // (`ShellSplit::Averaged`, four times the elements).
    let averaged = Arc::new(model.resplit(ShellSplit::Averaged).unwrap());
    for (name, m) in [
        ("crashing_car_n60_xpbd4_x6_ticks", &model),
        ("crashing_car_n60_averaged_xpbd4_x6_ticks", &averaged),
    ] {
        g.bench_function(name, |b| {
            b.iter_batched(
                || world_before_impact(m),
                |(mut w, _)| {
                    for _ in 0..IMPACT_TICKS {
                        black_box(w.step(&[]));
                    }
                    w
                },
                BatchSize::SmallInput,
            )
        });
    }
    let (mut asleep, car) = world_before_impact(&model);
    for _ in 0..2000 {
        asleep.step(&[]);
        if asleep.is_asleep(car).unwrap() && asleep.snapshot(car).unwrap().at_rest {
            break;
        }
    }
    assert!(asleep.is_asleep(car).unwrap(), "the car must settle");
    g.bench_function("sleeping_car_n60", |b| {
        b.iter(|| black_box(asleep.step(&[])))
    });
    g.finish();

    // Mid-crash: the front is dented and its elements strained.
    let (mut w, car) = world_before_impact(&model);
    let mut stats = w.step(&[]);
    for _ in 0..2 {
        stats = w.step(&[]);
    }
    // The substeps the world took for this car's last tick.
    let substeps = stats.substeps / stats.deforming_cars.max(1);
    let sim = w.params().sim;
    let h = sim.dt / substeps as f32;
    let deform = w.deformable(car).unwrap().clone();
    let mut g = c.benchmark_group("substep");
    g.bench_function(
        format!("element_pass_n60_{}_elements", deform.tets().len()),
        |b| {
            b.iter_batched_ref(
                || deform.clone(),
                |d| d.solve(black_box(h), &sim),
                BatchSize::SmallInput,
            )
        },
    );
    g.finish();
    println!("a crashing car at N = 60 takes {substeps} substeps per tick");
}

criterion_group!(benches, bench_world);
criterion_main!(benches);
