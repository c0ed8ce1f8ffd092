//! Crash behaviour of the default car against rigid barriers (paper
//! section 5: elastic range, plastic dents, deviation bound).

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use crumple_shared::mesh::default_car;
use crumple_shared::scenario::{run_crash, CrashConfig, CrashReport};

fn crash(speed_kmh: f32) -> CrashReport {
    let cfg = CrashConfig {
        speed_kmh,
        ..CrashConfig::default()
    };
    run_crash(&default_car(), &cfg).unwrap()
}

#[test]
fn head_on_50_kmh_dents_the_front_not_the_rear_and_the_dent_stays() {
    let r = crash(50.0);
    assert!(r.finite && r.max_deviation_ok, "{r:?}");
    // The report is taken after backing off and settling: what is left is
    // plastic.
    assert!(
        r.residual_crush_m > 0.15,
        "residual crush {} m",
        r.residual_crush_m
    );
    assert!(
        r.front_displacement_m >= 10.0 * r.rear_displacement_m,
        "front {} m vs rear {} m",
        r.front_displacement_m,
        r.rear_displacement_m
    );
}

#[test]
fn a_5_kmh_knock_leaves_no_permanent_displacement_above_1_mm() {
    let r = crash(5.0);
    let worst = r
        .damage
        .iter()
        .map(|q| q.to_metres().length())
        .fold(0.0f32, f32::max);
    assert!(worst <= 0.001, "largest permanent displacement {worst} m");
}

#[test]
fn residual_crush_grows_with_impact_speed() {
    let speeds = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0];
    let crush: Vec<f32> = speeds.iter().map(|&v| crash(v).residual_crush_m).collect();
    for (w, v) in crush.windows(2).zip(speeds.windows(2)) {
        assert!(
            w[1] > w[0],
            "crush at {} km/h ({} m) not above {} km/h ({} m): {crush:?}",
            v[1],
            w[1],
            v[0],
            w[0]
        );
    }
}

#[test]
fn same_crash_same_digest() {
    let a = crash(50.0);
    let b = crash(50.0);
    assert_eq!(a.state_digest, b.state_digest);
    assert_eq!(a.damage, b.damage);
}
