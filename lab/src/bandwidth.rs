//! `bandwidth`: downstream bits per client per second against the number of
//! cars and the crash rate, for damage and transforms separately, against
//! the naive baselines computed in the same run (every control point as f32
//! every tick; the full high-detail mesh every tick) and Rigs of Rods'
//! published ~100 kbit/s per car.
//!
//! The server's real replication code ([`crumple_shared::session`]) runs for
//! one receiver over the simulated link in virtual time, so the figures are
//! exact byte counts of what the server hands to QUIC (QUIC's own headers
//! not included; the bot report of `crumple-client` measures those too).
//! Cars stand in a row, each facing its own wall; in the crashing runs they
//! charge it at full throttle and reverse a set distance after each impact
//! (the distance sets the crash rate).

use std::sync::Arc;

use crumple_shared::session::{SessionParams, SessionStats, SharedDeltas};
use crumple_shared::world::{CarId, CarInput, CarModel};
use serde_json::{json, Value};

use crate::chart::{self, Axes, Plot, Series, Style};
use crate::link::Link;
use crate::output::{f, round, Csv, Table};
use crate::wall_row::{self, Chargers};
use crate::{car, progress, LabError, RunOptions};

const TICK_HZ: f64 = 60.0;

/// The per-run figures, in the order of the CSV, the JSON `runs` and the
/// RESULTS.md table.
pub const RUN_COLUMNS: [&str; 6] = [
    "cars",
    "reverse_m",
    "impacts_per_car_s",
    "damage_bits_per_car_s",
    "transform_bits_per_car_s",
    "keyframe_bits_per_car_s",
];
const CONTROL_POINTS: u32 = 60;

/// Figures of one run.
struct RunFigures {
    cars: u32,
    reverse_m: Option<f32>,
    impacts_per_car_s: f64,
    damage_bits_per_car_s: f64,
    transform_bits_per_car_s: f64,
    keyframe_bits_per_car_s: f64,
    /// Damage and transform datagrams to the client, bits a second.
    client_bits_s: f64,
    converged: bool,
    /// From braking to the client holding the server's damage, s.
    brake_to_converged_s: Option<f64>,
    /// A client joining at the end: keyframe bytes it was sent, per damaged
    /// car (`None`: no car was damaged).
    late_keyframe_bytes_per_damaged_car: Option<f64>,
}

/// `reverse_m`: `None` drives back and forth without crashing; `Some(d)`
/// charges the wall and reverses `d` metres behind the start after each hit.
fn run(
    model: &Arc<CarModel>,
    cars: u32,
    reverse_m: Option<f32>,
    seconds: f64,
    params: SessionParams,
) -> Result<RunFigures, LabError> {
    let mut world = wall_row::build(model, cars)?;
    let mut link = Link::new(0, params, 0.0);
    let mut deltas = SharedDeltas::new();
    let mut chargers = reverse_m.map(|back| Chargers::new(cars, back, false));
    let warm = 60u64;
    let ticks = (seconds * TICK_HZ) as u64;
    let mut before = SessionStats::default();
    let mut impacts_before = 0;
    for tick in 0..warm + ticks {
        if tick == warm {
            before = *link.server.stats();
            impacts_before = chargers.as_ref().map_or(0, |c| c.impacts);
        }
        let inputs = match &mut chargers {
            Some(c) => c.inputs(&world)?,
            // Back and forth, 2 s each way, never reaching the wall.
            None => {
                let throttle = if (tick / 120) % 2 == 0 { -0.6 } else { 0.6 };
                let input = CarInput {
                    throttle,
                    ..CarInput::default()
                };
                (0..cars).map(|i| (CarId(i), input)).collect()
            }
        };
        world.step(&inputs);
        link.exchange(&world, &mut deltas, tick * 1000 / 60);
    }
    let after = *link.server.stats();
    // Brake (not measured) until no damage has changed for half a second,
    // so that convergence is checked at rest, not in the middle of a crash.
    let brake: Vec<_> = (0..cars).map(|i| (CarId(i), CarInput::BRAKE)).collect();
    // Then until the client holds it (a budget that binds delays it).
    let mut quiet = 0;
    let mut converge_ticks = None;
    for tick in warm + ticks..warm + ticks + 1200 {
        let changed = world.step(&brake).changed_points;
        link.exchange(&world, &mut deltas, tick * 1000 / 60);
        quiet = if changed == 0 { quiet + 1 } else { 0 };
        if quiet >= 30 && link.converged(&world) {
            converge_ticks = Some(tick + 1 - warm - ticks);
            break;
        }
    }
    // A late joiner, now: what its keyframes cost per damaged car.
    let mut late = Link::new(cars + 1, params, 0.0);
    let end = warm + ticks + 1200;
    for tick in end..end + 120 {
        world.step(&brake);
        late.exchange(&world, &mut deltas, tick * 1000 / 60);
        if late.converged(&world) {
            break;
        }
    }
    let damaged = (0..cars)
        .filter(|&i| {
            world
                .damage(CarId(i))
                .is_ok_and(|d| d.points().iter().any(|p| *p != Default::default()))
        })
        .count();
    let late_keyframe_bytes_per_damaged_car = (damaged > 0 && late.converged(&world))
        .then(|| late.server.stats().keyframe_bytes as f64 / damaged as f64);
    let per_car_s = |b: u64| b as f64 * 8.0 / f64::from(cars) / seconds;
    Ok(RunFigures {
        cars,
        reverse_m,
        impacts_per_car_s: (chargers.map_or(0, |c| c.impacts) - impacts_before) as f64
            / f64::from(cars)
            / seconds,
        damage_bits_per_car_s: per_car_s(after.damage_bytes - before.damage_bytes),
        transform_bits_per_car_s: per_car_s(after.transform_bytes - before.transform_bytes),
        keyframe_bits_per_car_s: per_car_s(after.keyframe_bytes - before.keyframe_bytes),
        client_bits_s: (after.damage_bytes + after.transform_bytes
            - before.damage_bytes
            - before.transform_bytes) as f64
            * 8.0
            / seconds,
        converged: link.converged(&world),
        brake_to_converged_s: converge_ticks.map(|t| t as f64 / TICK_HZ),
        late_keyframe_bytes_per_damaged_car,
    })
}

/// Runs the experiment.
pub fn run_experiment(opts: &RunOptions) -> Result<Value, LabError> {
    crate::output::ensure_dir(&opts.out)?;
    let car = car::load_run(opts)?;
    let model = Arc::new(CarModel::new(&car.mesh, CONTROL_POINTS, 1270.0)?);
    let (cars, reverses, seconds): (&[u32], &[Option<f32>], f64) = if opts.quick {
        (&[1, 4], &[None, Some(2.0)], 8.0)
    } else {
        (&[1, 4, 16], &[None, Some(16.0), Some(8.0), Some(4.0)], 12.0)
    };
    let pb = progress::bar((cars.len() * reverses.len()) as u64, "bandwidth");
    let mut figures = Vec::new();
    for &n in cars {
        for &r in reverses {
            figures.push(run(&model, n, r, seconds, SessionParams::default())?);
            pb.inc(1);
        }
    }
    // The budget: 64 cars charging their walls, all seen by one client
    // whose budget is a quarter of the default, so that it binds.
    let budget = SessionParams {
        budget_bytes_per_s: 64_000 / 8,
        ..SessionParams::default()
    };
    let seconds_64 = if opts.quick { 10.0 } else { 16.0 };
    let budget_run = run(&model, 64, Some(4.0), seconds_64, budget)?;
    pb.finish_and_clear();
    let points = f64::from(CONTROL_POINTS);
    let vertices = car.mesh.positions.len() as f64;
    let all_points_f32 = points * 96.0 * TICK_HZ;
    let full_mesh = vertices * 96.0 * TICK_HZ;
    let header: Vec<&str> = RUN_COLUMNS
        .iter()
        .copied()
        .chain([
            "baseline_all_points_f32_bits_per_car_s",
            "baseline_full_mesh_bits_per_car_s",
            "converged",
        ])
        .collect();
    let mut csv = Csv::new(&header);
    for r in &figures {
        csv.row(&[
            r.cars.to_string(),
            r.reverse_m.map_or("none".into(), |d| d.to_string()),
            f(r.impacts_per_car_s),
            f(r.damage_bits_per_car_s),
            f(r.transform_bits_per_car_s),
            f(r.keyframe_bits_per_car_s),
            f(all_points_f32),
            f(full_mesh),
            r.converged.to_string(),
        ]);
    }
    csv.write(&opts.out, "bandwidth.csv")?;
    let rows: Vec<ChartRow> = figures
        .iter()
        .map(|r| ChartRow {
            cars: f64::from(r.cars),
            reverse_m: r.reverse_m.map(f64::from),
            damage_bits_per_car_s: r.damage_bits_per_car_s,
            transform_bits_per_car_s: r.transform_bits_per_car_s,
            all_points_f32_bits_per_car_s: all_points_f32,
            full_mesh_bits_per_car_s: full_mesh,
        })
        .collect();
    draw_chart(&opts.out, &car.name, &rows)?;
    // The headline: the most frequent crashing in the largest scene.
    let crashing = figures
        .iter()
        .filter(|r| r.reverse_m.is_some())
        .max_by(|a, b| {
            (a.cars, a.impacts_per_car_s)
                .partial_cmp(&(b.cars, b.impacts_per_car_s))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
    let driving = figures.iter().find(|r| r.reverse_m.is_none());
    Ok(json!({
        "experiment": "bandwidth",
        "mesh": car.name,
        "quick": opts.quick,
        "control_points": CONTROL_POINTS,
        "damage_bits_per_crashing_car_s": crashing.map(|r| round(r.damage_bits_per_car_s, 1)),
        "impacts_per_crashing_car_s": crashing.map(|r| round(r.impacts_per_car_s, 3)),
        "damage_bits_per_impact": crashing.map(|r| round(r.damage_bits_per_car_s / r.impacts_per_car_s.max(1e-9), 0)),
        "driving_damage_bits_per_car_s": driving.map(|r| round(r.damage_bits_per_car_s, 1)),
        "late_joiner_keyframe_bytes_per_damaged_car": crashing
            .and_then(|r| r.late_keyframe_bytes_per_damaged_car)
            .map(|b| round(b, 0)),
        "transform_bits_per_moving_car_s": driving.map(|r| round(r.transform_bits_per_car_s, 1)),
        "baseline_all_points_f32_bits_per_car_s": all_points_f32,
        "baseline_full_mesh_bits_per_car_s": full_mesh,
        "all_converged": figures.iter().all(|r| r.converged) && budget_run.converged,
        "budget_64_crashing_cars": json!({
            "budget_bits_s": f64::from(budget.budget_bytes_per_s) * 8.0,
            "seconds": seconds_64,
            "client_bits_s": round(budget_run.client_bits_s, 0),
            "impacts_per_car_s": round(budget_run.impacts_per_car_s, 3),
            "damage_bits_per_car_s": round(budget_run.damage_bits_per_car_s, 1),
            "transform_bits_per_car_s": round(budget_run.transform_bits_per_car_s, 1),
            "converged_after_braking": budget_run.converged,
            "brake_to_converged_s": budget_run.brake_to_converged_s.map(|s| round(s, 2)),
        }),
        "runs": figures.iter().map(|r| json!({
            "cars": r.cars,
            "reverse_m": r.reverse_m,
            "impacts_per_car_s": round(r.impacts_per_car_s, 3),
            "damage_bits_per_car_s": round(r.damage_bits_per_car_s, 1),
            "transform_bits_per_car_s": round(r.transform_bits_per_car_s, 1),
            "keyframe_bits_per_car_s": round(r.keyframe_bits_per_car_s, 1),
            "converged": r.converged,
        })).collect::<Vec<_>>(),
    }))
}

/// Rigs of Rods' downstream per car, bits/s (every node, 10 Hz, half floats).
pub const RIGS_OF_RODS_BITS_PER_CAR_S: f64 = 100_000.0;

/// One run as the chart shows it (a row of `bandwidth.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct ChartRow {
    /// Cars in the scene.
    pub cars: f64,
    /// Metres backed off between impacts (`None`: driving, no crash).
    pub reverse_m: Option<f64>,
    /// Damage bits per car per second.
    pub damage_bits_per_car_s: f64,
    /// Transform bits per car per second.
    pub transform_bits_per_car_s: f64,
    /// Baseline: every control point as f32 at 60 Hz, bits per car per second.
    pub all_points_f32_bits_per_car_s: f64,
    /// Baseline: the full mesh at 60 Hz, bits per car per second.
    pub full_mesh_bits_per_car_s: f64,
}

/// The rows of a `bandwidth.csv`.
pub fn chart_rows(t: &Table) -> Result<Vec<ChartRow>, LabError> {
    (0..t.len())
        .map(|i| {
            let rev = t.text(i, "reverse_m")?;
            Ok(ChartRow {
                cars: t.num(i, "cars")?,
                reverse_m: if rev == "none" {
                    None
                } else {
                    Some(t.num(i, "reverse_m")?)
                },
                damage_bits_per_car_s: t.num(i, "damage_bits_per_car_s")?,
                transform_bits_per_car_s: t.num(i, "transform_bits_per_car_s")?,
                all_points_f32_bits_per_car_s: t
                    .num(i, "baseline_all_points_f32_bits_per_car_s")?,
                full_mesh_bits_per_car_s: t.num(i, "baseline_full_mesh_bits_per_car_s")?,
            })
        })
        .collect()
}

/// The bandwidth chart: bits per second to one client against cars, per
/// crash rate (damage + transforms), against the naive baselines.
pub fn plot(car: &str, rows: &[ChartRow]) -> Plot {
    let mut reverses: Vec<Option<f64>> = Vec::new();
    let mut cars: Vec<f64> = Vec::new();
    for r in rows {
        if !reverses.contains(&r.reverse_m) {
            reverses.push(r.reverse_m);
        }
        if !cars.contains(&r.cars) {
            cars.push(r.cars);
        }
    }
    cars.sort_by(f64::total_cmp);
    let mut series: Vec<Series> = reverses
        .iter()
        .map(|&rev| Series {
            label: match rev {
                None => "crumple, driving (no crash)".into(),
                Some(d) => format!("crumple, crashing (reverse {d} m between impacts)"),
            },
            points: rows
                .iter()
                .filter(|r| r.reverse_m == rev)
                .map(|r| {
                    let per_car = r.damage_bits_per_car_s + r.transform_bits_per_car_s;
                    (r.cars, (per_car * r.cars).max(1.0))
                })
                .collect(),
            style: Style::Line,
        })
        .collect();
    let first = rows.first();
    for (label, per_car) in [
        (
            "baseline: every control point as f32, 60 Hz",
            first.map(|r| r.all_points_f32_bits_per_car_s),
        ),
        (
            "baseline: full mesh, 60 Hz",
            first.map(|r| r.full_mesh_bits_per_car_s),
        ),
        (
            "Rigs of Rods (~100 kbit/s per car)",
            Some(RIGS_OF_RODS_BITS_PER_CAR_S),
        ),
    ] {
        let Some(per_car) = per_car else { continue };
        series.push(Series {
            label: label.into(),
            points: cars.iter().map(|&n| (n, per_car * n)).collect(),
            style: Style::Dashed,
        });
    }
    Plot::new(
        Axes {
            title: format!("Downstream bits per client per second ({car})"),
            x_label: "cars in the scene (log)".into(),
            y_label: "bit/s to one client, damage + transforms (log)".into(),
            log_x: true,
            log_y: true,
        },
        series,
    )
}

/// Writes `dir/bandwidth.svg` ([`plot`]).
pub fn draw_chart(dir: &std::path::Path, car: &str, rows: &[ChartRow]) -> Result<(), LabError> {
    chart::xy(&dir.join("bandwidth.svg"), &plot(car, rows))
}
