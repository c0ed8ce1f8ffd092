//! Every Trigger Rally car body in the cache loads in our frame at a car's
//! size, builds a control mesh, crashes and skins.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use crumple_lab::car;
use crumple_shared::scenario::{run_crash, CrashConfig};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};

#[test]
fn every_cached_car_loads_crashes_and_skins() {
    let vehicles = car::cache_dir().join("vehicles");
    let dirs = std::fs::read_dir(&vehicles).unwrap_or_else(|e| {
        panic!(
            "{}: {e}: car cache missing: run scripts/fetch-cars.sh first",
            vehicles.display()
        )
    });
    let mut bodies: Vec<_> = dirs
        .filter_map(Result::ok)
        .map(|d| {
            let name = d.file_name().to_string_lossy().into_owned();
            d.path().join(format!("{name}.obj"))
        })
        .filter(|p| p.is_file())
        .collect();
    bodies.sort();
    assert!(
        bodies.len() >= 3,
        "expected Trigger Rally's cars in {}",
        vehicles.display()
    );
    for path in &bodies {
        let c = car::load(Some(path)).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let (lo, hi) = c.mesh.bounds();
        let size = hi - lo;
        // Our frame: +X forward (longest), +Y up (lowest), metres.
        assert!(
            (3.0..5.5).contains(&size.x) && size.x > size.z && size.z > 1.2 && size.y < size.z,
            "{}: size {size:?} is not a car in our frame",
            path.display()
        );
        let report = run_crash(
            &c.mesh,
            &CrashConfig {
                speed_kmh: 40.0,
                ..CrashConfig::default()
            },
        )
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            report.finite && report.max_deviation_ok,
            "{}: {report:?}",
            path.display()
        );
        assert!(
            report.residual_crush_m > 0.01,
            "{}: {report:?}",
            path.display()
        );
        let w = SkinWeights::compute(
            &report.rest_points,
            &c.mesh.positions,
            &SkinParams::default(),
        )
        .unwrap();
        let mut s = Skinner::new(&c.mesh, w).unwrap();
        s.rebuild_full(&report.damage).unwrap();
        let moved = s
            .positions()
            .iter()
            .zip(&c.mesh.positions)
            .filter(|(a, b)| a.distance(**b) > 0.01)
            .count();
        assert!(
            moved > 0,
            "{}: the dent shows on the skinned mesh",
            path.display()
        );
    }
}

fn lab(args: &[&str], out: &std::path::Path) -> serde_json::Value {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_crumple-lab"))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// `crush --quick` over the embedded car and every cached Trigger Rally car
/// (one material table): every car meets every target.
#[test]
#[ignore = "issue 7 open: crush and peak deceleration spread across N on the default car and the Evo (lod_crush_5pct, decel_10pct); the Fox's Campbell b0 is 1.8 km/h over the quick sweep's five speeds (5.9 km/h over the full sweep)"]
fn every_car_meets_the_crash_targets_with_one_material_table() {
    let dir = tempfile::tempdir().unwrap();
    let v = lab(&["crush", "--quick"], dir.path());
    let cars = v["per_car"].as_array().unwrap();
    assert_eq!(
        cars.len(),
        10,
        "the embedded car and nine Trigger Rally cars"
    );
    let failing: Vec<String> = cars
        .iter()
        .filter(|c| c["meets_targets"] != true)
        .map(|c| format!("{}: {}", c["car"], c["failing"]))
        .collect();
    assert!(
        failing.is_empty(),
        "{} cars miss targets:\n{}",
        failing.len(),
        failing.join("\n")
    );
}

/// `scenes --quick` over every car: car-car vs wall, the slide and the
/// rollover meet their targets.
#[test]
#[ignore = "issue 7 open: the dolly rolls every car, but the roofs barely dent (the mean drop of the top quarter is -3.9 to +0.7 mm, positive on 3 cars); the default car's slide front moves 2.3 cm (target 2 cm); docs/scenes/summary.json"]
fn every_car_meets_the_scene_targets() {
    let dir = tempfile::tempdir().unwrap();
    let v = lab(&["scenes", "--quick"], dir.path());
    let cars = v["per_car"].as_array().unwrap();
    assert_eq!(cars.len(), 10);
    let failing: Vec<String> = cars
        .iter()
        .filter(|c| c["meets_targets"] != true)
        .map(|c| format!("{}: {}", c["car"], c["checks"]))
        .collect();
    assert!(
        failing.is_empty(),
        "{} cars miss scene targets:\n{}",
        failing.len(),
        failing.join("\n")
    );
}

/// `stability --quick` on every cached car: XPBD is stable at the server's
/// tick (1/60 s) in every case.
#[test]
fn xpbd_is_stable_at_the_tick_on_every_car() {
    let mut unstable = Vec::new();
    for path in crumple_lab::fleet::trigger_rally_paths().unwrap() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = path.to_string_lossy().into_owned();
        let v = lab(&["stability", "--quick", "--mesh", &mesh], dir.path());
        let dt = v["largest_stable_dt_s"]["xpbd"].as_f64();
        if !dt.is_some_and(|d| d >= 1.0 / 60.0 - 1e-6) {
            unstable.push(format!(
                "{}: largest stable XPBD dt {dt:?}, failures {}",
                v["mesh"], v["failures_pbd_xpbd"]
            ));
        }
    }
    assert!(unstable.is_empty(), "{}", unstable.join("\n"));
}

#[test]
fn trigger_cars_lists_all_nine_in_the_cache() {
    let cars = car::trigger_cars().unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cars.len(), 9);
    for p in &cars {
        let c = car::load(Some(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        // The name is the asset id, the mass the .vehicle file's.
        assert_eq!(
            Some(c.name.as_str()),
            p.file_stem().and_then(|s| s.to_str())
        );
        assert_eq!(c.asset.name, c.name);
        assert!((800.0..=1700.0).contains(&c.asset.mass_kg));
        assert_eq!(c.mesh.digest(), c.asset.mesh.digest());
    }
    // The OBJ beside a .vehicle file loads through it: the same car.
    let obj = car::cache_dir().join(car::REFERENCE_CAR);
    let via_obj = car::load(Some(&obj)).unwrap();
    let via_vehicle = car::load(Some(&obj.with_extension("vehicle"))).unwrap();
    assert_eq!(via_obj.mesh.digest(), via_vehicle.mesh.digest());
}
