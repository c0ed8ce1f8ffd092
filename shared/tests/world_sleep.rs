//! Only what the scene needs is simulated: a settled car that touches
//! nothing sleeps (no substeps), and wakes when another car hits it.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::world::{CarInput, CarModel, Spawn, World, WorldParams};
use glam::Vec3;

#[test]
fn a_parked_car_sleeps_and_a_crash_wakes_and_dents_it() {
    let model = Arc::new(CarModel::new(&default_car(), 60, 1270.0).unwrap());
    let mut w = World::new(WorldParams::default()).unwrap();
    let parked = w
        .spawn_car(
            model.clone(),
            Spawn {
                position: Vec3::ZERO,
                yaw: 0.0,
                speed_m_s: 0.0,
            },
        )
        .unwrap();
    let hold = CarInput::BRAKE;
    let mut slept_at = None;
    for t in 0..600 {
        w.step(&[(parked, hold)]);
        if w.is_asleep(parked).unwrap() {
            slept_at = Some(t);
            break;
        }
    }
    let slept_at = slept_at.expect("a parked car must fall asleep");
    assert!(slept_at < 120, "fell asleep only after {slept_at} ticks");
    for _ in 0..30 {
        let stats = w.step(&[]);
        assert_eq!(stats.deforming_cars, 0, "a sleeping car runs no substeps");
        assert_eq!(stats.substeps, 0);
    }
    assert!(w
        .damage(parked)
        .unwrap()
        .points()
        .iter()
        .all(|q| q.0 == [0; 3]));

    // A second car drives into the sleeping car's side at 40 km/h.
    let bullet = w
        .spawn_car(
            model,
            Spawn {
                position: Vec3::new(0.0, 0.0, -6.0),
                yaw: -std::f32::consts::FRAC_PI_2,
                speed_m_s: 40.0 / 3.6,
            },
        )
        .unwrap();
    let mut woke = false;
    for _ in 0..120 {
        w.step(&[(parked, hold)]);
        woke |= !w.is_asleep(parked).unwrap();
    }
    assert!(woke, "the struck car must wake");
    let dent = |id| {
        w.damage(id)
            .unwrap()
            .points()
            .iter()
            .map(|q| q.to_metres().length())
            .fold(0.0f32, f32::max)
    };
    // Both structures give where they meet: the struck side dents for good
    // (3.8 cm), and the striking nose more (16.1 cm), its shell (the
    // crumple zone between the bumper and the rigid inner layer) being
    // about twice as deep as the side's. Met only by its own points, the
    // flat side took none of the striker's nose, which lies between them,
    // and kept 0.4 mm.
    println!(
        "struck side dent {:.3} m, striking nose dent {:.3} m",
        dent(parked),
        dent(bullet)
    );
    assert!(dent(parked) > 0.02, "struck car dent {} m", dent(parked));
    assert!(
        dent(bullet) > dent(parked),
        "striking car dent {} m, struck side {} m",
        dent(bullet),
        dent(parked)
    );
}
