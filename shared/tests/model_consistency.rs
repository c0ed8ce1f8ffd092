//! The deformation model behaves as one physical body whatever the car's
//! mass, and its contacts hold at any speed: crush does not depend on the
//! mass (stiffness per unit mass), no control point carries 20× another's
//! mass at any level of detail, the dented collision hull neither lifts
//! the car nor tips it over, only the structure pushes a car back from a
//! wall (the wheels never stand on it), and no control point passes through
//! a wall or a post up to 300 km/h.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

mod cars_support;

use crumple_shared::mesh::{default_car, RenderMesh};
use crumple_shared::scenario::{
    crash_model, crash_world, run_crash, run_crash_with, Barrier, CrashConfig,
};
use crumple_shared::world::{CarId, CarInput, World};
use glam::Vec3;

fn world_points(world: &World, car: CarId) -> Vec<Vec3> {
    let s = world.snapshot(car).unwrap();
    world
        .deformable(car)
        .unwrap()
        .positions()
        .iter()
        .map(|p| s.position + s.rotation * *p)
        .collect()
}

#[test]
fn crush_does_not_depend_on_the_cars_mass() {
    let crush = |mass_kg: f32| {
        let cfg = CrashConfig {
            speed_kmh: 56.0,
            mass_kg,
            ..CrashConfig::default()
        };
        run_crash(&default_car(), &cfg).unwrap().residual_crush_m
    };
    let (light, heavy) = (crush(870.0), crush(1570.0));
    assert!(light > 0.3, "crush {light} m at 56 km/h");
    assert!(
        (light - heavy).abs() < 0.03 * light,
        "870 kg: {light} m, 1570 kg: {heavy} m"
    );
}

/// While a car drives into a wall, its body's change of velocity each tick
/// is what its structure's contacts gave it (plus the little the wheels and
/// gravity do). Once the crush reaches the front wheels, which are fixed to
/// the body, their suspension rays reached the wall, took its side for
/// ground and pushed the car back with the suspension's capped force,
/// whatever the car's mass: the 920 kg Evo kitcar at 56 km/h and N = 250
/// took 8.9 g beyond its structure's push at the peak (33.9 g against 25.0),
/// the 1700 kg Evo super500 4.8 g.
#[test]
fn only_the_structure_pushes_a_car_back_from_a_wall() {
    for name in ["evo_kitcar", "evo_super500"] {
        let car = cars_support::trigger(name);
        let cfg = CrashConfig {
            speed_kmh: 56.0,
            control_points: 250,
            mass_kg: car.mass_kg,
            ..CrashConfig::default()
        };
        let (dt, g) = (cfg.sim.dt, 9.81);
        let mut last: Option<f32> = None;
        let mut worst_g = 0.0f32;
        run_crash_with(&car.mesh, &cfg, &mut |world, inputs| {
            let id = inputs[0].0;
            let stats = world.step(inputs);
            let v = world.snapshot(id).unwrap().linvel.x;
            let pushed = world.contact_impulse(id).unwrap().linear_ns.x / car.mass_kg;
            // Every tick that starts with the car moving into the wall (it
            // backs off after).
            if let Some(before) = last.filter(|&b| b > 0.0) {
                worst_g = worst_g.max(((v - before) - pushed).abs() / dt / g);
            }
            last = Some(v);
            stats
        })
        .unwrap();
        assert!(
            worst_g < 1.0,
            "{name}: {worst_g:.2} g beyond what the structure gave"
        );
    }
}

/// The embedded car and every Trigger Rally car.
fn every_car() -> Vec<(String, RenderMesh, f32)> {
    cars_support::fleet()
        .into_iter()
        .map(|c| (c.name, c.mesh, c.mass_kg))
        .collect()
}

/// Issue 7: "no point more than ~20× another's at any N", on every car.
/// Each prism's mass is shared by its three surface corners; sharing each
/// tetrahedron's mass among its own surface corners only (the split that
/// gives one of them a whole tetrahedron) gave the Fox 23.7× and the Evo
/// 22.5× at N = 1000.
#[test]
fn no_point_carries_twenty_times_another_s_mass_at_any_level_of_detail() {
    for (name, mesh, mass_kg) in every_car() {
        for n in [24, 60, 250, 1000] {
            let cfg = CrashConfig {
                control_points: n,
                mass_kg,
                ..CrashConfig::default()
            };
            let m = &crash_model(&mesh, &cfg).unwrap().control.mass;
            let (lo, hi) = m
                .iter()
                .fold((f32::MAX, 0.0f32), |(lo, hi), &x| (lo.min(x), hi.max(x)));
            let sum: f32 = m.iter().sum();
            assert!((sum / mass_kg - 1.0).abs() < 1e-3, "{name} N={n}: {sum} kg");
            assert!(hi / lo < 20.0, "{name} N={n}: masses {lo}..{hi} kg");
        }
    }
}

#[test]
fn a_dented_car_neither_rises_nor_tips_over() {
    for (name, mesh, mass_kg) in every_car() {
        rises_or_tips(&name, &mesh, mass_kg);
    }
}

fn rises_or_tips(name: &str, mesh: &RenderMesh, mass_kg: f32) {
    let cfg = CrashConfig {
        speed_kmh: 56.0,
        mass_kg,
        ..CrashConfig::default()
    };
    let (mut world, car) = crash_world(crash_model(mesh, &cfg).unwrap(), &cfg).unwrap();
    // Settle on the wheels first (the car is spawned a little above them).
    let height = |w: &World| w.snapshot(car).unwrap().position.y;
    let mut before = f32::NAN;
    let mut worst_tilt = 0.0f32;
    for tick in 0..600 {
        let input = if tick < 180 {
            CarInput::default()
        } else {
            CarInput::BRAKE
        };
        world.step(&[(car, input)]);
        if tick == 5 {
            before = height(&world);
        }
        let up = world.snapshot(car).unwrap().rotation * Vec3::Y;
        worst_tilt = worst_tilt.max(up.angle_between(Vec3::Y).to_degrees());
    }
    let after = height(&world);
    let crush = world
        .damage(car)
        .unwrap()
        .points()
        .iter()
        .map(|q| q.to_metres().length())
        .fold(0.0f32, f32::max);
    assert!(crush > 0.3, "{name}: the crash dented the car by {crush} m");
    assert!(
        (after - before).abs() < 0.05,
        "{name}: body height {before} m before, {after} m after the crash"
    );
    assert!(worst_tilt < 45.0, "{name}: tilted {worst_tilt} degrees");
}

fn no_tunnelling(mesh: &RenderMesh, barrier: Barrier, speed_kmh: f32) {
    let cfg = CrashConfig {
        speed_kmh,
        barrier,
        ..CrashConfig::default()
    };
    let model = crash_model(mesh, &cfg).unwrap();
    let face = model.bounds.1.x + cfg.gap_m;
    let (mut world, car) = crash_world(model, &cfg).unwrap();
    for tick in 0..90 {
        world.step(&[(car, CarInput::default())]);
        for (i, p) in world_points(&world, car).iter().enumerate() {
            assert!(p.is_finite(), "{speed_kmh} km/h: point {i} not finite");
            match barrier {
                // The wall is 1 m thick: a point may not be inside it by
                // more than a few cm at the end of a tick, nor beyond it.
                Barrier::Wall => assert!(
                    p.x < face + 0.05,
                    "{speed_kmh} km/h, tick {tick}: point {i} at x {} m, wall face at {face} m",
                    p.x
                ),
                Barrier::Pole { radius_m, offset_m } => {
                    let axis = Vec3::new(face + radius_m, p.y, offset_m);
                    let r = p.distance(axis);
                    assert!(
                        r > radius_m - 0.05,
                        "{speed_kmh} km/h, tick {tick}: point {i} {r} m from the post's axis"
                    );
                }
            }
        }
    }
}

#[test]
fn no_point_passes_through_a_wall_up_to_300_kmh() {
    for v in [100.0, 200.0, 300.0] {
        no_tunnelling(&default_car(), Barrier::Wall, v);
    }
}

#[test]
fn no_point_passes_through_a_post_up_to_300_kmh() {
    let post = Barrier::Pole {
        radius_m: 0.15,
        offset_m: 0.0,
    };
    for v in [56.0, 100.0, 200.0, 300.0] {
        no_tunnelling(&default_car(), post, v);
    }
    // The old contacts let points through the post at 56-100 km/h on the
    // Evo and Fox meshes.
    for (_, mesh, _) in every_car() {
        for v in [56.0, 100.0] {
            no_tunnelling(&mesh, post, v);
        }
    }
}

/// `World::contact_impulse` is the momentum the wall took from the car: over
/// a 56 km/h impact it sums to the car's change of momentum (the wheels roll
/// freely, so nothing else acts along the path), it is zero before the car
/// reaches the wall, and it pushes the car back.
#[test]
fn contact_impulse_is_the_momentum_the_wall_took() {
    let cfg = CrashConfig {
        speed_kmh: 56.0,
        ..CrashConfig::default()
    };
    let model = crash_model(&default_car(), &cfg).unwrap();
    let mass = model.mass_kg;
    let (mut world, car) = crash_world(model, &cfg).unwrap();
    let v0 = world.snapshot(car).unwrap().linvel;
    let mut sum = Vec3::ZERO;
    let mut first_contact = None;
    for tick in 0..60 {
        let stats = world.step(&[(car, CarInput::default())]);
        let j = world.contact_impulse(car).unwrap();
        if stats.contacts == 0 && first_contact.is_none() {
            assert_eq!(j.linear_ns, Vec3::ZERO, "tick {tick}: no contact yet");
        }
        if stats.contacts > 0 {
            first_contact.get_or_insert(tick);
        }
        sum += j.linear_ns;
    }
    assert!(first_contact.is_some(), "the car never reached the wall");
    let dv = world.snapshot(car).unwrap().linvel - v0;
    let taken = mass * dv.x;
    assert!(taken < -0.9 * mass * v0.x, "momentum change {taken} N·s");
    assert!(
        (sum.x - taken).abs() < 0.03 * taken.abs(),
        "contact impulse {sum} N·s, momentum change {taken} N·s"
    );
}
