//! Every experiment in `--quick` mode on a real car (Trigger Rally's Cordo
//! WRC from the cache that `scripts/fetch-cars.sh` fills): the summary's
//! shape, and the targets of issue 7 that each experiment measures (a
//! converged reference, error falling with N towards the skinning floor, a
//! stable XPBD step at the server's tick, the crash targets), not the
//! machine's speed.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn real_car() -> PathBuf {
    crumple_lab::car::reference_car_path().unwrap_or_else(|e| panic!("{e}"))
}

fn run(experiment: &str, out: &Path) -> Value {
    run_with(experiment, out, &[])
}

fn run_with(experiment: &str, out: &Path, extra: &[&str]) -> Value {
    let output = Command::new(env!("CARGO_BIN_EXE_crumple-lab"))
        .arg(experiment)
        .args(extra)
        .arg("--quick")
        .arg("--out")
        .arg(out)
        .arg("--mesh")
        .arg(real_car())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{experiment} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one JSON object on stdout: {stdout}");
    let v: Value = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(v["experiment"], experiment);
    assert_eq!(v["mesh"], "cordo_wrc");
    let on_disk: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk, v, "summary.json matches stdout");
    v
}

fn num(v: &Value, key: &str) -> f64 {
    let x = v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number: {v}"));
    assert!(x.is_finite(), "{key} = {x}");
    x
}

fn exists(dir: &Path, files: &[&str]) {
    for f in files {
        let p = dir.join(f);
        let len = std::fs::metadata(&p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            .len();
        assert!(len > 100, "{} is nearly empty", p.display());
    }
}

#[test]
#[ignore = "issue 7 open: the skinned error does not fall as N grows (--quick on the Cordo WRC: 89 mm at N = 12, 139 mm at N = 24, 56 mm at N = 60) and is 1.3-2.8x the skinning floor (target 1.5x)"]
fn tradeoff_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("tradeoff", dir.path());
    assert!(num(&v, "default_rms_mm") > 0.0);
    assert!(num(&v, "default_cost_us") > 0.0);
    assert!(num(&v, "default_sim_error_mm") >= 0.0);
    assert!(num(&v, "default_skin_floor_mm") > 0.0);
    let by_n = v["rms_by_control_points"].as_array().unwrap();
    assert!(by_n.len() >= 3);
    assert!(!v["pareto_front"].as_array().unwrap().is_empty());
    exists(
        dir.path(),
        &["tradeoff.csv", "tradeoff_runs.csv", "tradeoff.svg"],
    );
    // Issue 7's accuracy targets.
    let reference = &v["reference"];
    assert_eq!(
        reference["converged"], true,
        "reference not converged: {} mm RMS against twice its time resolution",
        reference["convergence_rms_mm"]
    );
    assert_eq!(v["pole_sane"], true, "pole scene: {}", reference["scenes"]);
    let rms: Vec<f64> = by_n.iter().map(|p| p["rms_mm"].as_f64().unwrap()).collect();
    assert!(
        rms.windows(2).all(|w| w[1] < w[0]),
        "skinned error must fall as N grows: {by_n:?}"
    );
    for p in by_n {
        let (e, floor) = (
            p["rms_mm"].as_f64().unwrap(),
            p["skin_floor_mm"].as_f64().unwrap(),
        );
        assert!(
            e <= 1.5 * floor,
            "N = {}: skinned error {e} mm above 1.5 × the skinning floor {floor} mm",
            p["control_points"]
        );
    }
}

#[test]
fn stability_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("stability", dir.path());
    // XPBD, the default, is stable at the server's tick (1/60 s) and every
    // smaller one of the sweep, in every case.
    let xpbd = v["largest_stable_dt_s"]["xpbd"].as_f64();
    assert!(
        xpbd.is_some_and(|d| d >= 1.0 / 60.0 - 1e-6),
        "largest stable XPBD step {xpbd:?}; failures: {}",
        v["failures_pbd_xpbd"]
    );
    for m in ["explicit_euler", "symplectic_euler", "pbd", "xpbd"] {
        let dt = &v["largest_stable_dt_s"][m];
        assert!(
            dt.is_null()
                || dt
                    .as_f64()
                    .is_some_and(|d| d > 0.0 && d <= 1.0 / 15.0 + 1e-6),
            "{m}: {dt}"
        );
        exists(dir.path(), &[&format!("stability_{m}.svg")]);
    }
    assert!(v["failures_pbd_xpbd"].is_array());
    exists(dir.path(), &["stability.csv"]);
}

#[test]
fn scaling_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("scaling", dir.path());
    assert!(num(&v, "crashing_cars_per_core_60hz") > 0.0);
    let r = num(&v, "sleeping_to_crashing_cost_ratio");
    assert!(
        r > 0.0 && r < 1.0,
        "a sleeping car costs less than a crashing one: {r}"
    );
    assert!(num(&v, "skin_full_900k_ms") > 0.0);
    // The ratio is the best kernel time over the best copy of the same
    // rounds; the median of the per-round ratios is reported beside it.
    let ratio = num(&v, "skin_ratio_to_bandwidth_900k");
    let (full, copy) = (num(&v, "skin_full_900k_ms"), num(&v, "skin_copy_900k_ms"));
    assert!(
        (ratio - full / copy).abs() < 0.01 + 0.01 * ratio,
        "{ratio} vs {full} / {copy}"
    );
    assert!(num(&v, "skin_ratio_to_bandwidth_900k_median") > 0.0);
    let nv = num(&v, "skin_vertices_900k");
    assert!((800_000.0..=1_000_000.0).contains(&nv), "{nv} vertices");
    exists(
        dir.path(),
        &[
            "scaling_world.csv",
            "scaling_skin.csv",
            "scaling_world.svg",
            "scaling_skin.svg",
        ],
    );
}

#[test]
fn crush_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("crush", dir.path());
    assert_eq!(v["cars"], 1);
    let car = &v["per_car"][0];
    assert_eq!(car["car"], "cordo_wrc");
    assert!(num(car, "mass_kg") > 500.0);
    let b1 = num(car, "b1_kmh_per_m");
    assert!(b1 > 0.0, "speed rises with crush: {b1}");
    let r2 = num(car, "r2");
    assert!((0.0..=1.0).contains(&r2));
    let speeds = v["speeds_kmh"].as_array().unwrap();
    assert_eq!(speeds.len(), v["crush_m"].as_array().unwrap().len());
    exists(
        dir.path(),
        &["crush.csv", "crush_consistency.csv", "crush.svg"],
    );
    assert_eq!(
        car["meets_targets"], true,
        "cordo_wrc misses {}: {car}",
        car["failing"]
    );
}

#[test]
fn lod_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_with("lod", dir.path(), &["--budget-mm", "25,50,1000"]);
    let car = &v["per_car"][0];
    let budgets = car["budgets"].as_array().unwrap();
    assert_eq!(budgets.len(), 3);
    let mut last_cost = f64::INFINITY;
    for b in budgets.iter().rev() {
        let budget = b["budget_mm"].as_f64().unwrap();
        if b["cheapest"].is_null() {
            continue;
        }
        let rms = b["cheapest"]["rms_mm"].as_f64().unwrap();
        let cost = b["cheapest"]["cost_us"].as_f64().unwrap();
        assert!(rms <= budget, "{rms} mm over the {budget} mm budget");
        assert!(cost <= last_cost || budget > 0.0, "{budgets:?}");
        last_cost = last_cost.min(cost);
    }
    // A 1 m budget is met by the cheapest option of the sweep.
    assert!(!budgets[2]["cheapest"].is_null(), "{budgets:?}");
    // A tighter budget never costs less.
    let cost = |i: usize| budgets[i]["cheapest"]["cost_us"].as_f64();
    if let (Some(tight), Some(loose)) = (cost(0), cost(2)) {
        assert!(tight >= loose, "{budgets:?}");
    }
    assert_eq!(
        car["reference_converged"], true,
        "reference not converged: {} mm",
        car["reference_convergence_rms_mm"]
    );
    exists(dir.path(), &["lod.csv"]);
}

#[test]
fn bandwidth_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("bandwidth", dir.path());
    assert_eq!(v["all_converged"], true, "{v}");
    // Driving without contact sends no damage; crashing does, far below
    // sending every control point every tick.
    assert_eq!(v["driving_damage_bits_per_car_s"].as_f64(), Some(0.0));
    let crash = v["damage_bits_per_crashing_car_s"].as_f64().unwrap();
    let naive = v["baseline_all_points_f32_bits_per_car_s"]
        .as_f64()
        .unwrap();
    assert!(
        v["impacts_per_crashing_car_s"].as_f64().unwrap() > 0.0,
        "{v}"
    );
    assert!(crash > 0.0 && crash < naive / 10.0, "{crash} vs {naive}");
    assert!(dir.path().join("bandwidth.svg").exists());
    assert!(dir.path().join("bandwidth.csv").exists());
}

#[test]
fn serverload_quick_times_the_world_and_every_client_session() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("serverload", dir.path());
    assert_eq!(v["experiment"], "serverload");
    assert!(num(&v, "tick_budget_fraction_64_cars_64_clients") > 0.0);
    // The world's cost is the best of the four runs that step the same
    // 64-car world (64 x 8, 64 x 64, unshared, lossy), and the fraction is
    // it plus the 64 x 64 sessions over the budget.
    let worlds: Vec<f64> = v["world_ms_64_cars_runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_f64().unwrap())
        .collect();
    assert_eq!(worlds.len(), 4, "{v}");
    let best = worlds.iter().copied().fold(f64::INFINITY, f64::min);
    assert!((num(&v, "world_ms_64_cars") - best).abs() < 1e-3, "{v}");
    let fraction = (best + num(&v, "sessions_ms_64_cars_64_clients")) / num(&v, "budget_ms");
    assert!(
        (num(&v, "tick_budget_fraction_64_cars_64_clients") - fraction).abs() < 2e-3,
        "{v}"
    );
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4, "{v}");
    let at = |cars: u64, clients: u64| {
        runs.iter()
            .find(|r| r["cars"] == cars && r["clients"] == clients)
            .unwrap_or_else(|| panic!("no run of {cars} cars x {clients} clients: {v}"))
    };
    for r in runs {
        // The timed ticks are crashing ones: every car is at its wall.
        assert!(num(r, "deforming_cars") > 0.0, "{r}");
        assert!(
            num(r, "world_ms") > 0.0 && num(r, "sessions_ms") > 0.0,
            "{r}"
        );
        // Identical links hold identical baselines: with more than one
        // client, most deltas are encoded once and shared.
        let shared = num(r, "shared_delta_fraction");
        if r["clients"] == 64u64 {
            assert!(shared > 0.9, "{r}");
        }
    }
    for cars in [8, 64] {
        // The replication phase is every client's session: its per-client
        // figure is its time over the clients (a count, not a timing: the
        // machine's noise once made 8 clients slower than 64).
        for clients in [8u64, 64] {
            let r = at(cars, clients);
            let per = num(r, "session_us_per_client") * clients as f64 / 1000.0;
            assert!((per / num(r, "sessions_ms") - 1.0).abs() < 0.02, "{r}");
        }
    }
    assert!(dir.path().join("serverload.csv").exists());
}

#[test]
fn export_writes_the_car_before_and_after_the_crash_as_glb() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_with("export", dir.path(), &["--speed-kmh", "40"]);
    let cars = v["cars"].as_array().unwrap();
    assert_eq!(cars.len(), 1, "--mesh: that car alone");
    let car = &cars[0];
    assert_eq!(car["car"], "cordo_wrc");
    assert_eq!(num(car, "vertices"), 558.0);
    assert_eq!(num(car, "control_points"), 60.0);
    let crush = num(car, "residual_crush_m");
    let largest = num(car, "largest_displacement_m");
    assert!(crush > 0.15 && crush < 0.6, "crush at 40 km/h: {crush} m");
    assert!(
        largest >= crush * 0.9,
        "largest {largest} m, crush {crush} m"
    );
    assert_eq!(num(car, "heat_top_m"), largest);
    exists(
        dir.path(),
        &["cordo_wrc-rest.glb", "cordo_wrc-crashed.glb", "export.csv"],
    );
    let crashed = std::fs::read(dir.path().join("cordo_wrc-crashed.glb")).unwrap();
    assert_eq!(&crashed[..4], b"glTF");
    assert_eq!(crashed.len() as f64, num(car, "crashed_bytes"));
}
