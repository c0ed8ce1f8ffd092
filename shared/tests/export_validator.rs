//! The Khronos glTF validator on what `crumple_shared::export` writes: the
//! embedded default car and a Trigger Rally car (the Cordo WRC), each at rest
//! and after a 50 km/h wall crash with its control points, must give zero
//! errors and zero warnings.
//!
//! The validator is the npm package `gltf-validator`, pinned in
//! `scripts/gltf-validator/package.json` and installed by `.ci/run`
//! (`npm ci --prefix scripts/gltf-validator`); the test runs
//! `node scripts/gltf-validator/validate.mjs FILES`. Without node or the
//! package it prints how to install them and passes, unless
//! `CRUMPLE_REQUIRE_GLTF_VALIDATOR=1` (set by `.ci/run`), when their absence
//! fails it. A deliberately broken file must give errors, so a validator
//! that passes everything is caught too.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

mod cars_support;

use std::path::{Path, PathBuf};
use std::process::Command;

use cars_support::TestCar;
use crumple_shared::export::{write_glb, ControlPoints, DeformedMesh, GlbOptions};
use crumple_shared::scenario::{run_crash, CrashConfig};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};

/// One validator result line (see validate.mjs).
#[derive(Debug, serde::Deserialize)]
struct Verdict {
    file: String,
    errors: u64,
    warnings: u64,
    infos: u64,
    hints: u64,
    messages: serde_json::Value,
}

fn validator_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/gltf-validator")
}

/// The script to run, or `None` (after saying why) when the validator is
/// not installed and not required.
fn validator() -> Option<PathBuf> {
    let dir = validator_dir();
    let node = Command::new("node").arg("--version").output();
    let have_node = node.as_ref().is_ok_and(|o| o.status.success());
    let have_pkg = dir
        .join("node_modules/gltf-validator/package.json")
        .is_file();
    if have_node && have_pkg {
        return Some(dir.join("validate.mjs"));
    }
    let why = format!(
        "glTF validator not available (node: {have_node}, {}: {have_pkg}); \
         install it with `npm ci --prefix scripts/gltf-validator`",
        dir.join("node_modules/gltf-validator").display()
    );
    if std::env::var_os("CRUMPLE_REQUIRE_GLTF_VALIDATOR").is_some_and(|v| v == "1") {
        panic!("{why} (CRUMPLE_REQUIRE_GLTF_VALIDATOR=1)");
    }
    eprintln!("SKIPPED: {why}");
    None
}

fn validate(script: &Path, files: &[PathBuf]) -> Vec<Verdict> {
    let out = Command::new("node")
        .arg(script)
        .args(files)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

/// Writes `car` at rest and crashed at 50 km/h (with control points) into
/// `dir`; returns the two paths.
fn export(car: &TestCar, dir: &Path) -> [PathBuf; 2] {
    let cfg = CrashConfig {
        speed_kmh: 50.0,
        mass_kg: car.mass_kg,
        ..CrashConfig::default()
    };
    let report = run_crash(&car.mesh, &cfg).unwrap();
    let weights = SkinWeights::compute(
        &report.rest_points,
        &car.mesh.positions,
        &SkinParams::new(4.0, 8).unwrap(),
    )
    .unwrap();
    let mut skinner = Skinner::new(&car.mesh, weights).unwrap();
    skinner.rebuild_full(&report.damage).unwrap();
    let opts = GlbOptions {
        name: car.name.clone(),
        ..GlbOptions::default()
    };
    let points = ControlPoints::from_damage(&report.rest_points, &report.damage).unwrap();
    let crashed = write_glb(
        &DeformedMesh::skinned(&car.mesh, &skinner).unwrap(),
        Some(&points),
        &opts,
    )
    .unwrap();
    assert!(
        crashed.largest_displacement_m > 0.2,
        "{}: a 50 km/h crash moved the mesh only {} m",
        car.name,
        crashed.largest_displacement_m
    );
    let rest = write_glb(&DeformedMesh::at_rest(&car.mesh), None, &opts).unwrap();
    let paths = [
        dir.join(format!("{}-crashed.glb", car.name)),
        dir.join(format!("{}-rest.glb", car.name)),
    ];
    std::fs::write(&paths[0], &crashed.bytes).unwrap();
    std::fs::write(&paths[1], &rest.bytes).unwrap();
    paths
}

#[test]
fn export_passes_the_khronos_validator_on_default_and_trigger_rally_cars() {
    let Some(script) = validator() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for car in [cars_support::default(), cars_support::trigger("cordo_wrc")] {
        files.extend(export(&car, dir.path()));
    }
    // A control: the same file with a wrong total length in its header.
    let mut broken = std::fs::read(&files[0]).unwrap();
    let len = u32::from_le_bytes(broken[8..12].try_into().unwrap());
    broken[8..12].copy_from_slice(&(len + 4).to_le_bytes());
    let control = dir.path().join("broken.glb");
    std::fs::write(&control, broken).unwrap();
    files.push(control);

    let verdicts = validate(&script, &files);
    assert_eq!(verdicts.len(), files.len(), "one verdict per file");
    let (good, bad) = verdicts.split_at(files.len() - 1);
    for v in good {
        assert_eq!(
            (v.errors, v.warnings),
            (0, 0),
            "{}: {} errors, {} warnings, {} infos, {} hints: {}",
            v.file,
            v.errors,
            v.warnings,
            v.infos,
            v.hints,
            v.messages
        );
    }
    assert!(bad[0].errors > 0, "the broken control passed: {bad:?}");
}
