//! The replication protocol over a simulated link in virtual time: seeded
//! loss, delay, reordering and duplication of datagrams, a reliable ordered
//! stream, a late joiner. Every client must end with exactly the server's
//! damage (state and mesh digests), and a scene at rest must cost nothing.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

mod session_support;

use session_support::Scripted;

use std::hash::{DefaultHasher, Hash, Hasher};
use std::sync::Arc;

use crumple_shared::mesh::default_car;
use crumple_shared::session::sim_link::{Impairment, SimPipe};
use crumple_shared::session::{
    Channel, ClientEvent, ClientSession, ServerEvent, ServerSession, SessionParams,
    SharedDeltaStats, SharedDeltas,
};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use crumple_shared::wire::{
    decode_client, encode_client, framing::frame, ClientMsg, DisconnectReason, Role, WireInput,
    MAX_CLIENT_FRAME, PROTOCOL_VERSION,
};
use crumple_shared::world::{CarId, CarInput, CarModel, Obstacle, Spawn, World, WorldParams};
use glam::Vec3;

const PERFECT: Impairment = Impairment::NONE;

fn lossy(loss: f64, reorder: f64, duplicate: f64, seed: u64) -> Impairment {
    Impairment {
        loss,
        reorder,
        duplicate,
        seed,
        ..Impairment::NONE
    }
}

struct Peer {
    server: ServerSession,
    client: ClientSession,
    down: SimPipe,
    up: SimPipe,
    /// Its own encoded deltas (when the peers do not share them).
    deltas: SharedDeltas,
    /// A hash of every byte the server handed this peer, in order.
    sent: DefaultHasher,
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
    /// The shared delta cache's counts (all zero when not shared).
    shared: SharedDeltaStats,
}

/// Runs `ticks`; client `k` connects at `joins[k]`; braking inputs for all
/// cars after `brake_after`.
fn run(impair: Impairment, joins: &[u64], ticks: u64) -> Run {
    run_sharing(impair, joins, ticks, true)
}

/// [`run`], the peers' sessions sharing one delta cache (as the server
/// does) or each encoding on its own.
fn run_sharing(impair: Impairment, joins: &[u64], ticks: u64, share: bool) -> Run {
    let mut world = scene();
    let mut peers: Vec<Peer> = Vec::new();
    // Shared: one encoding per (car, baseline) for every peer; each peer's
    // loss pattern (its own seed) gives it baselines of its own.
    let mut deltas = SharedDeltas::new();
    let mut quiet_damage_bytes = 0;
    let mut quiet_transform_bytes = 0;
    let brake = CarInput::BRAKE;
    for tick in 0..ticks {
        let now = tick * TICK_MS;
        for (k, &at) in joins.iter().enumerate() {
            if at == tick {
                peers.push(Peer {
                    server: ServerSession::new(k as u32, SessionParams::default()),
                    client: ClientSession::new(format!("token-{k}")),
                    down: SimPipe::new(impair, 2 * k as u64 + 1),
                    up: SimPipe::new(impair, 2 * k as u64 + 2),
                    deltas: SharedDeltas::new(),
                    sent: DefaultHasher::new(),
                });
            }
        }
        // Inputs: every car brakes after the crashes; clients drive their own.
        let mut inputs: Vec<(CarId, CarInput)> = Vec::new();
        if tick > 120 {
            inputs.extend((0..world.car_count() as u32).map(|c| (CarId(c), brake)));
        }
        for p in &mut peers {
            for t in p.up.deliver(now) {
                let r = match t.channel {
                    Channel::Stream => p.server.handle_stream(&t.bytes),
                    Channel::Datagram => p.server.handle_datagram(now, &t.bytes),
                };
                r.unwrap();
            }
            while let Some(e) = p.server.poll_event() {
                match e {
                    ServerEvent::Hello { token, .. } => {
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
            p.server
                .on_tick(&world, if share { &mut deltas } else { &mut p.deltas });
            let before = *p.server.stats();
            while let Some(t) = p.server.poll_transmit(1200) {
                t.bytes.hash(&mut p.sent);
                p.down.send(now, t);
            }
            if quiet {
                quiet_damage_bytes += p.server.stats().damage_bytes - before.damage_bytes;
                quiet_transform_bytes += p.server.stats().transform_bytes - before.transform_bytes;
            }
            for t in p.down.deliver(now) {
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
        shared: deltas.stats(),
    }
}

#[test]
fn shared_delta_encodings_send_the_same_bytes_as_each_session_alone() {
    let impair = lossy(0.2, 0.1, 0.05, 11);
    let (shared, alone) = (
        run_sharing(impair, &[0, 0, 2, 150], 500, true),
        run_sharing(impair, &[0, 0, 2, 150], 500, false),
    );
    assert_converged(&shared);
    for (k, (a, b)) in shared.peers.iter().zip(&alone.peers).enumerate() {
        assert_eq!(a.sent.finish(), b.sent.finish(), "client {k}");
        assert_eq!(a.server.stats(), b.server.stats(), "client {k}");
    }
    // Alone, every delta asked for is encoded; shared, most are encoded
    // for one client and handed to the others (two joined together).
    let asked = alone
        .peers
        .iter()
        .map(|p| p.deltas.stats().encoded)
        .sum::<u64>();
    assert!(asked > 100, "{asked} deltas");
    assert_eq!(shared.shared.encoded + shared.shared.shared, asked);
    assert!(
        shared.shared.shared * 10 > asked,
        "{:?} of {asked}",
        shared.shared
    );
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
        let impair = lossy(0.10, 0.05, 0.02, seed);
        let r = run(impair, &[0, 2, 150], 700);
        assert_converged(&r);
    }
}

#[test]
fn thirty_percent_loss_still_converges() {
    let impair = lossy(0.30, 0.10, 0.05, 3);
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
        protocol: PROTOCOL_VERSION,
        token: String::new(),
        role: Role::Driver,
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
                transforms: 0,
            }),
            DisconnectReason::Malformed,
        ),
        (
            "ack of a car that does not exist",
            encode_client(&ClientMsg::Ack {
                cars: vec![(99, 0)],
                transforms: 0,
            }),
            DisconnectReason::Malformed,
        ),
        (
            "hello as datagram",
            encode_client(&ClientMsg::Hello {
                protocol: PROTOCOL_VERSION,
                token: String::new(),
                role: Role::Driver,
            }),
            DisconnectReason::OutOfOrder,
        ),
    ];
    for (what, bytes, reason) in cases {
        let (_, mut s) = accepted();
        let err = s.handle_datagram(0, &bytes).unwrap_err();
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
    // Far more than the burst at one instant.
    let burst = SessionParams::default().datagram_burst;
    for _ in 0..2 * burst {
        last = s.handle_datagram(0, &ok);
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
        role: Role::Driver,
    }));
    assert_eq!(
        s.handle_stream(&hello).unwrap_err().reason(),
        DisconnectReason::ProtocolVersion
    );
    let mut s = ServerSession::new(0, SessionParams::default());
    assert_eq!(
        s.handle_datagram(0, &ok).unwrap_err().reason(),
        DisconnectReason::OutOfOrder
    );
}

/// Worst round trip of [`Impairment::NONE`]'s delay (20 ms plus up to 10 ms
/// of jitter each way).
const RTT_MS: u64 = 2 * 30;

/// Impacts on two resting cars every `rest_s` seconds (each a dent that
/// moves for 6 ticks); returns, per impact, the virtual ms from the dent's
/// last change until the client held it (or `u64::MAX`).
fn dent_latencies(impair: Impairment, rest_s: u64, impacts: u64) -> Vec<u64> {
    let mut world = Scripted::new(2);
    let mut server = ServerSession::new(0, SessionParams::default());
    let mut deltas = SharedDeltas::new();
    let mut client = ClientSession::new("t".into());
    let mut down = SimPipe::new(impair, 1);
    let mut up = SimPipe::new(impair, 2);
    let rest_ticks = rest_s * 1000 / TICK_MS;
    let first = 30;
    let ticks = first + impacts * rest_ticks + 120;
    // (car, tick of the dent's last change, digest then)
    let mut dents: Vec<(u32, u64, u64)> = Vec::new();
    let mut held: Vec<u64> = Vec::new();
    for tick in 0..ticks {
        let now = tick * TICK_MS;
        for t in up.deliver(now) {
            match t.channel {
                Channel::Stream => server.handle_stream(&t.bytes).unwrap(),
                Channel::Datagram => server.handle_datagram(now, &t.bytes).unwrap(),
            }
        }
        while let Some(e) = server.poll_event() {
            if let ServerEvent::Hello { .. } = e {
                server.accept(None, &world);
            }
        }
        let k = tick
            .checked_sub(first)
            .map(|t| (t / rest_ticks, t % rest_ticks));
        let mut push = Vec::new();
        if let Some((impact, phase)) = k {
            if impact < impacts && phase < 6 {
                let car = (impact % 2) as usize;
                for p in 0..4 {
                    push.push((car, impact as usize * 7 + p, Vec3::new(-0.004, 0.001, 0.0)));
                }
                if phase == 5 {
                    dents.push((car as u32, tick + 1, 0));
                }
            }
        }
        world.step(&push);
        if let Some(d) = dents.last_mut() {
            if d.1 == world.tick {
                d.2 = world.damage[d.0 as usize].digest().0;
                held.push(u64::MAX);
            }
        }
        server.on_tick(&world, &mut deltas);
        while let Some(t) = server.poll_transmit(1200) {
            down.send(now, t);
        }
        for t in down.deliver(now) {
            match t.channel {
                Channel::Stream => client.handle_stream(&t.bytes).unwrap(),
                Channel::Datagram => client.handle_datagram(&t.bytes).unwrap(),
            }
        }
        while let Some(e) = client.poll_event() {
            // The client is never left holding a delta it cannot apply.
            assert!(
                !matches!(e, ClientEvent::Behind { .. }),
                "tick {tick}: {e:?}"
            );
        }
        for (i, &(car, at, digest)) in dents.iter().enumerate() {
            let mirror = &client.cars()[&car];
            if held[i] == u64::MAX && mirror.tick.is_some_and(|t| t >= at) {
                assert_eq!(mirror.checks_failed, 0);
                let latest = dents
                    .iter()
                    .rev()
                    .find(|d| d.0 == car && d.1 <= mirror.tick.unwrap_or(0));
                if latest.map(|d| d.1) == Some(at) {
                    assert_eq!(
                        mirror.digest.0, digest,
                        "car {car}: wrong state for the dent at {at}"
                    );
                }
                // The dent's last change was stepped in loop tick `at - 1`.
                held[i] = now.saturating_sub((at - 1) * TICK_MS);
            }
        }
        while let Some(t) = client.poll_transmit(1200) {
            up.send(now, t);
        }
    }
    assert_eq!(held.len() as u64, impacts);
    held
}

/// Deliver 1 of issue 8: after a rest longer than the ack window, the next
/// dent still reaches the client within a delta interval and a round trip
/// (today's code moved the baseline silently and the client waited ~10 s).
#[test]
fn a_dent_after_a_long_rest_arrives_within_a_delta_interval_and_a_round_trip() {
    let interval = u64::from(SessionParams::default().damage_every_ticks) * TICK_MS;
    // + one tick: the link is polled once per tick.
    let bound = interval + RTT_MS + TICK_MS;
    for rest_s in [5, 11, 30] {
        let lat = dent_latencies(PERFECT, rest_s, 4);
        println!("perfect link, rest {rest_s} s: dent latencies {lat:?} ms (bound {bound})");
        assert!(
            lat.iter().all(|&l| l <= bound),
            "rest {rest_s} s: {lat:?} ms > {bound}"
        );
    }
    for (rest_s, seed) in [(5, 11), (11, 12), (30, 13)] {
        let impair = lossy(0.2, 0.0, 0.0, seed);
        let mut lat = dent_latencies(impair, rest_s, 6);
        println!("20 % loss seed {seed}, rest {rest_s} s: dent latencies {lat:?} ms");
        lat.sort_unstable();
        // A lost delta is repeated one interval later: the median dent
        // meets the perfect-link bound, the worst four more intervals.
        assert!(
            lat[lat.len() / 2] <= bound,
            "seed {seed} rest {rest_s}: {lat:?}"
        );
        assert!(
            lat.iter().all(|&l| l <= bound + 4 * interval),
            "seed {seed} rest {rest_s}: {lat:?}"
        );
    }
}

/// Deliver 5 of issue 8: the server's tick loop stops for 2 s while the
/// client keeps sending input; then the server handles everything that
/// arrived at once and catches up on the missed ticks back to back. Nobody
/// is kicked as flooding, the catch-up sends only the newest state, the
/// client answers with coalesced acks, and it still converges.
#[test]
fn a_two_second_server_pause_kicks_nobody_and_sends_no_backlog() {
    let mut world = Scripted::new(3);
    let mut server = ServerSession::new(0, SessionParams::default());
    let mut deltas = SharedDeltas::new();
    let mut client = ClientSession::new("t".into());
    let mut down = SimPipe::new(PERFECT, 1);
    let mut up = SimPipe::new(PERFECT, 2);
    let pause = 200..200 + 2000 / TICK_MS;
    let throttle = CarInput {
        throttle: 0.5,
        ..CarInput::default()
    };
    let mut catch_up_datagrams = 0;
    let mut acks_after_pause = 0;
    for tick in 0..500u64 {
        let now = tick * TICK_MS;
        // The client keeps going.
        for t in down.deliver(now) {
            match t.channel {
                Channel::Stream => client.handle_stream(&t.bytes).unwrap(),
                Channel::Datagram => client.handle_datagram(&t.bytes).unwrap(),
            }
        }
        while client.poll_event().is_some() {}
        if client.car().is_some() {
            client.set_input(throttle);
        }
        while let Some(t) = client.poll_transmit(1200) {
            let ack = t.channel == Channel::Datagram
                && matches!(
                    decode_client(&t.bytes, MAX_CLIENT_FRAME),
                    Ok(ClientMsg::Ack { .. })
                );
            if tick >= pause.end && tick < pause.end + 10 && ack {
                acks_after_pause += 1;
            }
            up.send(now, t);
        }
        if pause.contains(&tick) {
            continue;
        }
        // The server: everything that arrived, then the ticks it owes.
        for t in up.deliver(now) {
            let r = match t.channel {
                Channel::Stream => server.handle_stream(&t.bytes),
                Channel::Datagram => server.handle_datagram(now, &t.bytes),
            };
            assert!(r.is_ok(), "tick {tick}: {r:?}");
        }
        while let Some(e) = server.poll_event() {
            if let ServerEvent::Hello { .. } = e {
                server.accept(Some(CarId(0)), &world);
            }
        }
        let owed = if tick == pause.end {
            pause.end - pause.start + 1
        } else {
            1
        };
        for k in 0..owed {
            // Dents keep happening, also during the missed ticks.
            let dent = world.tick % 40 < 4;
            let push: Vec<_> = (0..3)
                .filter(|_| dent)
                .map(|c| (c, (world.tick / 40) as usize, Vec3::new(0.0, -0.003, 0.0)))
                .collect();
            world.step(&push);
            server.on_tick(&world, &mut deltas);
            if k + 1 < owed {
                continue; // the driver transmits after the catch-up
            }
        }
        let mut sent = 0;
        while let Some(t) = server.poll_transmit(1200) {
            sent += usize::from(t.channel == Channel::Datagram);
            down.send(now, t);
        }
        if tick == pause.end {
            catch_up_datagrams = sent;
        }
    }
    assert_eq!(server.close_reason(), None, "the client was kicked");
    assert!(server.is_active());
    println!(
        "catch-up datagrams {catch_up_datagrams}, ack datagrams right after {acks_after_pause}"
    );
    assert!(
        catch_up_datagrams <= 2,
        "catch-up burst of {catch_up_datagrams} datagrams"
    );
    assert!(
        acks_after_pause <= 10,
        "{acks_after_pause} acks in 10 ticks"
    );
    for (&car, mirror) in client.cars() {
        assert_eq!(
            mirror.digest,
            world.damage[car as usize].digest(),
            "car {car}"
        );
    }
}
