//! Experiment `scaling`: what the server and the clients pay as the scene
//! grows.
//!
//! World: `n` cars on a grid (lanes 6 m apart, rows 15 m apart), each
//! driving at 50 km/h into its own wall 0.5 m ahead (crashing), or the same
//! grid parked until every car sleeps (sleeping). Cost per car per tick: the
//! wall time of `World::step` over 10 impact ticks from the first contact
//! (crashing) or 60 ticks (sleeping), divided by ticks and cars. The
//! parallel speed-up: the largest crashing scene on one thread and on all
//! cores, alternately three times each, best of each.
//!
//! Skinning: the car subdivided (`RenderMesh::subdivided_to`) to about 10k
//! to 900k vertices (a subdivision level that overshoots a target by more
//! than 10 % is truncated to its first `target` vertices and the triangles
//! among them: the cost per vertex is what is measured), 60 control points,
//! k = 8, alpha = 4. Full rebuild (one thread and all cores), with and
//! without normals, and an incremental one after a 3-point dent (positions,
//! and positions with normals), each warm, best of 7. The full rebuild on
//! one thread is timed against two bandwidth references for exactly the
//! bytes it reads and writes (`Skinner::kernel_bytes_per_vertex`: packed
//! weights and rest position read, position written, 48 B per vertex for
//! k = 8): a warm memcpy of half of them (reads half, writes half) and a
//! STREAM triad over three arrays of a third each. The three are
//! interleaved, one of each per round over 25 rounds, so that all see the
//! same machine; the summary gives the best of each and the median of the
//! per-round kernel-over-copy ratios.

use std::hint::black_box;
use std::sync::Arc;

use crumple_shared::mesh::{MeshLimits, RenderMesh};
use crumple_shared::quant::QDisp;
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use crumple_shared::world::{CarId, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;
use serde_json::{json, Value};

use crate::chart::{self, Axes, Plot, Series, Style};
use crate::output::{self, f, round, Csv, Table};
use crate::timing::{best_of, timed};
use crate::{car, progress, LabError, RunOptions};

const IMPACT_TICKS: u32 = 10;
const SLEEP_TICKS: u32 = 60;
/// Rounds of the one-thread against all-threads comparison.
const PAR_ROUNDS: u32 = 3;

/// World cost of `n` cars on `threads` threads: µs per car per tick (wall).
fn world_cost(
    model: &Arc<CarModel>,
    n: usize,
    crashing: bool,
    threads: usize,
) -> Result<f64, LabError> {
    let mut w = World::new(WorldParams::default())?;
    w.set_threads(threads);
    let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
    let mut cars: Vec<CarId> = Vec::with_capacity(n);
    for i in 0..n {
        let (row, col) = (i / cols, i % cols);
        let pos = Vec3::new(row as f32 * 15.0, 0.0, col as f32 * 6.0);
        if crashing {
            w.add_obstacle(Obstacle::Wall {
                centre: pos + Vec3::new(model.bounds.1.x + 0.5 + 0.5, 0.0, 0.0),
                half_extents: Vec3::new(0.5, 1.5, 2.0),
                yaw: 0.0,
            })?;
        }
        cars.push(w.spawn_car(
            model.clone(),
            Spawn {
                position: pos,
                yaw: 0.0,
                speed_m_s: if crashing { 50.0 / 3.6 } else { 0.0 },
            },
        )?);
    }
    let ticks = if crashing {
        for _ in 0..120 {
            if w.step(&[]).contacts > 0 {
                break;
            }
        }
        IMPACT_TICKS
    } else {
        for _ in 0..1200 {
            w.step(&[]);
            let mut all = true;
            for &c in &cars {
                all &= w.is_asleep(c)?;
            }
            if all {
                break;
            }
        }
        SLEEP_TICKS
    };
    let start = std::time::Instant::now();
    for _ in 0..ticks {
        black_box(w.step(&[]));
    }
    let s = start.elapsed().as_secs_f64();
    Ok(s * 1e6 / (f64::from(ticks) * n as f64))
}

/// The car subdivided to about `target` vertices (see the module docs).
pub fn mesh_with_vertices(base: &RenderMesh, target: usize) -> Result<RenderMesh, LabError> {
    let m = base.subdivided_to(target);
    if m.positions.len() <= target + target / 10 {
        return Ok(m);
    }
    let positions = m.positions[..target].to_vec();
    let triangles: Vec<[u32; 3]> = m
        .triangles
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&v| (v as usize) < target))
        .collect();
    Ok(RenderMesh::new(
        positions,
        triangles,
        &MeshLimits::default(),
    )?)
}

/// A deterministic displacement per control point (LCG), within ±`range` quanta.
fn displacements(n: usize, range: i32) -> Vec<QDisp> {
    let mut s: u64 = 2015;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) as i64 % (2 * i64::from(range) + 1)) as i32 - range
    };
    (0..n).map(|_| QDisp([next(), next(), next()])).collect()
}

/// Skinning figures at one size.
#[derive(Clone, Copy, Debug)]
struct SkinRow {
    vertices: usize,
    bytes_per_vertex: usize,
    full_ms: f64,
    full_threads_ms: f64,
    incremental_ms: f64,
    incremental_vertices: u32,
    incremental_normals_ms: f64,
    incremental_normals: u32,
    full_normals_ms: f64,
    copy_ms: f64,
    triad_ms: f64,
    full_over_copy_median: f64,
}

/// Threads of the multi-threaded full rebuild (the machine's cores).
fn skin_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Best of `REPS` runs after one warm-up run (pages touched, caches and
/// branch predictors warm).
const REPS: u32 = 7;

/// Rounds of the interleaved full-kernel and bandwidth timing: each round
/// times one copy, one kernel run and one triad, so all three see the same
/// machine (a shared host's load changes from second to second).
const ROUNDS: usize = 25;

fn warm_best(mut f: impl FnMut()) -> f64 {
    f();
    best_of(REPS, f)
}

/// The memory-bandwidth references for a kernel that moves `bytes` in
/// total (reads plus writes): a copy of `bytes / 2` (reads half, writes
/// half) and a STREAM triad `a = b + s·c` over three `f64` arrays of
/// `bytes / 3` each. Buffers are filled when made.
struct Bandwidth {
    src: Vec<u8>,
    dst: Vec<u8>,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
}

impl Bandwidth {
    fn new(bytes: usize) -> Self {
        let len = bytes / 3 / size_of::<f64>();
        Self {
            src: vec![1; bytes / 2],
            dst: vec![2; bytes / 2],
            a: vec![0.0; len],
            b: vec![1.0; len],
            c: vec![2.0; len],
        }
    }

    fn copy(&mut self) {
        self.dst.copy_from_slice(black_box(&self.src));
        black_box(&self.dst);
    }

    fn triad(&mut self) {
        let s = black_box(3.0f64);
        for ((a, b), c) in self.a.iter_mut().zip(&self.b).zip(&self.c) {
            *a = b + s * c;
        }
        black_box(&self.a);
    }
}

/// The full kernel against its bandwidth references, interleaved (see
/// [`ROUNDS`]): best copy, best kernel, best triad (seconds) and the
/// median over rounds of the kernel's time over the copy's.
fn full_against_bandwidth(s: &mut Skinner, disp: &[QDisp], bytes: usize) -> (f64, f64, f64, f64) {
    let mut bw = Bandwidth::new(bytes);
    let mut full = || {
        let _ = s.rebuild_full(black_box(disp));
    };
    bw.copy();
    full();
    bw.triad();
    let mut rounds: Vec<[f64; 3]> = (0..ROUNDS)
        .map(|_| {
            let ((), copy) = timed(|| bw.copy());
            let ((), kernel) = timed(&mut full);
            let ((), triad) = timed(|| bw.triad());
            [copy, kernel, triad]
        })
        .collect();
    let best = |j: usize| rounds.iter().map(|r| r[j]).fold(f64::INFINITY, f64::min);
    let (copy, kernel, triad) = (best(0), best(1), best(2));
    rounds.sort_by(|x, y| (x[1] / x[0]).total_cmp(&(y[1] / y[0])));
    let median = rounds.get(ROUNDS / 2).map_or(f64::NAN, |r| r[1] / r[0]);
    (copy, kernel, triad, median)
}

fn skin_row(mesh: &RenderMesh, control: &[Vec3]) -> Result<SkinRow, LabError> {
    let w = SkinWeights::compute(control, &mesh.positions, &SkinParams::default())?;
    let nv = mesh.positions.len();
    let mut with_normals = Skinner::new(mesh, w.clone())?;
    let mut s = Skinner::positions_only(mesh, w)?;
    let bpv = s.kernel_bytes_per_vertex();
    let disp = displacements(control.len(), 2000);
    let (copy, full, triad, full_over_copy_median) =
        full_against_bandwidth(&mut s, &disp, bpv * nv);
    let threads = skin_threads();
    let full_threads = warm_best(|| {
        let _ = s.rebuild_full_threaded(black_box(&disp), threads);
    });
    let mut dented = disp.clone();
    for i in [0usize, 1, 5] {
        if let Some(d) = dented.get_mut(i) {
            d.0[0] += 800;
            d.0[2] += 1200;
        }
    }
    let mut stats = s.update(&dented)?;
    let mut flip = false;
    let inc = best_of(REPS, || {
        flip = !flip;
        if let Ok(st) = s.update(black_box(if flip { &disp } else { &dented })) {
            stats = st;
        }
    });
    let full_normals = warm_best(|| {
        let _ = with_normals.rebuild_full(black_box(&disp));
    });
    let mut nstats = with_normals.update(&dented)?;
    let mut flip = false;
    let inc_normals = best_of(REPS, || {
        flip = !flip;
        if let Ok(st) = with_normals.update(black_box(if flip { &disp } else { &dented })) {
            nstats = st;
        }
    });
    Ok(SkinRow {
        vertices: nv,
        bytes_per_vertex: bpv,
        full_ms: full * 1e3,
        full_threads_ms: full_threads * 1e3,
        incremental_ms: inc * 1e3,
        incremental_vertices: stats.vertices_moved,
        incremental_normals_ms: inc_normals * 1e3,
        incremental_normals: nstats.normals_recomputed,
        full_normals_ms: full_normals * 1e3,
        copy_ms: copy * 1e3,
        triad_ms: triad * 1e3,
        full_over_copy_median,
    })
}

/// Runs the experiment and returns its summary.
pub fn run(opts: &RunOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let car = car::load_run(opts)?;
    let counts: Vec<usize> = if opts.quick {
        vec![1, 10, 50]
    } else {
        vec![1, 10, 100, 500, 1000, 2000]
    };
    let sizes: Vec<usize> = if opts.quick {
        vec![10_000, 900_000]
    } else {
        vec![10_000, 30_000, 100_000, 300_000, 900_000]
    };
    let pb = progress::bar((2 * counts.len() + sizes.len()) as u64, "scaling");
    let model = Arc::new(CarModel::new(&car.mesh, 60, 1270.0)?);

    let mut wcsv = Csv::new(&[
        "cars",
        "crashing_us_per_car_tick",
        "sleeping_us_per_car_tick",
    ]);
    let mut world_rows = Vec::new();
    for &n in &counts {
        let crash = world_cost(&model, n, true, 1)?;
        pb.inc(1);
        let sleep = world_cost(&model, n, false, 1)?;
        pb.inc(1);
        wcsv.row(&[n.to_string(), f(crash), f(sleep)]);
        world_rows.push((n, crash, sleep));
    }
    wcsv.write(&opts.out, "scaling_world.csv")?;
    // Every core: the largest crashing scene on 1 and on all threads,
    // alternating over PAR_ROUNDS rounds, best of each (both see the same
    // machine, as the skinning references do).
    let threads = skin_threads();
    let n_par = counts.last().copied().unwrap_or(1);
    let (mut par_1, mut par_n) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..PAR_ROUNDS {
        par_1 = par_1.min(world_cost(&model, n_par, true, 1)?);
        par_n = par_n.min(world_cost(&model, n_par, true, threads)?);
    }

    let mut scsv = Csv::new(&[
        "vertices",
        "kernel_bytes_per_vertex",
        "full_ms",
        "incremental_ms",
        "incremental_vertices",
        "copy_same_bytes_ms",
        "triad_same_bytes_ms",
        "full_over_copy",
        "full_threads_ms",
        "full_normals_ms",
        "incremental_normals_ms",
        "incremental_normals",
    ]);
    let mut skin_rows = Vec::new();
    for &target in &sizes {
        let mesh = mesh_with_vertices(&car.mesh, target)?;
        let row = skin_row(&mesh, &model.control.rest)?;
        scsv.row(&[
            row.vertices.to_string(),
            row.bytes_per_vertex.to_string(),
            f(row.full_ms),
            f(row.incremental_ms),
            row.incremental_vertices.to_string(),
            f(row.copy_ms),
            f(row.triad_ms),
            f(row.full_ms / row.copy_ms),
            f(row.full_threads_ms),
            f(row.full_normals_ms),
            f(row.incremental_normals_ms),
            row.incremental_normals.to_string(),
        ]);
        skin_rows.push(row);
        pb.inc(1);
    }
    pb.finish_and_clear();
    scsv.write(&opts.out, "scaling_skin.csv")?;

    draw_charts(
        &opts.out,
        &car.name,
        &world_rows,
        &skin_rows
            .iter()
            .map(|r| SkinPoint {
                vertices: r.vertices as f64,
                full_ms: r.full_ms,
                incremental_ms: r.incremental_ms,
                copy_ms: r.copy_ms,
            })
            .collect::<Vec<_>>(),
    )?;

    let (n_max, crash_max, sleep_max) = world_rows
        .last()
        .copied()
        .ok_or_else(|| LabError::Empty("no world rows".into()))?;
    let big = skin_rows
        .iter()
        .min_by_key(|r| r.vertices.abs_diff(900_000))
        .copied()
        .ok_or_else(|| LabError::Empty("no skin rows".into()))?;
    Ok(json!({
        "experiment": "scaling",
        "mesh": car.name,
        "quick": opts.quick,
        "world": world_rows.iter().map(|r| json!({"cars": r.0, "crashing_us_per_car_tick": round(r.1, 2), "sleeping_us_per_car_tick": round(r.2, 3)})).collect::<Vec<_>>(),
        "crashing_cars_per_core_60hz": round(1e6 / 60.0 / crash_max, 1),
        "sleeping_to_crashing_cost_ratio": round(sleep_max / crash_max, 5),
        "at_cars": n_max,
        "parallel_threads": threads,
        "parallel_crashing_us_per_car_tick_1_thread": round(par_1, 2),
        "parallel_crashing_us_per_car_tick_all_threads": round(par_n, 2),
        "parallel_speedup": round(par_1 / par_n, 2),
        "skin": skin_rows.iter().map(|r| json!({
            "vertices": r.vertices,
            "full_ms": round(r.full_ms, 3),
            "incremental_ms": round(r.incremental_ms, 3),
            "incremental_vertices": r.incremental_vertices,
            "copy_ms": round(r.copy_ms, 3),
            "triad_ms": round(r.triad_ms, 3),
            "full_threads_ms": round(r.full_threads_ms, 3),
            "full_normals_ms": round(r.full_normals_ms, 3),
            "incremental_normals_ms": round(r.incremental_normals_ms, 3),
            "incremental_normals": r.incremental_normals,
        })).collect::<Vec<_>>(),
        "skin_vertices_900k": big.vertices,
        "skin_kernel_bytes_per_vertex": big.bytes_per_vertex,
        "skin_full_900k_ms": round(big.full_ms, 3),
        "skin_incremental_900k_ms": round(big.incremental_ms, 3),
        "skin_copy_900k_ms": round(big.copy_ms, 3),
        "skin_triad_900k_ms": round(big.triad_ms, 3),
        "skin_ratio_to_bandwidth_900k": round(big.full_ms / big.copy_ms, 2),
        "skin_ratio_to_bandwidth_900k_median": round(big.full_over_copy_median, 2),
        "skin_ratio_to_triad_900k": round(big.full_ms / big.triad_ms, 2),
        "skin_threads": skin_threads(),
        "skin_full_threads_900k_ms": round(big.full_threads_ms, 3),
        "skin_full_normals_900k_ms": round(big.full_normals_ms, 3),
        "skin_incremental_normals_900k_ms": round(big.incremental_normals_ms, 3),
        "skin_incremental_900k_vertices": big.incremental_vertices,
    }))
}

/// One skinning size as the chart shows it (a row of `scaling_skin.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkinPoint {
    /// Render vertices.
    pub vertices: f64,
    /// Full rebuild, ms.
    pub full_ms: f64,
    /// Incremental rebuild after a 3-point dent, ms.
    pub incremental_ms: f64,
    /// Warm copy of the kernel's bytes, ms.
    pub copy_ms: f64,
}

/// The rows of a `scaling_world.csv`: `(cars, crashing µs, sleeping µs)`.
pub fn world_rows(t: &Table) -> Result<Vec<(usize, f64, f64)>, LabError> {
    (0..t.len())
        .map(|i| {
            Ok((
                t.num(i, "cars")? as usize,
                t.num(i, "crashing_us_per_car_tick")?,
                t.num(i, "sleeping_us_per_car_tick")?,
            ))
        })
        .collect()
}

/// The rows of a `scaling_skin.csv`.
pub fn skin_points(t: &Table) -> Result<Vec<SkinPoint>, LabError> {
    (0..t.len())
        .map(|i| {
            Ok(SkinPoint {
                vertices: t.num(i, "vertices")?,
                full_ms: t.num(i, "full_ms")?,
                incremental_ms: t.num(i, "incremental_ms")?,
                copy_ms: t.num(i, "copy_same_bytes_ms")?,
            })
        })
        .collect()
}

/// The world chart: µs per car per tick against cars, crashing and asleep.
pub fn world_plot(car: &str, rows: &[(usize, f64, f64)]) -> Plot {
    Plot::new(
        Axes {
            title: format!("World tick cost per car ({car}, N = 60, XPBD 4 substeps)"),
            x_label: "cars in the world (log)".into(),
            y_label: "world step per car per tick, µs (log)".into(),
            log_x: true,
            log_y: true,
        },
        vec![
            Series {
                label: "crashing into walls".into(),
                points: rows.iter().map(|r| (r.0 as f64, r.1)).collect(),
                style: Style::Line,
            },
            Series {
                label: "asleep".into(),
                points: rows.iter().map(|r| (r.0 as f64, r.2)).collect(),
                style: Style::Line,
            },
        ],
    )
}

/// The skinning chart: ms per rebuild against render vertices, with the
/// copy of the same bytes as the memory-bandwidth floor.
pub fn skin_plot(car: &str, rows: &[SkinPoint]) -> Plot {
    let pts = |g: fn(&SkinPoint) -> f64| rows.iter().map(|r| (r.vertices, g(r))).collect();
    Plot::new(
        Axes {
            title: format!("Skinning cost vs vertices ({car} subdivided, 60 points, k = 8)"),
            x_label: "render vertices (log)".into(),
            y_label: "time per rebuild, ms (log)".into(),
            log_x: true,
            log_y: true,
        },
        vec![
            Series {
                label: "full rebuild (positions)".into(),
                points: pts(|r| r.full_ms),
                style: Style::Line,
            },
            Series {
                label: "incremental, 3-point dent".into(),
                points: pts(|r| r.incremental_ms),
                style: Style::Line,
            },
            Series {
                label: "memcpy of the kernel's bytes (bandwidth floor)".into(),
                points: pts(|r| r.copy_ms),
                style: Style::Dashed,
            },
        ],
    )
}

/// Writes `dir/scaling_world.svg` and `dir/scaling_skin.svg`.
pub fn draw_charts(
    dir: &std::path::Path,
    car: &str,
    world: &[(usize, f64, f64)],
    skin: &[SkinPoint],
) -> Result<(), LabError> {
    chart::xy(&dir.join("scaling_world.svg"), &world_plot(car, world))?;
    chart::xy(&dir.join("scaling_skin.svg"), &skin_plot(car, skin))
}
