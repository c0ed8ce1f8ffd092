//! `crumple-lab charts --from DIR` redraws every chart from a small fixture
//! of saved experiment data (no experiment runs): each SVG is written, with
//! its axis titles, readable tick numbers, the tradeoff chart's default
//! marker and error budget, and the crush chart's alike cars merged.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::path::Path;
use std::process::Command;

fn write(dir: &Path, name: &str, text: &str) {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

const TRADEOFF: &str = "control_points,solver,substeps,alpha,k,sim_us,skin_us,cost_us,rms_mm,max_mm,rms_wall_mm,rms_pole_mm,sim_error_mm,skin_floor_mm,pareto,default
12,xpbd,2,4,8,100,45,145,68.7,381,69,67,73,66,true,false
60,xpbd,4,4,8,900,99,999,63.3,300,64,62,60,61,true,true
120,pbd,4,4,0,5000,200,5200,64.1,300,64,62,60,61,false,false
";

const STABILITY: &str =
    "method,stiffness_scale,speed_kmh,dt_s,omega_max_rad_s,omega_dt,outcome,max_energy_ratio
xpbd,1,50,0.000500,490,0.24,stable,1.0
xpbd,1,50,0.016667,490,8.16,energy +10 %,1.2
pbd,1,50,0.000500,490,0.24,stable,1.0
pbd,1,50,0.016667,490,8.16,NaN/Inf,inf
";

fn fixture(dir: &Path) {
    for t in ["tradeoff", "real-car/tradeoff"] {
        write(dir, &format!("{t}/tradeoff.csv"), TRADEOFF);
        write(
            dir,
            &format!("{t}/summary.json"),
            r#"{"experiment":"tradeoff","mesh":"fixture car","reference":{"control_points":250,"substeps":32}}"#,
        );
    }
    let mut crush = String::from("car,mass_kg,speed_kmh,residual_crush_m\n");
    for car in ["a_kitcar", "a_wrc", "b"] {
        for (v, c) in [(10, 0.01), (50, 0.35), (100, 0.76)] {
            let c = if car == "b" { c * 0.9 } else { c };
            crush += &format!("{car},1270,{v},{c:.6}\n");
        }
    }
    write(dir, "crush/crush.csv", &crush);
    write(
        dir,
        "crush/summary.json",
        r#"{"per_car":[{"car":"a_kitcar","b0_kmh":5.4,"b1_kmh_per_m":120,"r2":0.99}]}"#,
    );
    write(
        dir,
        "scaling/scaling_world.csv",
        "cars,crashing_us_per_car_tick,sleeping_us_per_car_tick\n1,1300,0.4\n2000,1400,0.2\n",
    );
    write(
        dir,
        "scaling/scaling_skin.csv",
        "vertices,kernel_bytes_per_vertex,full_ms,incremental_ms,incremental_vertices,copy_same_bytes_ms\n10000,48,0.1,0.01,2000,0.05\n900000,48,4.0,2.0,300000,2.0\n",
    );
    write(dir, "scaling/summary.json", r#"{"mesh":"fixture car"}"#);
    write(
        dir,
        "bandwidth/bandwidth.csv",
        "cars,reverse_m,impacts_per_car_s,damage_bits_per_car_s,transform_bits_per_car_s,keyframe_bits_per_car_s,baseline_all_points_f32_bits_per_car_s,baseline_full_mesh_bits_per_car_s,converged
1,none,0,0,2069,0,345600,63095040,true
16,8,0.1,1500,1100,0,345600,63095040,true
",
    );
    for s in ["stability", "real-car/stability"] {
        write(dir, &format!("{s}/stability.csv"), STABILITY);
    }
}

#[test]
fn charts_from_a_fixture_writes_every_svg() {
    let from = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    fixture(from.path());
    let output = Command::new(env!("CARGO_BIN_EXE_crumple-lab"))
        .args(["charts", "--from"])
        .arg(from.path())
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(v["charts"].as_array().map(Vec::len), Some(10), "{v}");
    let read = |f: &str| std::fs::read_to_string(out.path().join(f)).unwrap();
    for f in [
        "tradeoff/tradeoff.svg",
        "real-car/tradeoff/tradeoff.svg",
        "crush/crush.svg",
        "scaling/scaling_world.svg",
        "scaling/scaling_skin.svg",
        "bandwidth/bandwidth.svg",
        "stability/stability_xpbd.svg",
        "stability/stability_pbd.svg",
        "real-car/stability/stability_xpbd.svg",
    ] {
        let svg = read(f);
        assert!(svg.starts_with("<svg"), "{f}");
        assert!(!svg.contains(".0\n</text>"), "{f}: a tick ends in .0");
    }
    let t = read("tradeoff/tradeoff.svg");
    for s in [
        "cost per car per tick, µs",
        "RMS vertex error vs reference, mm",
        "\ndefault (63 mm)\n",
        "default: N = 60, XPBD, 4 substeps, alpha 4, k 8: 63.3 mm at 999 µs",
        "error budget 10 mm",
        "fixture car",
    ] {
        assert!(t.contains(s), "tradeoff.svg has no {s:?}");
    }
    let b = read("bandwidth/bandwidth.svg");
    assert!(
        b.contains("\n100M\n") && !b.contains("100000000"),
        "bandwidth ticks"
    );
    let c = read("crush/crush.svg");
    assert!(
        c.contains("a_kitcar ≈ a_wrc (within 2 mm): b0 5.4, b1 120, R² 0.99"),
        "crush: alike cars merged"
    );
    assert!(
        !c.contains("\na_wrc"),
        "crush: a_wrc has no legend entry of its own"
    );
    // Nothing is written into the source folder when --out differs.
    assert!(!from.path().join("tradeoff/tradeoff.svg").exists());
}

#[test]
fn charts_from_an_empty_folder_fails() {
    let from = tempfile::tempdir().unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_crumple-lab"))
        .args(["charts", "--from"])
        .arg(from.path())
        .output()
        .unwrap();
    assert!(!output.status.success());
}
