//! `all` and `report`: runs every experiment into one docs folder and writes
//! `RESULTS.md` (the figure table) from their `summary.json` files.
//!
//! Layout: `tradeoff/`, `stability/`, `bandwidth/` on the embedded default
//! car (the car the core's tests and goldens use); `crush/`, `scenes/` and
//! `lod/` over every car (the embedded one and every cached Trigger Rally
//! car); `scaling/` and `real-car/{tradeoff,stability}/` on a real car
//! (Trigger Rally's Cordo WRC from the cache unless `--mesh` names another).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crumple_shared::control::ShellSplit;
use serde_json::{json, Value};

use crate::output::{self, write_summary};
use crate::{
    bandwidth, car, crush, lod, scaling, scenes, serverload, stability, tradeoff, LabError,
    RunOptions,
};

type Experiment = fn(&RunOptions) -> Result<Value, LabError>;

/// Runs every experiment (see the module docs) and writes RESULTS.md.
pub fn all(opts: &RunOptions) -> Result<Value, LabError> {
    output::ensure_dir(&opts.out)?;
    let real = match &opts.mesh {
        Some(m) => m.clone(),
        None => car::reference_car_path()?,
    };
    fn crush_default(o: &RunOptions) -> Result<Value, LabError> {
        crush::run(o, ShellSplit::default())
    }
    fn scenes_default(o: &RunOptions) -> Result<Value, LabError> {
        scenes::run(o, ShellSplit::default())
    }
    fn lod_default(o: &RunOptions) -> Result<Value, LabError> {
        lod::run(o, &lod::DEFAULT_BUDGETS_MM)
    }
    let jobs: [(&str, Option<PathBuf>, Experiment); 10] = [
        ("tradeoff", None, tradeoff::run),
        ("stability", None, stability::run),
        ("crush", None, crush_default),
        ("scenes", None, scenes_default),
        ("lod", None, lod_default),
        ("bandwidth", None, bandwidth::run_experiment),
        ("serverload", None, serverload::run),
        ("scaling", Some(real.clone()), scaling::run),
        ("real-car/tradeoff", Some(real.clone()), tradeoff::run),
        ("real-car/stability", Some(real), stability::run),
    ];
    let mut all = serde_json::Map::new();
    for (dir, mesh, run) in jobs {
        eprintln!("crumple-lab all: {dir}");
        let o = RunOptions {
            out: opts.out.join(dir),
            quick: opts.quick,
            mesh,
            overrides: opts.overrides,
        };
        let s = run(&o)?;
        write_summary(&o.out, &s)?;
        all.insert(dir.into(), s);
    }
    write(&opts.out)?;
    Ok(Value::Object(all))
}

fn read(dir: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}

fn get<'a>(v: &'a Value, path: &str) -> &'a Value {
    path.split('.').fold(v, |v, k| match k.parse::<usize>() {
        Ok(i) => &v[i],
        Err(_) => &v[k],
    })
}

fn show(v: &Value) -> String {
    match v {
        Value::Null => "—".into(),
        Value::String(s) => s.clone(),
        Value::Number(n) => n.to_string(),
        other => other.to_string(),
    }
}

fn machine() -> (String, String) {
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get().to_string())
        .unwrap_or_else(|_| "?".into());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    (cpus, model)
}

/// The cells of a table row: `v`'s value at each key, shown.
fn cells_of(v: &Value, keys: &[&str]) -> Vec<String> {
    keys.iter().map(|k| show(&v[*k])).collect()
}

fn row(md: &mut String, cells: &[String]) {
    let _ = writeln!(md, "| {} |", cells.join(" | "));
}

/// The reading guide printed under a chart: what the axes are, what is
/// good, where the default is (figures from the experiment's summary `s`).
pub fn guide(chart: &str, s: &Value) -> String {
    let v = |k: &str| show(get(s, k));
    let fixed = |k: &str, digits: usize| {
        get(s, k)
            .as_f64()
            .map_or_else(|| "—".to_string(), |x| format!("{x:.digits$}"))
    };
    match chart {
        "tradeoff" => {
            let cheapest = get(s, "cheapest_within_budget");
            let within = if cheapest.is_null() {
                "no configuration of the sweep is under it yet".to_string()
            } else {
                format!(
                    "the cheapest configuration under it is N = {}, {} substeps ({:.1} mm, {:.0} µs)",
                    show(&cheapest["control_points"]),
                    show(&cheapest["substeps"]),
                    cheapest["rms_mm"].as_f64().unwrap_or(f64::NAN),
                    cheapest["cost_us"].as_f64().unwrap_or(f64::NAN)
                )
            };
            format!(
                "*Reading the chart.* Each dot is one configuration (colour: control points N; \
                 solver, substeps and skin settings vary within a colour). x: what it costs per \
                 car per tick, simulation plus skin rebuilds, µs (log); y: the RMS distance of its \
                 skinned mesh from the converged reference's, mm (log). Lower is more accurate, \
                 left is cheaper: the purple line (the Pareto front) joins the configurations \
                 that nothing beats on both. The red dashed line is the error budget, {} mm \
                 (`tradeoff::ERROR_BUDGET_MM`): a configuration below it is good enough; {within}. \
                 The yellow diamond is the default the server runs (N = 60, XPBD, 4 substeps, \
                 alpha 4, k 8): {} mm at {} µs.",
                get(s, "error_budget_mm")
                    .as_f64()
                    .map_or_else(|| "—".into(), crate::chart::format_tick),
                fixed("default_rms_mm", 1),
                fixed("default_cost_us", 0)
            )
        }
        "stability" => "*Reading the charts.* One heat map per method. Rows: the cases \
             (every material's stiffness scaled, and the impact speed); columns: the tick dt, \
             from 1/2000 s to 1/15 s. Green: the run stayed finite, within its deviation \
             bound and gained at most 10 % energy; orange, purple, red: it failed (energy, \
             deviation, NaN/Inf). Each cell also gives ωdt, the stiffest mode's frequency \
             times dt. A method is fit for the server when the dt 1/60 column (its tick) \
             and everything left of it are green in every row."
            .into(),
        "crush" => "*Reading the chart.* One line per car: x the residual (permanent) crush C \
             after hitting the rigid wall, m; y the impact speed V, km/h, from 5 to 100 km/h \
             (axes as in Campbell's plots, where a straight line is `V = b0 + b1 C`: b0 the \
             speed that leaves no crush, b1 the slope, a stiffness, given per car in the legend). Cars \
             whose curves are within 2 mm of each other at every speed (the same body in \
             several Trigger Rally variants) are one line. Good: every line rises steadily and \
             crosses the dashed 56 km/h segment, the target of 0.35-0.75 m. The default car \
             is the first line."
            .into(),
        "crush_lod" => "*Reading the chart.* One line per car (cars within 2 mm of each other at \
             every N are one line): x the control points N of the level of detail (log), y the \
             residual crush after the 56 km/h wall crash, m. The markers at N = 60 are every \
             car's crush with the same 60 points numbered in other orders (the numbering \
             decides how each prism of the shell is split into tetrahedra). Good: flat lines \
             (issue 7 asks for ±5 % across N = 24, 60, 250, 1000) and markers on the lines; the \
             last column of the table above gives each car's range over the sweep."
            .into(),
        "bandwidth" => "*Reading the chart.* x: cars in the scene (log); y: bits per second \
             sent to one client, damage plus transforms, for all cars together (log). Solid \
             lines: crumple's protocol, driving without crashing, and crashing (backing off the \
             given metres between impacts); dashed lines: what sending every control point \
             as f32, the \
             full mesh, or Rigs of Rods' node stream at their rates would cost. Lower is \
             better; the vertical distance to a dashed line is the saving (one decade a \
             factor of 10)."
            .into(),
        "scaling_world" => format!(
            "*Reading the chart.* x: cars in one world (log); y: the world step's wall time \
             per car per tick, µs (log), crashing into walls and asleep. A flat line means \
             the cost grows in proportion to the cars; lower is better. At 60 Hz one core has \
             16,667 µs per tick: at the largest scene that is {} crashing cars per core, and \
             a sleeping car costs {} of a crashing one.",
            v("crashing_cars_per_core_60hz"),
            v("sleeping_to_crashing_cost_ratio")
        ),
        "scaling_skin" => "*Reading the chart.* x: vertices of the render mesh (log); y: time \
             per skin rebuild, ms (log): the full rebuild, the incremental one after a \
             3-point dent (only the vertices those points influence), and, dashed, a warm \
             copy of the bytes the full kernel reads and writes: the memory-bandwidth floor. \
             Lower is better; a full rebuild near the dashed line is limited by memory, not \
             arithmetic."
            .into(),
        _ => String::new(),
    }
}

/// Writes `out/RESULTS.md` from the summaries found under `out`.
pub fn write(out: &Path) -> Result<Value, LabError> {
    let (cpus, model) = machine();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# crumple-lab results\n\n\
         Generated by `scripts/lab-all.sh` (which runs `scripts/fetch-cars.sh`, then \
         `cargo run --release -p crumple-lab -- all --out docs`). Do not edit by hand. \
         The charts are redrawn from the saved tables, without rerunning anything, by \
         `cargo run --release -p crumple-lab -- charts --from docs`, and this file by \
         `... -- report --out docs`.\n\n\
         Machine: {cpus} CPUs (`nproc`), {model}, shared with other work: timings are \
         comparable within one run only.\n\n\
         Cars: *default car* is the embedded one (10,954 vertices); the *real car* is \
         Trigger Rally's Cordo WRC (GPL-2+, fetched at run time, never committed), \
         converted from its +Z up, +Y forward frame and scaled by its `.vehicle` file.\n"
    );
    let mut figures = serde_json::Map::new();
    let sections: [(&str, &str); 10] = [
        ("tradeoff", "Accuracy vs cost (default car)"),
        ("real-car/tradeoff", "Accuracy vs cost (real car)"),
        ("lod", "Level of detail per error budget (every car)"),
        ("stability", "Stability (default car)"),
        ("real-car/stability", "Stability (real car)"),
        ("scaling", "Scaling"),
        ("crush", "Crash targets (every car, one material table)"),
        ("scenes", "The paper's other scenes (every car)"),
        ("bandwidth", "Bandwidth per client (default car)"),
        ("serverload", "Server tick by phase (default car)"),
    ];
    for (dir, title) in sections {
        let Some(s) = read(&out.join(dir)) else {
            continue;
        };
        let _ = writeln!(md, "\n## {title}\n");
        let quick = s["quick"].as_bool().unwrap_or(false);
        if quick {
            let _ = writeln!(md, "*(quick sweep)*\n");
        }
        let _ = writeln!(md, "| figure | value |\n|---|---|");
        let keys: &[&str] = match get(&s, "experiment").as_str() {
            Some("tradeoff") => &[
                "mesh",
                "vertices",
                "configurations",
                "reference.control_points",
                "reference.substeps",
                "reference.convergence_rms_mm",
                "reference.converged",
                "pole_sane",
                "pole_reference_crush_m",
                "default_rms_mm",
                "default_sim_error_mm",
                "default_skin_floor_mm",
                "default_max_mm",
                "default_cost_us",
                "best_rms_mm",
                "skinned_error_falls_with_n",
                "within_1_5x_floor_at_every_n",
                "error_budget_mm",
                "cheapest_within_budget",
            ],
            Some("lod") => &[
                "budgets_mm",
                "reference.control_points",
                "reference.substeps",
            ],
            Some("scenes") => &[
                "cars",
                "cars_meeting_targets",
                "all_meet_targets",
                "cars_passing_per_target",
            ],
            Some("stability") => &[
                "mesh",
                "largest_stable_dt_s.explicit_euler",
                "largest_stable_dt_s.symplectic_euler",
                "largest_stable_dt_s.pbd",
                "largest_stable_dt_s.xpbd",
                "smallest_failing_omega_dt.explicit_euler",
                "smallest_failing_omega_dt.symplectic_euler",
                "smallest_failing_omega_dt.pbd",
                "smallest_failing_omega_dt.xpbd",
            ],
            Some("scaling") => &[
                "mesh",
                "at_cars",
                "crashing_cars_per_core_60hz",
                "sleeping_to_crashing_cost_ratio",
                "skin_vertices_900k",
                "skin_kernel_bytes_per_vertex",
                "skin_full_900k_ms",
                "skin_incremental_900k_ms",
                "skin_copy_900k_ms",
                "skin_ratio_to_bandwidth_900k",
                "skin_ratio_to_bandwidth_900k_median",
                "skin_triad_900k_ms",
                "skin_ratio_to_triad_900k",
                "skin_full_normals_900k_ms",
                "skin_incremental_normals_900k_ms",
                "skin_threads",
                "skin_full_threads_900k_ms",
                "parallel_threads",
                "parallel_crashing_us_per_car_tick_1_thread",
                "parallel_crashing_us_per_car_tick_all_threads",
                "parallel_speedup",
            ],
            Some("serverload") => &[
                "mesh",
                "timed_ticks",
                "budget_ms",
                "tick_budget_fraction_64_cars_64_clients",
                "world_ms_64_cars",
                "deforming_cars_64_cars",
                "sessions_ms_64_cars_64_clients",
                "session_us_per_client_64_cars",
                "shared_delta_fraction_64_cars_64_clients",
                "sessions_ms_64_cars_64_clients_unshared",
                "sharing_speedup_sessions_64_cars_64_clients",
                "lossy_link_loss",
                "tick_budget_fraction_64_cars_64_clients_lossy",
                "sessions_ms_64_cars_64_clients_lossy",
                "shared_delta_fraction_64_cars_64_clients_lossy",
            ],
            Some("crush") if s["per_car"].is_array() => &[
                "cars",
                "cars_meeting_targets",
                "all_meet_targets",
                "materials",
            ],
            Some("crush") => &[
                "mesh",
                "b0_kmh",
                "b1_kmh_per_m",
                "r2",
                "crush_at_56_kmh_m",
                "max_disp_at_5_kmh_m",
                "monotonic_10_to_100",
                "front_over_rear_50_kmh",
                "meets_targets",
                "passes_core_tests",
                "default_materials.b0_kmh",
                "default_materials.b1_kmh_per_m",
                "default_materials.r2",
                "default_materials.crush_at_56_kmh_m",
                "default_materials.passes_core_tests",
                "search_candidates",
                "search_meeting_targets",
            ],
            Some("bandwidth") => &[
                "mesh",
                "control_points",
                "damage_bits_per_crashing_car_s",
                "impacts_per_crashing_car_s",
                "damage_bits_per_impact",
                "driving_damage_bits_per_car_s",
                "transform_bits_per_moving_car_s",
                "baseline_all_points_f32_bits_per_car_s",
                "baseline_full_mesh_bits_per_car_s",
                "all_converged",
            ],
            _ => &[],
        };
        for k in keys {
            row(&mut md, &[format!("`{k}`"), show(get(&s, k))]);
        }
        match get(&s, "experiment").as_str() {
            Some("stability") => {
                let _ = writeln!(
                    md,
                    "\nLargest stable dt (s) per case: it and every smaller dt of the sweep \
                     pass (— : fails already at the smallest dt).\n\n\
                     | stiffness × | km/h | explicit Euler | symplectic Euler | PBD | XPBD |\n|---|---|---|---|---|---|"
                );
                for c in s["largest_stable_dt_s_by_case"]
                    .as_array()
                    .cloned()
                    .unwrap_or_default()
                {
                    let dt = |k: &str| {
                        c[k].as_f64()
                            .map_or("—".to_string(), |d| format!("1/{}", (1.0 / d).round()))
                    };
                    row(
                        &mut md,
                        &[
                            show(&c["stiffness_scale"]),
                            show(&c["speed_kmh"]),
                            dt("explicit_euler"),
                            dt("symplectic_euler"),
                            dt("pbd"),
                            dt("xpbd"),
                        ],
                    );
                }
                let fails = s["failures_pbd_xpbd"]
                    .as_array()
                    .cloned()
                    .unwrap_or_default();
                let _ = writeln!(md, "\nPBD/XPBD runs that failed ({}):\n", fails.len());
                if !fails.is_empty() {
                    let _ = writeln!(md, "| method | stiffness × | km/h | dt s | outcome | max E/E0 |\n|---|---|---|---|---|---|");
                    for f in &fails {
                        row(
                            &mut md,
                            &[
                                "method",
                                "stiffness_scale",
                                "speed_kmh",
                                "dt_s",
                                "outcome",
                                "max_energy_ratio",
                            ]
                            .map(|k| show(&f[k])),
                        );
                    }
                }
                for m in ["explicit_euler", "symplectic_euler", "pbd", "xpbd"] {
                    let _ = writeln!(md, "\n![{m}]({dir}/stability_{m}.svg)");
                }
                let _ = writeln!(md, "\n{}", guide("stability", &s));
            }
            Some("crush") if s["per_car"].is_array() => {
                let _ = writeln!(
                    md,
                    "\nTargets: crush rising over 10..100 km/h; <= 1 mm permanent at 5 km/h; \
                     Campbell R² >= 0.95, b0 5..12 km/h; 0.35..0.75 m at 56 km/h; no NaN; no \
                     point at the clamp below 100 km/h; roll/pitch < 45°; crush at 56 km/h \
                     within ±5 % across N = {:?} and substeps {:?}, peak deceleration ±10 %.\n\n\
                     | car | kg | b0 km/h | b1 km/h/m | R² | crush 5 | crush 56 | crush 100 | \
                     5 km/h max disp | clamped <100 | roll/pitch ° | LOD spread | substep spread | \
                     decel spread | failing | meets |\n|{}",
                    crush::LOD_NS,
                    crush::SUBSTEPS,
                    "---|".repeat(16)
                );
                for c in s["per_car"].as_array().cloned().unwrap_or_default() {
                    let failing = c["failing"]
                        .as_array()
                        .map(|a| a.iter().map(show).collect::<Vec<_>>().join(", "))
                        .unwrap_or_default();
                    let mut cells = cells_of(
                        &c,
                        &[
                            "car",
                            "mass_kg",
                            "b0_kmh",
                            "b1_kmh_per_m",
                            "r2",
                            "crush_at_5_kmh_m",
                            "crush_at_56_kmh_m",
                            "crush_at_100_kmh_m",
                            "max_disp_at_5_kmh_m",
                            "clamped_points_below_100_kmh",
                            "max_roll_pitch_deg",
                            "lod_crush_spread",
                            "substep_crush_spread",
                            "decel_spread",
                        ],
                    );
                    cells.push(failing);
                    cells.push(show(&c["meets_targets"]));
                    row(&mut md, &cells);
                }
                let _ = writeln!(
                    md,
                    "\nCrush at 56 km/h (m) by N {:?} (4 substeps), by substeps {:?} (N = 60), and \
                     at N = 60 with the same control points numbered in other orders (seeds {:?}; \
                     the numbering decides how each prism of the shell is split into tetrahedra; \
                     spreads against the N = 60 run, not a target):\n\n\
                     | car | by N | by substeps (requested) | substeps taken per tick | renumbered | \
                     crush spread | decel spread | range over N = 20..250 |\n|---|---|---|---|---|---|---|---|",
                    crush::LOD_NS,
                    crush::SUBSTEPS,
                    crush::RELABEL_SEEDS
                );
                for c in s["per_car"].as_array().cloned().unwrap_or_default() {
                    let keys = [
                        "car",
                        "crush_56_by_n",
                        "crush_56_by_substeps",
                        "substeps_taken_at_56",
                        "crush_56_relabeled",
                        "label_crush_spread",
                        "label_decel_spread",
                        "sweep_crush_range",
                    ];
                    row(&mut md, &cells_of(&c, &keys));
                }
                let _ = writeln!(
                    md,
                    "\nDynamic crush at 56 km/h: the car's largest shortening during the impact \
                     (peak), the share of it that springs back, the coefficient of restitution \
                     (the speed leaving the wall over the impact speed; at 5 km/h too), and the \
                     peak by N {:?} (4 substeps) with its spread against the N = 60 run and its \
                     range over N = 20..250; then, by the same N, the peak deceleration and the \
                     most control points the wall held at once (the mean over a tick's \
                     substeps): a coarse level of detail meets the wall with a few points \
                     (reported, not targets):\n\n\
                     | car | peak m | residual m | springs back | restitution | restitution at \
                     5 km/h | peak by N | peak spread | peak range over N = 20..250 | peak decel \
                     by N, g | points in contact by N |\n\
                     |---|---|---|---|---|---|---|---|---|---|---|",
                    crush::LOD_NS
                );
                for c in s["per_car"].as_array().cloned().unwrap_or_default() {
                    let keys = [
                        "car",
                        "peak_crush_at_56_kmh_m",
                        "crush_at_56_kmh_m",
                        "spring_back_share_at_56",
                        "restitution_at_56_kmh",
                        "restitution_at_5_kmh",
                        "peak_crush_56_by_n",
                        "lod_peak_crush_spread",
                        "sweep_peak_crush_range",
                        "peak_decel_56_by_n",
                        "contact_points_56_by_n",
                    ];
                    row(&mut md, &cells_of(&c, &keys));
                }
                let _ = writeln!(md, "\n![crush]({dir}/crush.svg)\n\n{}", guide("crush", &s));
                if s["per_car"][0]["crush_56_sweep"].is_array() {
                    let _ = writeln!(
                        md,
                        "\n![crush against N]({dir}/crush_lod.svg)\n\n{}",
                        guide("crush_lod", &s)
                    );
                }
            }
            Some("scenes") => {
                let _ = writeln!(
                    md,
                    "\nTargets: car-car/wall crush ratio 0.8..1.2 (50 + 50 km/h vs 50 km/h); \
                     slide at 60 km/h, 10°: front within 2 cm, side dented; rollover off the \
                     FMVSS 208 / SAE J2114 dolly (rolled 23°, the low side's tyres tripped by the \
                     flange as the dolly stops from 48 km/h): the car rolls (tilt > 90°), the roof \
                     is dented, finite. SSF: static stability factor (track / 2 × centre-of-mass \
                     height; production cars 1.0-1.5). Turns: about the car's long axis, launch to \
                     rest; roll travel: how far its centre of mass went meanwhile.\n\n\
                     | car | kg | car-car/wall | car-car crush m | wall crush m | slide front m | \
                     slide side dent m | SSF | roof crush m | rollover tilt ° | turns | roll travel m | rolled | \
                     finite | meets |\n|{}",
                    "---|".repeat(15)
                );
                for c in s["per_car"].as_array().cloned().unwrap_or_default() {
                    row(
                        &mut md,
                        &[
                            "car",
                            "mass_kg",
                            "car_car_to_wall_crush_ratio",
                            "car_car_crush_m",
                            "wall_crush_m",
                            "slide_front_crush_m",
                            "slide_side_dent_m",
                            "static_stability_factor",
                            "rollover_roof_crush_m",
                            "rollover_max_tilt_deg",
                            "rollover_turns",
                            "rollover_travel_m",
                            "rollover_rolled",
                            "rollover_finite",
                            "meets_targets",
                        ]
                        .map(|k| show(&c[k])),
                    );
                }
            }
            Some("lod") => {
                let _ = writeln!(
                    md,
                    "\nCheapest (N, substeps) whose skinned RMS error (wall + pole at 50 km/h, \
                     against the converged reference, skin alpha 4, k 8) is within the budget \
                     (— : none of the sweep).\n"
                );
                let budgets = s["budgets_mm"].as_array().cloned().unwrap_or_default();
                let _ = writeln!(
                    md,
                    "| car | reference converged | {} |\n|---|---|{}",
                    budgets
                        .iter()
                        .map(|b| format!("{} mm", show(b)))
                        .collect::<Vec<_>>()
                        .join(" | "),
                    "---|".repeat(budgets.len())
                );
                for c in s["per_car"].as_array().cloned().unwrap_or_default() {
                    let mut cells = vec![
                        show(&c["car"]),
                        format!(
                            "{} ({} mm)",
                            show(&c["reference_converged"]),
                            show(&c["reference_convergence_rms_mm"])
                        ),
                    ];
                    for b in c["budgets"].as_array().cloned().unwrap_or_default() {
                        let p = &b["cheapest"];
                        cells.push(if p.is_null() {
                            "—".into()
                        } else {
                            format!(
                                "N {}, {} substeps ({} mm, {} µs)",
                                show(&p["control_points"]),
                                show(&p["substeps"]),
                                show(&p["rms_mm"]),
                                show(&p["cost_us"])
                            )
                        });
                    }
                    row(&mut md, &cells);
                }
            }
            Some("crush") => {
                let _ = writeln!(
                    md,
                    "\nRecommended materials: `{}`\n",
                    s["recommended_materials"]
                );
                let _ = writeln!(
                    md,
                    "| km/h | crush m (recommended) | crush m (default) |\n|---|---|---|"
                );
                let speeds = s["speeds_kmh"].as_array().cloned().unwrap_or_default();
                for (i, v) in speeds.iter().enumerate() {
                    row(
                        &mut md,
                        &[
                            show(v),
                            show(&s["crush_m"][i]),
                            show(&s["default_crush_m"][i]),
                        ],
                    );
                }
                let _ = writeln!(md, "\n![crush]({dir}/crush.svg)\n\n{}", guide("crush", &s));
            }
            Some("tradeoff") => {
                let _ = writeln!(
                    md,
                    "\nErrors against N (XPBD, 4 substeps, alpha 4, k 8). Skinned: the run \
                     skinned from its damage vs the reference skinned with the same settings. \
                     Simulation: the control-point displacement field vs the reference's \
                     (interpolated at the run's points). Skinning floor: the reference's own \
                     field skinned at the run's N points.\n\n\
                     | N | skinned RMS mm | simulation mm | skinning floor mm | skinned / floor | cost µs |\n\
                     |---|---|---|---|---|---|"
                );
                for p in s["rms_by_control_points"]
                    .as_array()
                    .cloned()
                    .unwrap_or_default()
                {
                    row(
                        &mut md,
                        &[
                            "control_points",
                            "rms_mm",
                            "sim_error_mm",
                            "skin_floor_mm",
                            "over_floor",
                            "cost_us",
                        ]
                        .map(|k| show(&p[k])),
                    );
                }
                let _ = writeln!(
                    md,
                    "\n![tradeoff]({dir}/tradeoff.svg)\n\n{}",
                    guide("tradeoff", &s)
                );
            }
            Some("bandwidth") => {
                let _ = writeln!(md, "\nPer run (bits per car per second, one receiver; reverse: metres backed off between impacts, none = driving without crashing):\n\n| cars | reverse m | impacts/car/s | damage | transforms | keyframes |\n|---|---|---|---|---|---|");
                for p in s["runs"].as_array().cloned().unwrap_or_default() {
                    row(&mut md, &bandwidth::RUN_COLUMNS.map(|k| show(&p[k])));
                }
                let _ = writeln!(
                    md,
                    "\n![bandwidth]({dir}/bandwidth.svg)\n\n{}",
                    guide("bandwidth", &s)
                );
            }
            Some("serverload") => {
                let _ = writeln!(
                    md,
                    "\nPer configuration (mean ms per tick over the timed ticks; the cars \
                     charge their walls, so most of them are crashing; sessions: every \
                     client's replication on the server, clients not counted; shared: \
                     the fraction of damage deltas handed to a client already encoded \
                     for another with the same baseline):\n\n\
                     | cars | clients | deforming cars | world ms | sessions ms | µs per client | tick ms | worst tick ms | of the 16.7 ms budget | shared |\n\
                     |---|---|---|---|---|---|---|---|---|---|"
                );
                for p in s["runs"].as_array().cloned().unwrap_or_default() {
                    row(&mut md, &serverload::COLUMNS.map(|k| show(&p[k])));
                }
            }
            Some("scaling") => {
                let _ = writeln!(
                    md,
                    "\n| cars | crashing µs/car/tick | asleep µs/car/tick |\n|---|---|---|"
                );
                for p in s["world"].as_array().cloned().unwrap_or_default() {
                    row(
                        &mut md,
                        &[
                            "cars",
                            "crashing_us_per_car_tick",
                            "sleeping_us_per_car_tick",
                        ]
                        .map(|k| show(&p[k])),
                    );
                }
                let _ = writeln!(md, "\n| vertices | full ms | incremental ms | moved vertices | copy ms |\n|---|---|---|---|---|");
                for p in s["skin"].as_array().cloned().unwrap_or_default() {
                    row(
                        &mut md,
                        &[
                            "vertices",
                            "full_ms",
                            "incremental_ms",
                            "incremental_vertices",
                            "copy_ms",
                        ]
                        .map(|k| show(&p[k])),
                    );
                }
                let _ = writeln!(
                    md,
                    "\n![world]({dir}/scaling_world.svg)\n\n{}\n\n![skin]({dir}/scaling_skin.svg)\n\n{}",
                    guide("scaling_world", &s),
                    guide("scaling_skin", &s)
                );
            }
            _ => {}
        }
        figures.insert(dir.into(), s);
    }
    let path = out.join("RESULTS.md");
    std::fs::write(&path, md).map_err(LabError::io(&path))?;
    Ok(json!({"results": path.display().to_string(), "sections": figures.len()}))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guides_say_what_the_axes_are_and_where_the_default_is() {
        let s = json!({
            "error_budget_mm": 10.0,
            "default_rms_mm": 63.268,
            "default_cost_us": 999.46,
            "cheapest_within_budget": null,
        });
        let g = guide("tradeoff", &s);
        for part in [
            "costs per car per tick",
            "mm (log)",
            "error budget, 10 mm",
            "no configuration of the sweep is under it",
            "63.3 mm at 999 µs",
        ] {
            assert!(g.contains(part), "{part:?} not in {g}");
        }
        for chart in [
            "stability",
            "crush",
            "bandwidth",
            "scaling_world",
            "scaling_skin",
        ] {
            assert!(
                guide(chart, &s).starts_with("*Reading the chart"),
                "{chart}"
            );
        }
    }

    #[test]
    fn results_md_has_a_guide_under_each_chart() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let d = dir.path().join("tradeoff");
        std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("{e}"));
        write_summary(
            &d,
            &json!({"experiment": "tradeoff", "error_budget_mm": 10.0, "default_rms_mm": 5.0, "default_cost_us": 10.0}),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        write(dir.path()).unwrap_or_else(|e| panic!("{e}"));
        let md = std::fs::read_to_string(dir.path().join("RESULTS.md"))
            .unwrap_or_else(|e| panic!("{e}"));
        let after = md
            .split("![tradeoff](tradeoff/tradeoff.svg)")
            .nth(1)
            .unwrap_or_default();
        assert!(after.trim_start().starts_with("*Reading the chart.*"));
    }
}
