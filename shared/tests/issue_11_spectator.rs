//! Issue 11: a spectator joins without a car (protocol 4's hello carries a
//! role) and still mirrors every car exactly; input from it is refused as
//! not its car; a protocol-3 hello is refused for its version.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

mod session_support;

use crumple_shared::session::sim_link::Impairment;
use crumple_shared::session::{
    Channel, ClientEvent, ClientSession, ServerEvent, ServerSession, SessionParams,
};
use crumple_shared::wire::framing::frame;
use crumple_shared::wire::{encode_client, ClientMsg, DisconnectReason, Role, WireInput};
use crumple_shared::world::{CarId, CarInput};
use glam::Vec3;
use session_support::{Pair, Scripted};

fn lossy() -> Impairment {
    Impairment {
        loss: 0.2,
        reorder: 0.1,
        duplicate: 0.05,
        delay_ms: 30,
        reorder_ms: 40,
        seed: 11,
    }
}

#[test]
fn a_spectator_gets_no_car_and_converges_on_every_car_under_loss() {
    let mut world = Scripted::new(3);
    world.speed = vec![0.0, 4.0, -6.0];
    let mut pair = Pair::new(SessionParams::default(), lossy(), Some(CarId(1)));
    // The driver offers car 1, as the server does to a driver; a spectator's
    // session takes none whatever it is offered.
    pair.client = ClientSession::spectate(String::new());
    assert_eq!(pair.client.role(), Role::Spectator);
    for tick in 0..600u64 {
        let push: Vec<(usize, usize, Vec3)> = match tick {
            50 => vec![(0, 3, Vec3::new(0.05, 0.0, 0.0)), (1, 7, Vec3::Y * 0.02)],
            200 => (0..12)
                .map(|p| (2, p * 4, Vec3::new(0.0, -0.03, 0.01)))
                .collect(),
            320 => vec![(0, 9, Vec3::Z * -0.04)],
            _ => vec![],
        };
        world.step(&push);
        pair.exchange(&world);
        // Every frame the spectator's game would try to drive: nothing goes.
        pair.client.set_input(CarInput {
            throttle: 1.0,
            ..CarInput::default()
        });
    }
    assert_eq!(pair.server.role(), Role::Spectator);
    assert_eq!(pair.server.car(), None, "the server session gave it a car");
    assert_eq!(pair.client.car(), None);
    assert!(pair
        .events
        .iter()
        .any(|e| matches!(e, ClientEvent::Welcome { car: None, .. })));
    assert!(
        pair.converged(&world),
        "spectator's damage differs from the server's"
    );
    // The dented states were all verified, and every car's transform is
    // the server's at its tick (within the 2 mm quantum), a recent tick for
    // the moving cars (a car at rest is no longer sent).
    for (id, m) in pair.client.cars() {
        assert!(m.checks_passed > 0 && m.checks_failed == 0, "car {id}");
        let (at, t) = m.transform.unwrap();
        let speed = world.speed[*id as usize].abs();
        if speed > 0.0 {
            assert!(world.tick - at < 30, "car {id}: transform of tick {at}");
        }
        let expect_x = 5.0 * *id as f32 + world.speed[*id as usize] * at as f32 / 60.0;
        assert!(
            (t.position.x - expect_x).abs() < 0.01,
            "car {id}: x {} vs {expect_x} (speed {speed})",
            t.position.x
        );
    }
    // The spectator never sent an input (one would have closed the server
    // session with NotYourCar, and `exchange` unwraps every handle).
    assert!(pair.server.is_active());
}

#[test]
fn input_from_a_spectator_is_not_its_car() {
    let world = Scripted::new(2);
    let mut s = ServerSession::new(0, SessionParams::default());
    s.handle_stream(&frame(&encode_client(&ClientMsg::Hello {
        protocol: crumple_shared::wire::PROTOCOL_VERSION,
        token: "t".into(),
        role: Role::Spectator,
    })))
    .unwrap();
    assert_eq!(
        s.poll_event(),
        Some(ServerEvent::Hello {
            token: "t".into(),
            role: Role::Spectator
        })
    );
    s.accept(Some(CarId(0)), &world);
    assert!(s.is_active());
    assert_eq!(s.car(), None);
    let input = encode_client(&ClientMsg::Input {
        seq: 1,
        car: 0,
        input: WireInput::default(),
    });
    let err = s.handle_datagram(0, &input).unwrap_err();
    assert_eq!(err.reason(), DisconnectReason::NotYourCar);
    assert_eq!(s.close_reason(), Some(DisconnectReason::NotYourCar));
    // The welcome it was sent says so too.
    let mut c = ClientSession::spectate("t".into());
    let mut stream = Vec::new();
    while let Some(t) = s.poll_transmit(1200) {
        if t.channel == Channel::Stream {
            stream.extend(t.bytes);
        }
    }
    c.handle_stream(&stream).unwrap();
    assert!(matches!(
        c.poll_event(),
        Some(ClientEvent::Welcome { car: None, .. })
    ));
}

#[test]
fn a_protocol_3_hello_is_refused_for_its_version() {
    let mut s = ServerSession::new(0, SessionParams::default());
    // Protocol 3: kind 0, version 3, token "tok", no role.
    let v3 = frame(&[0, 3, 3, b't', b'o', b'k']);
    let err = s.handle_stream(&v3).unwrap_err();
    assert_eq!(err.reason(), DisconnectReason::ProtocolVersion);
    // Our own version with the role cut off is malformed, not a version.
    let mut s = ServerSession::new(0, SessionParams::default());
    let mut ours = encode_client(&ClientMsg::Hello {
        protocol: crumple_shared::wire::PROTOCOL_VERSION,
        token: "tok".into(),
        role: Role::Driver,
    });
    ours.pop();
    let err = s.handle_stream(&frame(&ours)).unwrap_err();
    assert_eq!(err.reason(), DisconnectReason::Malformed);
}
