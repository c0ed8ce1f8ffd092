//! The replication protocol over a simulated link in virtual time: seeded
//! loss, delay, reordering and duplication of datagrams, a reliable ordered
//! stream, a late joiner. Every client must end with exactly the server's
//! damage (state and mesh digests), and a scene at rest must cost nothing.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::session::{
    Channel, ClientSession, ServerEvent, ServerSession, SessionParams, Transmit,
};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use crumple_shared::wire::{encode_client, framing::frame, ClientMsg, DisconnectReason, WireInput};
use crumple_shared::world::{CarId, CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

/// SplitMix64.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn chance(&mut self, p: f64) -> bool {
        ((self.next() >> 11) as f64 / (1u64 << 53) as f64) < p
    }
}

#[derive(Clone, Copy)]
struct Impair {
    loss: f64,
    reorder: f64,
    duplicate: f64,
    seed: u64,
}

const PERFECT: Impair = Impair {
    loss: 0.0,
    reorder: 0.0,
    duplicate: 0.0,
    seed: 1,
};

/// One direction of a link: packets with delivery times in virtual ms.
struct Pipe {
    rng: Rng,
    impair: Impair,
    queue: Vec<(u64, u64, Transmit)>,
    sent: u64,
    stream_at: u64,
}

impl Pipe {
    fn new(impair: Impair, salt: u64) -> Self {
        Self {
            rng: Rng(impair.seed ^ salt),
            impair,
            queue: Vec::new(),
            sent: 0,
            stream_at: 0,
        }
    }

    fn send(&mut self, now: u64, t: Transmit) {
        self.sent += 1;
        let base = 20 + self.rng.next() % 10;
        match t.channel {
            // Reliable and ordered: never lost, never overtakes.
            Channel::Stream => {
                self.stream_at = self.stream_at.max(now + base);
                self.queue.push((self.stream_at, self.sent, t));
            }
            Channel::Datagram => {
                if self.rng.chance(self.impair.loss) {
                    return;
                }
                let extra = if self.rng.chance(self.impair.reorder) {
                    40
                } else {
                    0
                };
                if self.rng.chance(self.impair.duplicate) {
                    self.queue.push((now + base + 15, self.sent, t.clone()));
                }
                self.queue.push((now + base + extra, self.sent, t));
            }
        }
    }

    fn due(&mut self, now: u64) -> Vec<Transmit> {
        self.queue.sort_by_key(|(at, seq, _)| (*at, *seq));
        let n = self
            .queue
            .iter()
            .take_while(|(at, _, _)| *at <= now)
            .count();
        self.queue.drain(..n).map(|(_, _, t)| t).collect()
    }
}

struct Peer {
    server: ServerSession,
    client: ClientSession,
    down: Pipe,
    up: Pipe,
}

/// Four cars crash into walls and each other, then everything settles.
fn scene() -> World {
    let model = Arc::new(CarModel::new(&default_car(), 60, 1270.0).unwrap());
    let mut w = World::new(WorldParams::default()).unwrap();
    w.add_obstacle(Obstacle::Wall {
        centre: Vec3::new(14.0, 0.0, 0.0),
        half_extents: Vec3::new(0.5, 1.5, 8.0),
        yaw: 0.0,
    })
    .unwrap();
    w.add_obstacle(Obstacle::Post {
        centre: Vec3::new(0.0, 0.0, 14.0),
        radius: 0.25,
        height: 2.0,
    })
    .unwrap();
    let spawns = [
        (Vec3::new(0.0, 0.0, 0.0), 0.0, 15.0),
        (Vec3::new(0.0, 0.0, 4.0), 0.0, 8.0),
        (Vec3::new(-8.0, 0.0, 14.5), 0.0, 13.0),
        (
            Vec3::new(5.0, 0.0, -12.0),
            std::f32::consts::FRAC_PI_2,
            10.0,
        ),
    ];
    for (position, yaw, speed_m_s) in spawns {
        w.spawn_car(
            model.clone(),
            Spawn {
                position,
                yaw,
                speed_m_s,
            },
        )
        .unwrap();
    }
    w
}

const TICK_MS: u64 = 17;

struct Run {
    world: World,
    peers: Vec<Peer>,
    quiet_damage_bytes: u64,
    quiet_transform_bytes: u64,
}

/// Runs `ticks`; client `k` connects at `joins[k]`; braking inputs for all
/// cars after `brake_after`.
fn run(impair: Impair, joins: &[u64], ticks: u64) -> Run {
    let mut world = scene();
    let mut peers: Vec<Peer> = Vec::new();
    let mut quiet_damage_bytes = 0;
    let mut quiet_transform_bytes = 0;
    let brake = CarInput {
        brake: 1.0,
        ..CarInput::default()
    };
    for tick in 0..ticks {
        let now = tick * TICK_MS;
        for (k, &at) in joins.iter().enumerate() {
            if at == tick {
                peers.push(Peer {
                    server: ServerSession::new(k as u32, SessionParams::default()),
                    client: ClientSession::new(format!("token-{k}")),
                    down: Pipe::new(impair, 2 * k as u64 + 1),
                    up: Pipe::new(impair, 2 * k as u64 + 2),
                });
            }
        }
        // Inputs: every car brakes after the crashes; clients drive their own.
        let mut inputs: Vec<(CarId, CarInput)> = Vec::new();
        if tick > 120 {
            inputs.extend((0..world.car_count() as u32).map(|c| (CarId(c), brake)));
        }
        for p in &mut peers {
            for t in p.up.due(now) {
                let r = match t.channel {
                    Channel::Stream => p.server.handle_stream(&t.bytes),
                    Channel::Datagram => p.server.handle_datagram(&t.bytes),
                };
                r.unwrap();
            }
            while let Some(e) = p.server.poll_event() {
                match e {
                    ServerEvent::Hello { token } => {
                        assert!(token.starts_with("token-"));
                        let car = CarId(p.server.client());
                        p.server.accept(Some(car), &world);
                    }
                    ServerEvent::Input { car, input } => inputs.push((car, input)),
                }
            }
        }
        world.step(&inputs);
        let quiet = tick + 120 >= ticks;
        for p in &mut peers {
            p.server.on_tick(&world);
            let before = *p.server.stats();
            while let Some(t) = p.server.poll_transmit(1200) {
                p.down.send(now, t);
            }
            if quiet {
                quiet_damage_bytes += p.server.stats().damage_bytes - before.damage_bytes;
                quiet_transform_bytes += p.server.stats().transform_bytes - before.transform_bytes;
            }
            for t in p.down.due(now) {
                let r = match t.channel {
                    Channel::Stream => p.client.handle_stream(&t.bytes),
                    Channel::Datagram => p.client.handle_datagram(&t.bytes),
                };
                r.unwrap();
            }
            while p.client.poll_event().is_some() {}
            if p.client.car().is_some() {
                p.client.set_input(if tick > 120 {
                    brake
                } else {
                    CarInput::default()
                });
            }
            while let Some(t) = p.client.poll_transmit(1200) {
                p.up.send(now, t);
            }
        }
    }
    Run {
        world,
        peers,
        quiet_damage_bytes,
        quiet_transform_bytes,
    }
}

fn assert_converged(r: &Run) {
    let mut damaged = 0;
    for (k, p) in r.peers.iter().enumerate() {
        assert_eq!(p.client.cars().len(), r.world.car_count(), "client {k}");
        for (&car, mirror) in p.client.cars() {
            let server = r.world.damage(CarId(car)).unwrap();
            assert_eq!(
                mirror.digest,
                server.digest(),
                "client {k} car {car}: state digest differs"
            );
            assert_eq!(mirror.points, server.points());
            assert_eq!(mirror.checks_failed, 0, "client {k} car {car}");
            damaged += usize::from(server.points().iter().any(|q| q.0 != [0; 3]));
        }
    }
    assert!(damaged > 0, "the scene must damage cars");
}

#[test]
fn perfect_link_and_late_joiner_converge_and_rest_costs_nothing() {
    let r = run(PERFECT, &[0, 1, 150], 700);
    assert_converged(&r);
    assert_eq!(r.quiet_damage_bytes, 0, "damage bytes sent while at rest");
    assert_eq!(
        r.quiet_transform_bytes, 0,
        "transform bytes sent while at rest"
    );
}

#[test]
fn lossy_reordering_duplicating_link_converges() {
    for seed in [7, 8, 9] {
        let impair = Impair {
            loss: 0.10,
            reorder: 0.05,
            duplicate: 0.02,
            seed,
        };
        let r = run(impair, &[0, 2, 150], 700);
        assert_converged(&r);
    }
}

#[test]
fn thirty_percent_loss_still_converges() {
    let impair = Impair {
        loss: 0.30,
        reorder: 0.10,
        duplicate: 0.05,
        seed: 3,
    };
    let r = run(impair, &[0, 40], 800);
    assert_converged(&r);
}

#[test]
fn clients_rebuild_the_servers_mesh_bit_for_bit() {
    let r = run(PERFECT, &[0, 150], 500);
    let mesh = default_car();
    let p = &r.peers[1];
    for (&car, mirror) in p.client.cars() {
        let info = &p.client.models()[&mirror.model];
        assert_eq!(info.mesh_digest, mesh.digest(), "asset mismatch");
        let rest: Vec<Vec3> = info.rest.iter().map(|a| Vec3::from_array(*a)).collect();
        let skin = SkinParams::new(info.skin_alpha, info.skin_k).unwrap();
        let mut client = Skinner::new(
            &mesh,
            SkinWeights::compute(&rest, &mesh.positions, &skin).unwrap(),
        )
        .unwrap();
        client.update(&mirror.points).unwrap();
        let model = r.world.model(CarId(car)).unwrap();
        let mut server = Skinner::new(
            &mesh,
            SkinWeights::compute(&model.control.rest, &mesh.positions, &SkinParams::default())
                .unwrap(),
        )
        .unwrap();
        server
            .rebuild_full(r.world.damage(CarId(car)).unwrap().points())
            .unwrap();
        assert_eq!(client.digest(), server.digest(), "car {car}");
    }
}

fn accepted() -> (World, ServerSession) {
    let world = scene();
    let mut s = ServerSession::new(0, SessionParams::default());
    s.handle_stream(&frame(&encode_client(&ClientMsg::Hello {
        protocol: 1,
        token: String::new(),
    })))
    .unwrap();
    assert!(matches!(s.poll_event(), Some(ServerEvent::Hello { .. })));
    s.accept(Some(CarId(0)), &world);
    (world, s)
}

#[test]
fn hostile_messages_close_with_a_reason() {
    let input = |car, throttle| {
        encode_client(&ClientMsg::Input {
            seq: 1,
            car,
            input: WireInput {
                throttle,
                brake: 0,
                steer: 0,
            },
        })
    };
    let cases: Vec<(&str, Vec<u8>, DisconnectReason)> = vec![
        (
            "garbage",
            vec![1, 0xff, 0xff, 0xff],
            DisconnectReason::Malformed,
        ),
        (
            "unknown kind",
            vec![200, 1, 2, 3],
            DisconnectReason::UnknownKind,
        ),
        ("empty", vec![], DisconnectReason::Malformed),
        ("oversized", vec![1; 5000], DisconnectReason::TooLarge),
        ("not my car", input(3, 0), DisconnectReason::NotYourCar),
        (
            "absurd input",
            input(0, i8::MIN),
            DisconnectReason::BadInput,
        ),
        (
            "ack of the future",
            encode_client(&ClientMsg::Ack {
                cars: vec![(0, 1 << 40)],
            }),
            DisconnectReason::Malformed,
        ),
        (
            "ack of a car that does not exist",
            encode_client(&ClientMsg::Ack {
                cars: vec![(99, 0)],
            }),
            DisconnectReason::Malformed,
        ),
        (
            "hello as datagram",
            encode_client(&ClientMsg::Hello {
                protocol: 1,
                token: String::new(),
            }),
            DisconnectReason::OutOfOrder,
        ),
    ];
    for (what, bytes, reason) in cases {
        let (_, mut s) = accepted();
        let err = s.handle_datagram(&bytes).unwrap_err();
        assert_eq!(err.reason(), reason, "{what}");
        assert_eq!(s.close_reason(), Some(reason), "{what}");
        // The disconnect goes out on the stream; no more datagrams.
        let mut saw_disconnect = false;
        while let Some(t) = s.poll_transmit(1200) {
            saw_disconnect |= t.channel == Channel::Stream;
        }
        assert!(saw_disconnect, "{what}");
    }
    // Flooding.
    let (_, mut s) = accepted();
    let ok = input(0, 10);
    let mut last = Ok(());
    for _ in 0..100 {
        last = s.handle_datagram(&ok);
        if last.is_err() {
            break;
        }
    }
    assert_eq!(last.unwrap_err().reason(), DisconnectReason::Flooding);
    // Stream: an oversized frame, a wrong protocol version, input before hello.
    let mut s = ServerSession::new(0, SessionParams::default());
    let mut big = (1u32 << 20).to_le_bytes().to_vec();
    big.extend([0; 16]);
    assert_eq!(
        s.handle_stream(&big).unwrap_err().reason(),
        DisconnectReason::TooLarge
    );
    let mut s = ServerSession::new(0, SessionParams::default());
    let hello = frame(&encode_client(&ClientMsg::Hello {
        protocol: 99,
        token: String::new(),
    }));
    assert_eq!(
        s.handle_stream(&hello).unwrap_err().reason(),
        DisconnectReason::ProtocolVersion
    );
    let mut s = ServerSession::new(0, SessionParams::default());
    assert_eq!(
        s.handle_datagram(&ok).unwrap_err().reason(),
        DisconnectReason::OutOfOrder
    );
}
