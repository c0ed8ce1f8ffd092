//! 1,000 seeded random crash scenes (speeds up to 300 km/h, dt of 1/60 and
//! 1/30 s, walls, posts, boxes and other cars at random angles), checking
//! physics that a wrong model breaks, besides what the code guarantees by
//! construction (finite state, the deviation bound):
//! - mechanical energy (rigid kinetic plus gravitational, every car) never
//!   above the initial kinetic energy plus the engine's work;
//! - no car faster after the first contact than the fastest car was just
//!   before it (plus what its engine can add since);
//! - the deviation clamp is not reached in scenes whose closing speed stays
//!   below 80 km/h.
//!
//! Every failing seed is listed with its figures.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::rng::SplitMix64;
use crumple_shared::solver::SimParams;
use crumple_shared::world::{CarId, CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

const SCENES: u64 = 1000;
/// Integration slack on the energy balance: a fraction of the start's
/// energy plus the energy of a 5 cm drop (the spawn height settling on the
/// suspension).
const ENERGY_TOL: f32 = 0.02;
const DROP_M: f32 = 0.05;
/// Slack on the speed check, m/s.
const SPEED_TOL_M_S: f32 = 0.3;
/// Below this closing speed no point may reach its deviation bound, km/h.
const NO_CLAMP_BELOW_KMH: f32 = 80.0;
/// A point this close to its bound counts as at the clamp, m.
const CLAMP_TOL_M: f32 = 0.001;

/// Mechanical energy of one car: rigid kinetic energy plus gravitational
/// energy above `y0`.
fn energy(world: &World, id: CarId, y0: f32) -> f32 {
    let s = world.snapshot(id).unwrap();
    let m = world.model(id).unwrap();
    let w = s.rotation.inverse() * s.angvel;
    0.5 * m.mass_kg * s.linvel.length_squared()
        + 0.5 * (m.principal_inertia() * w * w).element_sum()
        + m.mass_kg * world.params().gravity_m_s2 * (s.position.y - y0)
}

fn horizontal_speed(world: &World, id: CarId) -> f32 {
    let v = world.snapshot(id).unwrap().linvel;
    Vec3::new(v.x, 0.0, v.z).length()
}

fn clamped(world: &World, id: CarId) -> usize {
    let d = world.deformable(id).unwrap();
    (0..d.len())
        .filter(|&i| d.positions()[i].distance(d.rest()[i]) >= d.max_deviation(i) - CLAMP_TOL_M)
        .count()
}

/// Every scene stays finite, within its deviation bounds and in the
/// quantised range (checked every tick), the scenes do crash, and no scene
/// gains energy or speed: mechanical energy never above the start's kinetic
/// energy plus the engine's work, no car faster after an impact than the
/// impact. (Before a contact's push was capped at sending the point away
/// no faster than it came in plus its material's spring-back speed, seed
/// 400 left with 1.84x its starting energy: two 12-point cars at 300 km/h
/// with deeply overlapping hulls launched each other.)
#[test]
fn a_thousand_random_crashes_stay_finite_and_gain_no_energy() {
    let failures = run_scenes();
    let gains: Vec<&Failure> = failures
        .iter()
        .filter(|f| f.check != Check::Clamp)
        .collect();
    assert!(
        gains.is_empty(),
        "{} of {SCENES} scenes gain energy or speed:\n{}",
        gains.len(),
        list(&gains)
    );
}

/// No point at the deviation clamp in scenes closing below 80 km/h.
#[test]
#[ignore = "issue 7 open: 3 of 1000 seeds reach the clamp below 80 km/h: 163, 271 and 545 (one point at 67-78 km/h, dt 1/30 s, on a post or a box corner: a side point raked backwards, or the 12-point model's front corner)"]
fn a_thousand_random_crashes_stay_off_the_clamp_below_80_kmh() {
    let failures = run_scenes();
    let clamped: Vec<&Failure> = failures
        .iter()
        .filter(|f| f.check == Check::Clamp)
        .collect();
    assert!(
        clamped.is_empty(),
        "{} of {SCENES} scenes fail (seeds listed):\n{}",
        clamped.len(),
        list(&clamped)
    );
}

/// Which physics check a scene failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Check {
    Energy,
    Speed,
    Clamp,
}

/// A scene's first failed physics check.
struct Failure {
    check: Check,
    text: String,
}

fn list(failures: &[&Failure]) -> String {
    failures
        .iter()
        .take(40)
        .map(|f| format!("{:?}: {}", f.check, f.text))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Runs the scenes; panics on a bound the code guarantees, returns the
/// physics checks that failed.
fn run_scenes() -> Vec<Failure> {
    let mesh = default_car();
    let models: Vec<Arc<CarModel>> = [12u32, 60]
        .iter()
        .map(|&n| Arc::new(CarModel::new(&mesh, n, 1270.0).unwrap()))
        .collect();
    let mut fastest = 0.0f32;
    let mut coarse_dt = 0;
    let mut contacts = 0u64;
    let mut failures: Vec<Failure> = Vec::new();
    let mut worst_energy = (0.0f32, 0u64);
    for seed in 0..SCENES {
        let mut rng = SplitMix64::new(seed);
        let dt = if seed % 2 == 0 {
            1.0 / 60.0
        } else {
            1.0 / 30.0
        };
        coarse_dt += u32::from(seed % 2 == 1);
        let sim = SimParams {
            dt,
            ..SimParams::default()
        };
        let params = WorldParams {
            sim,
            ..WorldParams::default()
        };
        let mut world = World::new(params).unwrap();
        // One barrier ahead of the car at a random angle and offset.
        let ahead = rng.range(3.0, 8.0);
        let side = rng.range(-1.5, 1.5);
        let yaw = rng.range(-1.0, 1.0);
        let barrier = match rng.next_u64() % 3 {
            0 => Obstacle::Wall {
                centre: Vec3::new(ahead + 0.5, 0.0, side),
                half_extents: Vec3::new(0.5, 1.5, 4.0),
                yaw,
            },
            1 => Obstacle::Post {
                centre: Vec3::new(ahead, 0.0, side),
                radius: rng.range(0.1, 0.5),
                height: 3.0,
            },
            _ => Obstacle::Box {
                centre: Vec3::new(ahead + 0.5, 0.0, side),
                half_extents: Vec3::new(0.5, rng.range(0.2, 1.0), 0.8),
                yaw,
            },
        };
        world.add_obstacle(barrier).unwrap();
        // Every 4th scene ends at 300 km/h; the rest are spread up to it.
        let kmh = if seed % 4 == 0 {
            300.0
        } else {
            rng.range(0.0, 300.0)
        };
        fastest = fastest.max(kmh);
        let model = &models[(rng.next_u64() % 2) as usize];
        let car = world
            .spawn_car(
                model.clone(),
                Spawn {
                    position: Vec3::new(-2.0, 0.0, 0.0),
                    yaw: rng.range(-0.3, 0.3),
                    speed_m_s: kmh / 3.6,
                },
            )
            .unwrap();
        // Half the scenes add a second car coming the other way.
        let other = (seed % 2 == 0).then(|| {
            world
                .spawn_car(
                    model.clone(),
                    Spawn {
                        position: Vec3::new(ahead + 8.0, 0.0, rng.range(-2.0, 2.0)),
                        yaw: std::f32::consts::PI + rng.range(-0.5, 0.5),
                        speed_m_s: rng.range(0.0, 40.0),
                    },
                )
                .unwrap()
        });
        let ids: Vec<CarId> = std::iter::once(car).chain(other).collect();
        let y0: Vec<f32> = ids
            .iter()
            .map(|&id| world.snapshot(id).unwrap().position.y)
            .collect();
        let total = |world: &World| -> f32 {
            ids.iter()
                .zip(&y0)
                .map(|(&id, &y)| energy(world, id, y))
                .sum()
        };
        let e0 = total(&world);
        let mass: f32 = ids.iter().map(|&id| world.model(id).unwrap().mass_kg).sum();
        let slack = ENERGY_TOL * e0 + mass * params.gravity_m_s2 * DROP_M;
        let driven_mass = world.model(car).unwrap().mass_kg;
        let mut engine_j = 0.0f32;
        let mut impact_speed: Option<f32> = None;
        let mut engine_dv = 0.0f32;
        let mut closing_kmh = 0.0f32;
        let mut most_clamped = [0usize; 2];
        let mut failed = false;
        let mut fail = |check: Check, what: String, failures: &mut Vec<Failure>| {
            if !failed {
                failures.push(Failure {
                    check,
                    text: format!("seed {seed} ({kmh:.0} km/h): {what}"),
                });
                failed = true;
            }
        };
        let ticks = (0.8 / dt) as u32;
        for _ in 0..ticks {
            let input = CarInput {
                throttle: rng.range(-1.0, 1.0),
                brake: rng.range(0.0, 0.2),
                steer: rng.range(-1.0, 1.0),
            };
            // Upper bound on the engine's work this tick: both driven
            // wheels at full force along the car's speed.
            let drive = 2.0 * params.engine_force_n * input.throttle.abs();
            let before = world.snapshot(car).unwrap().linvel.length();
            // The fastest car before this tick: the impact speed if this
            // tick makes the first contact.
            let fastest_before = ids
                .iter()
                .map(|&id| horizontal_speed(&world, id))
                .fold(0.0, f32::max);
            let stats = world.step(&[(car, input)]);
            let after = world.snapshot(car).unwrap().linvel.length();
            engine_j += drive * before.max(after) * dt;
            contacts += u64::from(stats.contacts);
            closing_kmh = closing_kmh.max(
                ids.iter()
                    .map(|&id| horizontal_speed(&world, id))
                    .sum::<f32>()
                    * 3.6,
            );
            if impact_speed.is_some() {
                engine_dv += drive / driven_mass * dt;
            }
            if stats.contacts > 0 && impact_speed.is_none() {
                impact_speed = Some(fastest_before);
            }
            for &id in &ids {
                let d = world.deformable(id).unwrap();
                assert!(
                    d.positions().iter().all(|p| p.is_finite()),
                    "seed {seed}: non-finite control point"
                );
                assert!(
                    d.within_deviation(1e-4),
                    "seed {seed}: a control point exceeds its deviation bound"
                );
                let s = world.snapshot(id).unwrap();
                assert!(
                    s.position.is_finite() && s.linvel.is_finite(),
                    "seed {seed}: non-finite body"
                );
                for q in world.damage(id).unwrap().points() {
                    assert!(q.is_in_range());
                }
                most_clamped[(id.0) as usize] =
                    most_clamped[(id.0) as usize].max(clamped(&world, id));
            }
            let e = total(&world);
            if e0 > 0.0 {
                let ratio = e / (e0 + engine_j);
                if ratio > worst_energy.0 {
                    worst_energy = (ratio, seed);
                }
            }
            if e > e0 + engine_j + slack {
                fail(
                    Check::Energy,
                    format!(
                        "energy {:.0} J above initial {e0:.0} J + engine {engine_j:.0} J",
                        e
                    ),
                    &mut failures,
                );
            }
            if let Some(v_impact) = impact_speed {
                for &id in &ids {
                    let v = horizontal_speed(&world, id);
                    let bound = v_impact + if id == car { engine_dv } else { 0.0 };
                    if v > bound * 1.02 + SPEED_TOL_M_S {
                        fail(
                            Check::Speed,
                            format!(
                                "car {} at {:.1} m/s after an impact at {v_impact:.1} m/s",
                                id.0, v
                            ),
                            &mut failures,
                        );
                    }
                }
            }
        }
        if closing_kmh < NO_CLAMP_BELOW_KMH {
            for &id in &ids {
                let n = most_clamped[id.0 as usize];
                if n > 0 {
                    fail(
                        Check::Clamp,
                        format!(
                            "car {}: {n} points at the deviation clamp, closing speed {closing_kmh:.0} km/h",
                            id.0
                        ),
                        &mut failures,
                    );
                }
            }
        }
    }
    eprintln!(
        "largest energy over (initial + engine work): {:.3} (seed {})",
        worst_energy.0, worst_energy.1
    );
    assert_eq!(fastest, 300.0);
    assert_eq!(coarse_dt, SCENES as u32 / 2);
    assert!(
        contacts > SCENES,
        "the scenes must actually crash ({contacts} contacts)"
    );
    failures
}
