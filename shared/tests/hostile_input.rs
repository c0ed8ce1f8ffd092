//! Property tests: hostile bytes against every parser and state machine
//! that faces the network (the same harnesses the `fuzz/` targets run, see
//! `crumple_shared::harness`). Each property must hold for any input: no
//! panic, typed errors, closed sessions stay closed.

#![allow(clippy::unwrap_used)] // tests unwrap what they set up

use std::sync::OnceLock;

use proptest::prelude::*;

use crumple_shared::harness;
use crumple_shared::wire::framing::frame;
use crumple_shared::wire::{encode_client, ClientMsg, Role, WireInput, PROTOCOL_VERSION};
use crumple_shared::world::World;

fn world() -> &'static World {
    static W: OnceLock<World> = OnceLock::new();
    W.get_or_init(|| harness::scene().unwrap())
}

/// Bytes that look like messages often enough to get past the first check:
/// a valid message with some bytes changed, cut, or extended.
fn near_messages() -> impl Strategy<Value = Vec<u8>> {
    let msgs = prop_oneof![
        Just(encode_client(&ClientMsg::Hello {
            protocol: PROTOCOL_VERSION,
            token: "ann.5.00".into(),
            role: Role::Driver,
        })),
        Just(encode_client(&ClientMsg::Input {
            seq: 3,
            car: 0,
            input: WireInput::default()
        })),
        Just(encode_client(&ClientMsg::Ack {
            cars: vec![(0, 4), (1, 9)],
            transforms: 7
        })),
        Just(encode_client(&ClientMsg::Bye)),
    ];
    (
        msgs,
        proptest::collection::vec((any::<usize>(), any::<u8>()), 0..4),
        any::<usize>(),
        proptest::collection::vec(any::<u8>(), 0..8),
    )
        .prop_map(|(mut m, flips, cut, tail)| {
            for (i, b) in flips {
                if !m.is_empty() {
                    let n = m.len();
                    m[i % n] = b;
                }
            }
            m.truncate(cut % (m.len() + 1));
            m.extend(tail);
            m
        })
}

/// A frame-harness input: a limit byte, then frames of payloads around
/// that limit (some over it), then a few stray bytes.
fn framed_stream() -> impl Strategy<Value = Vec<u8>> {
    (
        1u8..32,
        proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..160), 0..6),
        proptest::collection::vec(any::<u8>(), 0..6),
    )
        .prop_map(|(limit, payloads, tail)| {
            let mut v = vec![limit];
            for p in payloads {
                v.extend(frame(&p));
            }
            v.extend(tail);
            v
        })
}

/// A session script (see `harness`): tagged operations with payloads.
fn script() -> impl Strategy<Value = Vec<u8>> {
    let op = prop_oneof![
        near_messages().prop_map(|m| {
            let mut v = vec![1, m.len().min(255) as u8];
            v.extend(m);
            v
        }),
        near_messages().prop_map(|m| {
            let f = frame(&m);
            let mut v = vec![0, f.len().min(255) as u8];
            v.extend(f);
            v
        }),
        proptest::collection::vec(any::<u8>(), 0..40),
        Just(vec![2]),
        Just(vec![3]),
    ];
    proptest::collection::vec(op, 0..24).prop_map(|ops| ops.concat())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn decoders_never_panic(bytes in prop_oneof![near_messages(), proptest::collection::vec(any::<u8>(), 0..200)]) {
        harness::decoders(&bytes).unwrap();
    }

    #[test]
    fn frame_decoder_yields_the_stream_prefix(bytes in prop_oneof![
        framed_stream(),
        proptest::collection::vec(any::<u8>(), 0..300),
    ]) {
        harness::frames(&bytes).unwrap();
    }

    #[test]
    fn auth_verify_never_panics_and_round_trips(token in prop_oneof![
        "[a-zA-Z0-9_.-]{0,80}",
        "(k1\\.)?[a-z]{1,8}\\.[0-9]{1,12}\\.[0-9a-f]{64}",
        ".{0,300}",
    ]) {
        harness::auth_verify(token.as_bytes()).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn server_session_after_accept_survives_hostile_scripts(s in script()) {
        harness::server_session(world(), &s).unwrap();
    }

    #[test]
    fn server_session_before_hello_survives_hostile_scripts(s in script()) {
        harness::server_session_fresh(world(), &s).unwrap();
    }

    #[test]
    fn client_session_survives_hostile_scripts(s in script()) {
        harness::client_session(&s).unwrap();
    }
}

/// Inputs the fuzz targets found (each crashed its target before its fix);
/// they run on every test run.
const REGRESSIONS: &[(&str, &[u8])] = &[
    // client_session: a Damage datagram carrying a displacement component of
    // i32::MIN; `QDisp::is_in_range` took its `abs()`, which overflows (a
    // panic in debug builds; in release builds i32::MIN passed as in range).
    (
        "client_session",
        &[
            0x9d, 0x61, 0x04, 0x32, 0x01, 0x9d, 0x61, 0x04, 0x33, 0x01, 0x9d, 0x04, 0x61, 0x9d,
            0xfc, 0xff, 0xff, 0xff, 0xff, 0x61, 0x04, 0x32, 0x00, 0x61, 0x61, 0x00, 0x01, 0x00,
            0x32,
        ],
    ),
];

#[test]
fn fuzz_regressions_stay_fixed() {
    for (target, bytes) in REGRESSIONS {
        let r = match *target {
            "decoders" => harness::decoders(bytes),
            "frames" => harness::frames(bytes),
            "auth_verify" => harness::auth_verify(bytes),
            "server_session" => harness::server_session(world(), bytes),
            "server_session_fresh" => harness::server_session_fresh(world(), bytes),
            "client_session" => harness::client_session(bytes),
            other => panic!("unknown target {other}"),
        };
        r.unwrap();
    }
}

#[test]
fn displacements_at_the_integer_limits_are_out_of_range() {
    use crumple_shared::quant::{QDisp, DISP_LIMIT_Q};
    assert!(!QDisp([i32::MIN, 0, 0]).is_in_range());
    assert!(!QDisp([0, i32::MAX, 0]).is_in_range());
    assert!(!QDisp([0, 0, -DISP_LIMIT_Q - 1]).is_in_range());
    assert!(QDisp([-DISP_LIMIT_Q, DISP_LIMIT_Q, 0]).is_in_range());
}
