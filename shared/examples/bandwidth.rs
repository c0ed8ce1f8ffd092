//! Downstream bandwidth of the replication protocol per car and receiver, for
//! damage and transforms separately, with cars at rest, driving and crashing
//! repeatedly, against two baselines computed in the same run: every control
//! point as f32 every tick, and the full high-detail mesh every tick. Also the
//! keyframe size a late joiner receives per damaged car.
//!
//! Runs the sans-IO sessions over the simulated link (no sockets), so the
//! figures are exact byte counts of what the server hands to QUIC (QUIC's own
//! headers not included).
//!
//! `cargo run --release -p crumple-shared --example bandwidth -- --cars 8 --seconds 10`

#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use clap::Parser;
use crumple_shared::mesh::default_car;
use crumple_shared::session::sim_link::{Impairment, SimPipe};
use crumple_shared::session::{
    Channel, ClientSession, ServerEvent, ServerSession, SessionParams, SessionStats,
};
use crumple_shared::world::{CarId, CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

#[derive(Debug, Parser)]
struct Args {
    /// Cars in the scene.
    #[arg(long, default_value_t = 8)]
    cars: u32,
    /// Seconds per phase.
    #[arg(long, default_value_t = 10.0)]
    seconds: f32,
    /// Control points per car.
    #[arg(long, default_value_t = 60)]
    control_points: u32,
    /// Datagram loss on the link.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Phase {
    Rest,
    Driving,
    Crashing,
}

struct Link {
    server: ServerSession,
    client: ClientSession,
    down: SimPipe,
    up: SimPipe,
}

impl Link {
    fn new(id: u32, impair: Impairment) -> Self {
        Self {
            server: ServerSession::new(id, SessionParams::default()),
            client: ClientSession::new(String::new()),
            down: SimPipe::new(impair, 2 * u64::from(id) + 1),
            up: SimPipe::new(impair, 2 * u64::from(id) + 2),
        }
    }

    fn exchange(&mut self, world: &World, now: u64) {
        for t in self.up.deliver(now) {
            let _ = match t.channel {
                Channel::Stream => self.server.handle_stream(&t.bytes),
                Channel::Datagram => self.server.handle_datagram(&t.bytes),
            };
        }
        while let Some(e) = self.server.poll_event() {
            if let ServerEvent::Hello { .. } = e {
                self.server.accept(None, world);
            }
        }
        self.server.on_tick(world);
        while let Some(t) = self.server.poll_transmit(1200) {
            self.down.send(now, t);
        }
        for t in self.down.deliver(now) {
            let _ = match t.channel {
                Channel::Stream => self.client.handle_stream(&t.bytes),
                Channel::Datagram => self.client.handle_datagram(&t.bytes),
            };
        }
        while self.client.poll_event().is_some() {}
        while let Some(t) = self.client.poll_transmit(1200) {
            self.up.send(now, t);
        }
    }
}

/// Cars in a row, each facing its own wall 12 m ahead.
fn scene(args: &Args, model: &Arc<CarModel>) -> World {
    let mut w = World::new(WorldParams::default()).unwrap_or_else(|e| panic!("{e}"));
    for i in 0..args.cars {
        let z = i as f32 * 6.0;
        w.add_obstacle(Obstacle::Wall {
            centre: Vec3::new(14.0, 0.0, z),
            half_extents: Vec3::new(0.5, 1.5, 2.5),
            yaw: 0.0,
        })
        .unwrap_or_else(|e| panic!("{e}"));
        w.spawn_car(
            model.clone(),
            Spawn {
                position: Vec3::new(0.0, 0.0, z),
                yaw: 0.0,
                speed_m_s: 0.0,
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
    }
    w
}

/// Impacts counted in the crashing phase.
static IMPACTS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// What each car is doing in the crashing phase.
#[derive(Clone, Copy, PartialEq)]
enum Charge {
    /// Full throttle at the wall.
    Charging,
    /// Reversing after a hit.
    Reversing,
}

/// The phase's driving policy for car `i` at `tick`.
fn input(phase: Phase, world: &World, i: u32, tick: u64, charge: &mut Charge) -> CarInput {
    let Ok(s) = world.snapshot(CarId(i)) else {
        return CarInput::default();
    };
    let throttle = |t: f32| CarInput {
        throttle: t,
        ..CarInput::default()
    };
    match phase {
        Phase::Rest => CarInput {
            brake: 1.0,
            ..CarInput::default()
        },
        // Back and forth, away from the walls.
        Phase::Driving => throttle(if (tick / 120) % 2 == 0 { -0.6 } else { 0.6 }),
        // Charge the wall, reverse 6 m after each hit, charge again.
        Phase::Crashing => {
            match *charge {
                Charge::Charging if s.position.x > 1.0 && s.linvel.x < 0.2 => {
                    *charge = Charge::Reversing;
                    IMPACTS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
                Charge::Reversing if s.position.x < -4.0 => *charge = Charge::Charging,
                _ => {}
            }
            throttle(if *charge == Charge::Charging {
                1.0
            } else {
                -1.0
            })
        }
    }
}

fn main() {
    let args = Args::parse();
    let model = Arc::new(
        CarModel::new(&default_car(), args.control_points, 1270.0)
            .unwrap_or_else(|e| panic!("{e}")),
    );
    let impair = Impairment {
        loss: args.loss,
        ..Impairment::NONE
    };
    let mut world = scene(&args, &model);
    let mut link = Link::new(0, impair);
    let hz = 60.0f64;
    let ticks_per_phase = (f64::from(args.seconds) * hz) as u64;
    let mut tick = 0u64;
    let mut report = serde_json::Map::new();
    let mut charge = vec![Charge::Reversing; args.cars as usize];
    let settle = 60;
    for phase in [Phase::Driving, Phase::Crashing, Phase::Rest] {
        let mut before: SessionStats = *link.server.stats();
        for t in 0..ticks_per_phase + settle {
            if t == settle {
                // Measure after a second of transition into the phase.
                before = *link.server.stats();
            }
            let inputs: Vec<_> = (0..args.cars)
                .map(|i| {
                    let c = &mut charge[i as usize];
                    (CarId(i), input(phase, &world, i, tick, c))
                })
                .collect();
            world.step(&inputs);
            link.exchange(&world, tick * 1000 / 60);
            tick += 1;
        }
        let after = *link.server.stats();
        if std::env::var("DBG").is_ok() {
            for i in 0..args.cars {
                let s = world.snapshot(CarId(i)).unwrap();
                eprintln!(
                    "car {i}: pos {:?} v {:?} rest {}",
                    s.position, s.linvel, s.at_rest
                );
            }
        }
        let per_car_s =
            |bytes: u64| bytes as f64 * 8.0 / f64::from(args.cars) / f64::from(args.seconds);
        let name = match phase {
            Phase::Rest => "rest",
            Phase::Driving => "driving",
            Phase::Crashing => "crashing",
        };
        report.insert(
            format!("{name}_damage_bits_per_car_s"),
            per_car_s(after.damage_bytes - before.damage_bytes).into(),
        );
        report.insert(
            format!("{name}_keyframe_bits_per_car_s"),
            per_car_s(after.keyframe_bytes - before.keyframe_bytes).into(),
        );
        report.insert(
            format!("{name}_transform_bits_per_car_s"),
            per_car_s(after.transform_bytes - before.transform_bytes).into(),
        );
        if phase == Phase::Crashing {
            let impacts = IMPACTS.load(std::sync::atomic::Ordering::Relaxed).max(1);
            report.insert("impacts".into(), impacts.into());
            report.insert(
                "damage_bytes_per_impact".into(),
                ((after.damage_bytes - before.damage_bytes) as f64 / impacts as f64).into(),
            );
        }
    }
    let moving_car_snapshot_bits = 80.0 + 1.0;
    report.insert(
        "transform_bits_per_moving_car_snapshot".into(),
        moving_car_snapshot_bits.into(),
    );
    // Baselines, per car and receiver, at the same tick rate.
    let n = f64::from(args.control_points);
    let vertices = default_car().positions.len() as f64;
    report.insert(
        "baseline_all_points_f32_bits_per_car_s".into(),
        (n * 96.0 * hz).into(),
    );
    report.insert(
        "baseline_full_mesh_bits_per_car_s".into(),
        (vertices * 96.0 * hz).into(),
    );
    report.insert("rigs_of_rods_bits_per_car_s".into(), 100_000.0.into());
    // A late joiner: one keyframe of every car's damage.
    let mut late = Link::new(1, Impairment::NONE);
    for _ in 0..10 {
        world.step(&[]);
        late.exchange(&world, tick * 1000 / 60);
        link.exchange(&world, tick * 1000 / 60);
        tick += 1;
    }
    let damaged = (0..args.cars)
        .filter(|&i| {
            world
                .damage(CarId(i))
                .is_ok_and(|d| d.points().iter().any(|q| q.0 != [0; 3]))
        })
        .count()
        .max(1);
    report.insert("damaged_cars".into(), damaged.into());
    report.insert(
        "keyframe_bytes_per_damaged_car".into(),
        (late.server.stats().keyframe_bytes as f64 / damaged as f64).into(),
    );
    let converged = (0..args.cars).all(|i| {
        let server = world.damage(CarId(i)).map(|d| d.digest()).ok();
        let a = link.client.cars().get(&i).map(|c| c.digest);
        let b = late.client.cars().get(&i).map(|c| c.digest);
        server.is_some() && a == server && b == server
    });
    report.insert("all_converged".into(), converged.into());
    println!("{}", serde_json::Value::Object(report));
}
