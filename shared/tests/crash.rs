//! Crash behaviour against the physical targets of issue 7, on the embedded
//! default car and every Trigger Rally car (one material table for all):
//! a change that moves the physics fails here, not only in a digest.
//!
//! Targets (rigid full-width wall, head-on, N = 60, default solver):
//! - 5 km/h leaves no permanent displacement above 1 mm;
//! - residual crush rises monotonically over 10..100 km/h;
//! - Campbell's line V = b0 + b1·C over 10..100 km/h has R² >= 0.95 and
//!   b0 in 5..12 km/h;
//! - crush at 56 km/h and 100 km/h within the bands of [`TARGETS`];
//! - no NaN, no point at the deviation clamp below 100 km/h, roll and pitch
//!   below 45° (also at 160 and 300 km/h), no energy created and no
//!   rebound faster than the impact.
//!
//! The cars come from the cache that `scripts/fetch-cars.sh` fills.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

mod cars_support;

use cars_support::TestCar;
use crumple_shared::mesh::default_car;
use std::sync::Arc;

use crumple_shared::rng::SplitMix64;
use crumple_shared::scenario::{
    crash_model, run_car_car, run_crash, run_crash_of, run_rebound, run_rollover, run_wall_slide,
    CarCarReport, CrashConfig, CrashReport,
};

/// One row of the checked-in target table: residual crush bands (m) at the
/// table's speeds. Every car has the same physical targets (one material
/// table, constants per unit of what scales); a row per car keeps a car's
/// own band possible without touching the others.
struct Target {
    car: &'static str,
    /// Largest permanent displacement of any control point at 5 km/h, m.
    max_disp_5_m: f32,
    /// Residual crush band at 56 km/h, m.
    crush_56_m: (f32, f32),
    /// Residual crush band at 100 km/h, m: Campbell's line through the
    /// 56 km/h band with b0 in 5..12 km/h gives 1.86..2.0 times the crush at
    /// 56 km/h (0.65..1.5 m), capped by the 1.2 m deviation bound.
    crush_100_m: (f32, f32),
}

const fn target(car: &'static str) -> Target {
    Target {
        car,
        max_disp_5_m: 0.001,
        crush_56_m: (0.35, 0.75),
        crush_100_m: (0.65, 1.2),
    }
}

/// The checked-in table.
const TARGETS: [Target; 10] = [
    target("default"),
    target("cordo_kitcar"),
    target("cordo_super500"),
    target("cordo_wrc"),
    target("evo_kitcar"),
    target("evo_super500"),
    target("evo_wrc"),
    target("fox_kitcar"),
    target("fox_super500"),
    target("fox_wrc"),
];

/// Campbell's b0 band, km/h, and the least R².
const B0_KMH: (f64, f64) = (5.0, 12.0);
const MIN_R2: f64 = 0.95;
/// Largest tilt of the body after a head-on impact, degrees.
const MAX_TILT_DEG: f32 = 45.0;
/// Energy may not grow over the start's kinetic energy by more than this
/// fraction (integration error)...
const ENERGY_TOL: f32 = 0.02;
/// ...plus the energy of a drop of this height (the body settling on its
/// suspension from the spawn height; the springs' energy is not counted), m.
const SETTLE_DROP_M: f32 = 0.01;

/// The largest allowed `max_energy_ratio` at an impact speed.
fn energy_limit(speed_kmh: f32) -> f32 {
    let v = speed_kmh / 3.6;
    1.0 + ENERGY_TOL + 9.81 * SETTLE_DROP_M / (0.5 * v * v)
}

/// The speeds run per car (few, but on every car).
const SPEEDS: [f32; 6] = [5.0, 10.0, 30.0, 56.0, 80.0, 100.0];
/// Speeds above the crush curve at which the body must still stay upright
/// and finite (issue 7: no roll or pitch over 45° at 10-300 km/h).
const HIGH_SPEEDS: [f32; 2] = [160.0, 300.0];

fn crash(car: &TestCar, speed_kmh: f32) -> CrashReport {
    run_crash(
        &car.mesh,
        &CrashConfig {
            speed_kmh,
            mass_kg: car.mass_kg,
            ..CrashConfig::default()
        },
    )
    .unwrap_or_else(|e| panic!("{} at {speed_kmh} km/h: {e}", car.name))
}

/// Runs the table's speeds on one car and returns every target it misses.
fn misses(name: &str) -> Vec<String> {
    let t = TARGETS.iter().find(|t| t.car == name).unwrap();
    let car = if name == "default" {
        cars_support::default()
    } else {
        cars_support::trigger(name)
    };
    let runs: Vec<(f32, CrashReport)> = SPEEDS.iter().map(|&v| (v, crash(&car, v))).collect();
    let high: Vec<(f32, CrashReport)> = HIGH_SPEEDS.iter().map(|&v| (v, crash(&car, v))).collect();
    let at = |v: f32| &runs.iter().find(|(s, _)| *s == v).unwrap().1;
    let mut out = Vec::new();
    let mut check = |ok: bool, what: String| {
        if !ok {
            out.push(what);
        }
    };
    let d5 = at(5.0).max_displacement_m;
    check(
        d5 <= t.max_disp_5_m,
        format!(
            "5 km/h permanent displacement {d5:.4} m > {}",
            t.max_disp_5_m
        ),
    );
    let c56 = at(56.0).residual_crush_m;
    check(
        (t.crush_56_m.0..=t.crush_56_m.1).contains(&c56),
        format!("crush at 56 km/h {c56:.3} m not in {:?}", t.crush_56_m),
    );
    let c100 = at(100.0).residual_crush_m;
    check(
        (t.crush_100_m.0..=t.crush_100_m.1).contains(&c100),
        format!("crush at 100 km/h {c100:.3} m not in {:?}", t.crush_100_m),
    );
    let curve: Vec<(f32, f32)> = runs
        .iter()
        .filter(|(v, _)| *v >= 10.0)
        .map(|(v, r)| (*v, r.residual_crush_m))
        .collect();
    check(
        curve.windows(2).all(|w| w[1].1 > w[0].1),
        format!("crush not monotonic over 10..100 km/h: {curve:?}"),
    );
    let pts: Vec<(f64, f64)> = curve
        .iter()
        .map(|&(v, c)| (f64::from(c), f64::from(v)))
        .collect();
    match crumple_shared::fit::line(&pts) {
        Some(crumple_shared::fit::LineFit { b0, b1, r2 }) => {
            check(
                r2 >= MIN_R2 && (B0_KMH.0..=B0_KMH.1).contains(&b0),
                format!("Campbell b0 {b0:.1} km/h, b1 {b1:.1} km/h/m, R² {r2:.3}"),
            );
        }
        None => check(false, "no Campbell fit".into()),
    }
    for (v, r) in &high {
        check(r.finite, format!("{v} km/h: not finite"));
        check(
            r.max_roll_pitch_deg < MAX_TILT_DEG,
            format!("{v} km/h: roll/pitch {:.1}°", r.max_roll_pitch_deg),
        );
    }
    for (v, r) in &runs {
        check(
            r.finite && r.max_deviation_ok,
            format!("{v} km/h: not finite or beyond the deviation bound"),
        );
        check(
            *v >= 100.0 || r.clamped_points == 0,
            format!(
                "{v} km/h: {} points at the deviation clamp",
                r.clamped_points
            ),
        );
        check(
            r.max_roll_pitch_deg < MAX_TILT_DEG,
            format!("{v} km/h: roll/pitch {:.1}°", r.max_roll_pitch_deg),
        );
        check(
            r.max_energy_ratio <= energy_limit(*v),
            format!(
                "{v} km/h: energy rose to {:.3} × the start's",
                r.max_energy_ratio
            ),
        );
        check(
            r.rebound_speed_ratio <= 1.0,
            format!(
                "{v} km/h: speed after impact {:.3} × the impact speed",
                r.rebound_speed_ratio
            ),
        );
    }
    out
}

/// Every target of the table holds on `name`.
fn assert_targets(name: &str) {
    let m = misses(name);
    assert!(
        m.is_empty(),
        "{name} misses {} targets:\n  {}",
        m.len(),
        m.join("\n  ")
    );
}

macro_rules! car_targets {
    ($($test:ident => $car:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                assert_targets($car);
            }
        )*
    };
}

car_targets! {
    default_car_meets_the_crash_targets => "default",
    cordo_kitcar_meets_the_crash_targets => "cordo_kitcar",
    cordo_super500_meets_the_crash_targets => "cordo_super500",
    cordo_wrc_meets_the_crash_targets => "cordo_wrc",
    evo_kitcar_meets_the_crash_targets => "evo_kitcar",
    evo_super500_meets_the_crash_targets => "evo_super500",
    evo_wrc_meets_the_crash_targets => "evo_wrc",
    fox_kitcar_meets_the_crash_targets => "fox_kitcar",
    fox_super500_meets_the_crash_targets => "fox_super500",
    fox_wrc_meets_the_crash_targets => "fox_wrc",
}

#[test]
fn the_table_covers_every_car() {
    assert_eq!(TARGETS.len(), 1 + cars_support::TRIGGER_CARS.len());
    for name in cars_support::TRIGGER_CARS {
        assert!(TARGETS.iter().any(|t| t.car == name), "{name} has no row");
    }
}

#[test]
fn head_on_50_kmh_dents_the_front_not_the_rear() {
    let r = crash(&cars_support::default(), 50.0);
    assert!(
        r.front_displacement_m >= 10.0 * r.rear_displacement_m,
        "front {} m vs rear {} m",
        r.front_displacement_m,
        r.rear_displacement_m
    );
}

/// The wall holds a share of the control points, not a fixed few: on the
/// default car at 56 km/h 5 points at N = 24, 23 at N = 250 (a coarse front
/// engages in a few large steps). A count that never rose with N (contacts
/// tested on a fixed set of samples) or nothing held (the report not fed)
/// fails here.
#[test]
fn a_finer_level_of_detail_meets_the_wall_with_more_points() {
    let mesh = default_car();
    let held = |n: u32| {
        let cfg = CrashConfig {
            speed_kmh: 56.0,
            control_points: n,
            ..CrashConfig::default()
        };
        run_crash(&mesh, &cfg).unwrap().peak_contact_points
    };
    let (coarse, fine) = (held(24), held(250));
    assert!((2.0..=8.0).contains(&coarse), "N = 24: {coarse} points");
    assert!(
        fine >= 3.0 * coarse,
        "N = 250: {fine} points, N = 24: {coarse}"
    );
}

/// A 5 km/h knock is elastic: the front gives by several centimetres during
/// the impact (8.7 cm on the default car) and springs back to within the
/// 1 mm target; at 56 km/h part of the dynamic crush springs back too
/// (0.67 m at the peak, 0.41 m left).
#[test]
fn the_structure_gives_during_the_impact_and_springs_back() {
    let car = cars_support::default();
    let slow = crash(&car, 5.0);
    assert!(
        slow.peak_crush_m > 0.02 && slow.max_displacement_m <= 0.001,
        "5 km/h: peak crush {:.4} m, left {:.4} m",
        slow.peak_crush_m,
        slow.max_displacement_m
    );
    let hard = crash(&car, 56.0);
    assert!(
        hard.peak_crush_m > hard.residual_crush_m + 0.05,
        "56 km/h: peak crush {:.3} m, residual {:.3} m",
        hard.peak_crush_m,
        hard.residual_crush_m
    );
}

/// The coefficient of restitution (`scenario::run_rebound`: the speed
/// leaving the wall over the impact speed) of `car` at `speed_kmh`.
fn restitution(car: &TestCar, speed_kmh: f32) -> f32 {
    let cfg = CrashConfig {
        speed_kmh,
        mass_kg: car.mass_kg,
        ..CrashConfig::default()
    };
    let r = run_rebound(&car.mesh, &cfg).unwrap();
    r.restitution()
        .unwrap_or_else(|| panic!("{} at {speed_kmh} km/h: still touching the wall", car.name))
}

/// The harder the impact, the more of it the structure keeps: the default
/// car leaves the wall at 0.72 of its impact speed at 5 km/h, 0.53 at
/// 20 km/h and 0.28 at 56 km/h, always backwards and slower than it came.
#[test]
fn the_car_rebounds_less_the_harder_it_hits() {
    let car = cars_support::default();
    let e: Vec<f32> = [5.0, 20.0, 56.0]
        .iter()
        .map(|&v| restitution(&car, v))
        .collect();
    assert!(
        e.iter().all(|&x| x > 0.0 && x < 1.0),
        "restitution at 5, 20, 56 km/h: {e:?}"
    );
    assert!(
        e.windows(2).all(|w| w[1] < w[0]) && e[2] < 0.5,
        "restitution at 5, 20, 56 km/h: {e:?}"
    );
}

/// Asserts that every car of the fleet leaves the wall at `speed_kmh` at
/// most `max` of its impact speed, naming those that do not.
fn assert_rebounds_at_most(speed_kmh: f32, max: f32) {
    let misses: Vec<String> = cars_support::fleet()
        .iter()
        .map(|car| (car, restitution(car, speed_kmh)))
        .filter(|&(_, e)| e > max)
        .map(|(car, e)| format!("{}: {e:.3}", car.name))
        .collect();
    assert!(
        misses.is_empty(),
        "restitution at {speed_kmh} km/h above {max}: {misses:?}"
    );
}

/// Published barrier and car-to-car tests rebound at about 0.1 of the
/// closing speed at medium and high speed (Howard et al., SAE 931842;
/// Monson & Germane, SAE 1999-01-0097, over NHTSA's crash tests: it falls as
/// the speed rises). Asks for at most 0.2 at 56 km/h on every car. Fails
/// today: the structure is too elastic (`crumple-lab crush`,
/// `restitution_at_56_kmh`): 0.28 (default car), 0.31 (Cordos), 0.36
/// (Evos), 0.30 (Fox kitcar and WRC); only the Fox super500 meets it (0.18).
#[test]
#[ignore = "issue 7 (not met): restitution 0.18-0.36 at 56 km/h, real cars about 0.1"]
fn a_56_kmh_crash_rebounds_as_little_as_a_real_cars() {
    assert_rebounds_at_most(56.0, 0.2);
}

/// Low-speed collisions (velocity changes of 3-8 km/h) rebound at 0.2-0.4
/// (Howard et al., SAE 931842, with factory bumpers): a knock is far from
/// elastic, though it leaves no damage. Asks for at most 0.5 at 5 km/h on
/// every car. Fails today: nothing in the model dissipates a knock
/// (`restitution_at_5_kmh`): 0.72 (default car), 0.88 (Cordos), 0.91
/// (Evos), 0.77 (Foxes).
#[test]
#[ignore = "issue 7 (not met): restitution 0.72-0.91 at 5 km/h, real cars 0.2-0.4"]
fn a_5_kmh_knock_rebounds_as_little_as_a_real_cars() {
    assert_rebounds_at_most(5.0, 0.5);
}

#[test]
fn same_crash_same_digest() {
    let car = cars_support::default();
    let a = crash(&car, 50.0);
    let b = crash(&car, 50.0);
    assert_eq!(a.state_digest, b.state_digest);
    assert_eq!(a.damage, b.damage);
}

/// The dolly rollover (FMVSS 208 / SAE J2114: rolled 23°, the low side's
/// tyres tripped by the flange when the dolly stops from 48 km/h) rolls a
/// production car (the default car, static stability factor 1.40) and a
/// rally car whose centre of mass is low for its track (the Evo WRC, 2.73;
/// thrown sideways without the trip it tilted 26° and fell back): each
/// turns past 90°, stays finite and within the deviation bound, never gains
/// energy, and no point is displaced by 0.2 m or more (far from the 1.2 m
/// clamp); the car whose centre of mass is higher for its track rolls
/// further (2.8 turns against 0.9).
#[test]
fn the_dolly_rolls_a_production_car_and_a_low_rally_car_and_they_stay_whole() {
    let mut turns = Vec::new();
    for (car, ssf) in [
        (cars_support::default(), 1.0..1.5),
        (cars_support::trigger("evo_wrc"), 2.5..3.0),
    ] {
        let cfg = CrashConfig {
            mass_kg: car.mass_kg,
            ..CrashConfig::default()
        };
        let r = run_rollover(&car.mesh, &cfg).unwrap();
        let name = &car.name;
        let factor = r.static_stability_factor;
        assert!(
            ssf.contains(&factor),
            "{name}: static stability factor {factor}"
        );
        assert!(
            r.rolled && r.rollover_finite && r.run.clamped_points == 0,
            "{name}: tilt {:.0}°, finite {}, clamped {}",
            r.run.max_roll_pitch_deg,
            r.rollover_finite,
            r.run.clamped_points
        );
        assert!(
            r.run.max_energy_ratio <= 1.01 && r.run.max_displacement_m < 0.2,
            "{name}: energy ratio {:.3}, largest displacement {:.3} m",
            r.run.max_energy_ratio,
            r.run.max_displacement_m
        );
        turns.push(r.turns);
    }
    assert!(
        turns[0] > 2.0 * turns[1] && turns[1] > 0.5,
        "turns {turns:?}"
    );
}

/// Two identical cars head-on at 50 km/h each are, by symmetry, each a car
/// stopped by a rigid wall at the plane between them: the two crush alike
/// and each car's peak deceleration is within 25 % of one car's into the
/// wall at 50 km/h (`crumple-lab scenes`: 0.91-0.98 times on the ten cars).
/// "Alike" is within 10 %: each car meets the other's points mirrored
/// (its front left against the other's front right), and the shell's
/// tetrahedra are not mirror-symmetric (the same points numbered otherwise
/// crush 7-24 % apart, `crumple-lab crush`); the ten cars' pairs crush
/// 0.5-3.5 % apart. Meeting the other car's collision hull, which lags the
/// crush by up to four ticks, with both cars' passes pushing their bodies
/// whole, the cars decelerated 2.2-2.5 times as hard as into the wall
/// (1.27 on the Foxes) and two Evo Super 500s crushed 0.31 and 0.39 m.
#[test]
fn identical_cars_head_on_crush_alike_and_stop_as_against_a_wall() {
    let mut missed = Vec::new();
    for car in [
        cars_support::default(),
        cars_support::trigger("evo_super500"),
        cars_support::trigger("fox_wrc"),
    ] {
        let cfg = CrashConfig {
            mass_kg: car.mass_kg,
            ..CrashConfig::default()
        };
        let cc = run_car_car(&car.mesh, &cfg).unwrap();
        let [a, b] = [&cc.cars[0], &cc.cars[1]];
        let spread = (a.residual_crush_m - b.residual_crush_m).abs()
            / (0.5 * (a.residual_crush_m + b.residual_crush_m));
        if !(a.residual_crush_m > 0.1 && spread < 0.10) {
            missed.push(format!(
                "{}: the two cars crush {:.3} and {:.3} m",
                car.name, a.residual_crush_m, b.residual_crush_m
            ));
        }
        for (k, r) in [a, b].into_iter().enumerate() {
            let pulse = r.peak_decel_g / cc.wall.peak_decel_g;
            if !(0.75..1.25).contains(&pulse) {
                missed.push(format!(
                    "{} car {}: peak deceleration {:.1} g head-on against {:.1} g into the wall",
                    car.name,
                    k + 1,
                    r.peak_decel_g,
                    cc.wall.peak_decel_g
                ));
            }
        }
    }
    assert!(missed.is_empty(), "{}", missed.join("\n"));
}

/// Two default cars head-on at 50-300 km/h each stay on their wheels (no car
/// past 45°; measured 1.2-34.2°, the most at 300 km/h). A point of one car
/// inside the convex shape over the other's points (which spans the other's
/// chin and dents) was stopped as crushed solid although it was not at its
/// deviation limit, and against the other car as if that car stood still:
/// at 150 km/h each one point under the nose threw its car 10 m/s
/// downwards and the other car over (174.2°).
#[test]
fn default_cars_head_on_stay_on_their_wheels_up_to_300_kmh() {
    let car = cars_support::default();
    let mut missed = Vec::new();
    for speed_kmh in [50.0, 100.0, 150.0, 200.0, 300.0] {
        let cfg = CrashConfig {
            mass_kg: car.mass_kg,
            speed_kmh,
            ..CrashConfig::default()
        };
        let cc = run_car_car(&car.mesh, &cfg).unwrap();
        missed.extend(tipped_over(&format!("{speed_kmh} km/h"), &cc));
    }
    assert!(missed.is_empty(), "{}", missed.join("\n"));
}

/// The cars of a head-on crash (`label` says which) that pitched or rolled
/// past 45° or did not stay finite; prints every car's largest pitch or
/// roll (`cargo test -- --nocapture` shows the figures the docs quote).
fn tipped_over(label: &str, cc: &CarCarReport) -> Vec<String> {
    let mut out = Vec::new();
    for (k, r) in cc.cars.iter().enumerate() {
        let line = format!(
            "{label} car {}: pitched or rolled {:.1}°, finite {}",
            k + 1,
            r.max_roll_pitch_deg,
            r.finite
        );
        println!("{line}");
        if r.max_roll_pitch_deg.is_nan() || r.max_roll_pitch_deg >= 45.0 || !r.finite {
            out.push(line);
        }
    }
    out
}

/// Two identical cars head-on at 100 km/h each stay on their wheels: no car
/// pitches or rolls past 45° (as no car does into the rigid wall at
/// 10-300 km/h). Fails today on the Cordo WRC (one car 178.9°, the other
/// 38.2°) and the Fox WRC (59.4° and 42.0°); the default car keeps 1.2°. Both noses
/// rise together and both cars are lifted (the Cordo's centres of mass to
/// 1.3-1.8 m), which the stale-hull contact this replaced did not do at
/// this speed (4-28°), though it did at 150-200 km/h. Measured per tick
/// (`World::contact_impulse`, Cordo and Fox, the first three ticks of
/// contact): head-on the fronts push each car back 0.2 m above its centre
/// of mass (Trigger Rally puts it at 9-13 % of the body's height), 2.1-3.7
/// kN·m·s a tick nose-up, with no vertical push (both fronts rise together,
/// so nothing slides between them); into the wall the torque is 1.1-1.7
/// kN·m·s and the wall's friction on the front sliding up it pushes the
/// car down by 0.9 kN·s a tick. The default car, whose centre of mass is
/// near where the fronts meet, gets under 0.8 kN·m·s.
#[test]
#[ignore = "issue 7 open: head-on at 100 km/h each the Cordo WRC pitches over (one car 178.9°, the other 38.2°) and the Fox WRC to 59.4° (the default car 1.2°): their fronts meet about 0.2 m above their low centres of mass; the stale-hull contact kept 4-28° at this speed"]
fn head_on_at_100_kmh_the_cars_stay_on_their_wheels() {
    let mut missed = Vec::new();
    for car in [
        cars_support::default(),
        cars_support::trigger("cordo_wrc"),
        cars_support::trigger("fox_wrc"),
    ] {
        let cfg = CrashConfig {
            mass_kg: car.mass_kg,
            speed_kmh: 100.0,
            ..CrashConfig::default()
        };
        let cc = run_car_car(&car.mesh, &cfg).unwrap();
        missed.extend(tipped_over(&car.name, &cc));
    }
    assert!(missed.is_empty(), "{}", missed.join("\n"));
}

/// The car-car equivalence holds at every level of detail, not only at the
/// default 60 points: two identical cars head-on at 50 km/h each crush
/// within 20 % of one car into the wall at N = 24, 60 and 250 (measured
/// 1.02, 1.05 and 1.09 on the default car, 0.87, 1.04 and 1.12 on the Fox
/// WRC). Met at the other car's convex shape alone, a dented (concave)
/// front was met where the shape spans the dent, in front of the real
/// surface, and the ratio grew with N (1.02, 1.17 and 1.31 at N = 60, 250
/// and 1000 on the default car; 1.22 at N = 250 on the Fox).
#[test]
fn car_car_matches_the_wall_at_every_level_of_detail() {
    let mut missed = Vec::new();
    for car in [cars_support::default(), cars_support::trigger("fox_wrc")] {
        for n in [24, 60, 250] {
            let cfg = CrashConfig {
                mass_kg: car.mass_kg,
                control_points: n,
                ..CrashConfig::default()
            };
            let cc = run_car_car(&car.mesh, &cfg).unwrap();
            let ratio = cc.car_car_to_wall_crush_ratio;
            println!(
                "{} at N = {n}: car-car/wall crush ratio {ratio:.3}",
                car.name
            );
            if !(0.8..1.2).contains(&ratio) {
                missed.push(format!(
                    "{} at N = {n}: car-car crush {:.3}/{:.3} m, wall {:.3} m, ratio {ratio:.3}",
                    car.name,
                    cc.cars[0].residual_crush_m,
                    cc.cars[1].residual_crush_m,
                    cc.wall.residual_crush_m
                ));
            }
        }
    }
    assert!(missed.is_empty(), "{}", missed.join("\n"));
}

/// The paper's other scenes on the default car: two cars head-on at 50 km/h
/// each crush within ±20 % of one car into the wall at 50 km/h; a slide
/// along a wall at 60 km/h and 10° dents the side and leaves the front
/// within 2 cm; a rollover off the dolly dents the roof and stays finite.
#[test]
#[ignore = "issue 7 open: the slide's front moves 2.3 cm (target 2 cm); the dolly rolls the car and its roof crush is 0.7 mm (the mean drop of the top quarter; the other cars -3.9 to +0.3 mm, crumple-lab scenes)"]
fn paper_scenes_on_the_default_car() {
    let mesh = default_car();
    let cfg = |v: f32| CrashConfig {
        speed_kmh: v,
        ..CrashConfig::default()
    };
    let mut missed = Vec::new();
    let cc = run_car_car(&mesh, &cfg(50.0)).unwrap();
    let ratio = cc.car_car_to_wall_crush_ratio;
    if !(0.8..=1.2).contains(&ratio) {
        missed.push(format!(
            "car_car_to_wall_crush_ratio {ratio:.3} (cars {:.3}/{:.3} m, wall {:.3} m)",
            cc.cars[0].residual_crush_m, cc.cars[1].residual_crush_m, cc.wall.residual_crush_m
        ));
    }
    for r in cc.cars.iter().chain([&cc.wall]) {
        if !(r.finite && r.max_energy_ratio <= energy_limit(50.0)) {
            missed.push(format!(
                "car-car: finite {}, energy ratio {:.3}",
                r.finite, r.max_energy_ratio
            ));
        }
    }
    let s = run_wall_slide(&mesh, &cfg(60.0), 10.0).unwrap();
    if s.slide_front_crush_m.abs() > 0.02 || s.slide_side_dent_m <= 0.0 {
        missed.push(format!(
            "slide_front_crush_m {:.3}, slide_side_dent_m {:.3}",
            s.slide_front_crush_m, s.slide_side_dent_m
        ));
    }
    let r = run_rollover(&mesh, &cfg(80.0)).unwrap();
    if !(r.rollover_finite && r.rolled && r.rollover_roof_crush_m > 0.0) {
        missed.push(format!(
            "rollover_roof_crush_m {:.4}, rollover_finite {}, rolled {}, max tilt {:.0}°",
            r.rollover_roof_crush_m, r.rollover_finite, r.rolled, r.run.max_roll_pitch_deg
        ));
    }
    assert!(missed.is_empty(), "{}", missed.join("\n"));
}

/// The same control points numbered in another order are the same car, so
/// its crush at 56 km/h (N = 60) may move by at most 2 % (the elements'
/// projection order alone, which a renumbering also changes, moved it by
/// under 1 % in a probe that shuffled the prisms and kept the numbers).
#[test]
#[ignore = "issue 7 open: the numbering decides how each prism is split into three tetrahedra, and that moves the crush: renumbered, the default car gives 0.433-0.513 m against 0.412 m (+5 to +24 %), the Cordo WRC +5 to +15 %, the Evo WRC -8 to +16 %, the Fox WRC -6 to +8 %"]
fn the_crush_does_not_depend_on_how_the_control_points_are_numbered() {
    let mut missed = Vec::new();
    for car in [
        cars_support::default(),
        cars_support::trigger("cordo_wrc"),
        cars_support::trigger("evo_wrc"),
        cars_support::trigger("fox_wrc"),
    ] {
        let cfg = CrashConfig {
            speed_kmh: 56.0,
            mass_kg: car.mass_kg,
            ..CrashConfig::default()
        };
        let model = crash_model(&car.mesh, &cfg).unwrap();
        let base = run_crash_of(model.clone(), &cfg).unwrap();
        for seed in 1..=4 {
            let order = SplitMix64::new(seed).permutation(model.control.len() as u32);
            let re = Arc::new(model.relabeled(&order).unwrap());
            let r = run_crash_of(re, &cfg).unwrap();
            let dev = (r.residual_crush_m - base.residual_crush_m) / base.residual_crush_m;
            if dev.abs() > 0.02 {
                missed.push(format!(
                    "{} seed {seed}: {:.3} m against {:.3} m ({:+.1} %)",
                    car.name,
                    r.residual_crush_m,
                    base.residual_crush_m,
                    dev * 100.0
                ));
            }
        }
    }
    assert!(missed.is_empty(), "{}", missed.join("\n"));
}
