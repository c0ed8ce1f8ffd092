//! Every experiment in `--quick` mode on a real car (Trigger Rally's Cordo
//! WRC from the cache that `scripts/fetch-cars.sh` fills): the summary's
//! shape and sanity, not the machine's speed.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn real_car() -> PathBuf {
    crumple_lab::car::reference_car_path().unwrap_or_else(|e| panic!("{e}"))
}

fn run(experiment: &str, out: &Path) -> Value {
    let output = Command::new(env!("CARGO_BIN_EXE_crumple-lab"))
        .arg(experiment)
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
fn tradeoff_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("tradeoff", dir.path());
    assert!(num(&v, "default_rms_mm") > 0.0);
    assert!(num(&v, "default_cost_us") > 0.0);
    assert!(v["cheapest_within_5mm"].is_null() || v["cheapest_within_5mm"].is_object());
    let by_n = v["rms_by_control_points"].as_array().unwrap();
    assert!(by_n.len() >= 3);
    let first = by_n.first().unwrap()["rms_mm"].as_f64().unwrap();
    let last = by_n.last().unwrap()["rms_mm"].as_f64().unwrap();
    assert!(
        last < first,
        "error must fall from the coarsest to the finest N: {by_n:?}"
    );
    assert!(!v["pareto_front"].as_array().unwrap().is_empty());
    exists(
        dir.path(),
        &["tradeoff.csv", "tradeoff_runs.csv", "tradeoff.svg"],
    );
}

#[test]
fn stability_quick_on_a_real_car() {
    let dir = tempfile::tempdir().unwrap();
    let v = run("stability", dir.path());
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
    assert!(num(&v, "skin_ratio_to_bandwidth_900k") > 0.0);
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
    let b1 = num(&v, "b1_kmh_per_m");
    assert!(b1 > 0.0, "speed rises with crush: {b1}");
    num(&v, "b0_kmh");
    let r2 = num(&v, "r2");
    assert!((0.0..=1.0).contains(&r2));
    num(&v, "crush_at_56_kmh_m");
    let speeds: Vec<f64> = v["speeds_kmh"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let crush: Vec<f64> = v["crush_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(speeds.len(), crush.len());
    // Crush rises with speed up to 50 km/h, and 100 km/h crushes more than 20.
    let upto_50: Vec<f64> = speeds
        .iter()
        .zip(&crush)
        .filter(|(s, _)| **s >= 10.0 && **s <= 50.0)
        .map(|(_, c)| *c)
        .collect();
    assert!(upto_50.windows(2).all(|w| w[1] > w[0]), "{crush:?}");
    let at = |kmh: f64| crush[speeds.iter().position(|s| *s == kmh).unwrap()];
    assert!(at(100.0) > at(20.0), "{crush:?}");
    assert!(at(5.0) < 0.01, "a 5 km/h knock barely dents: {crush:?}");
    exists(dir.path(), &["crush.csv", "crush.svg"]);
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
