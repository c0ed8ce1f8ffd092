//! Issue 8, Deliver 9 (and issue 11: the hello's role, version 4): the
//! protocol version is pinned together with the damage quantum and the
//! encoded bytes of one message of each kind. A
//! format change that does not bump `PROTOCOL_VERSION` fails here: change
//! the bytes below *and* the version together.

use crumple_shared::digest::Digest;
use crumple_shared::quant::{QDisp, DISP_QUANTUM_M};
use crumple_shared::wire::damage_code::{encode_delta, DeltaHeader};
use crumple_shared::wire::transform::{pack_transforms, QTransform, TransformEntry, TransformRef};
use crumple_shared::wire::{
    encode_client, encode_server, CarDamage, ClientMsg, DisconnectReason, KeyframeCar, MeshData,
    ModelInfo, Role, ServerMsg, WireError, WireInput, PROTOCOL_VERSION,
};
use glam::{Quat, Vec3};

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn messages() -> Vec<(&'static str, Vec<u8>)> {
    let q = QDisp([3, -2, 1025]);
    vec![
        (
            "hello",
            encode_client(&ClientMsg::Hello {
                protocol: PROTOCOL_VERSION,
                token: "tok".into(),
                role: Role::Spectator,
            }),
        ),
        (
            "input",
            encode_client(&ClientMsg::Input {
                seq: 7,
                car: 2,
                input: WireInput {
                    throttle: 127,
                    brake: 3,
                    steer: -5,
                },
            }),
        ),
        (
            "ack",
            encode_client(&ClientMsg::Ack {
                cars: vec![(0, 300), (5, 1)],
                transforms: 299,
            }),
        ),
        ("bye", encode_client(&ClientMsg::Bye)),
        (
            "welcome",
            encode_server(&ServerMsg::Welcome {
                client: 1,
                car: Some(4),
                tick_hz: 60,
                tick: 1000,
            }),
        ),
        (
            "model",
            encode_server(&ServerMsg::Model(ModelInfo {
                model: 0,
                asset: "default-car".into(),
                mesh_digest: Digest(0x0123_4567_89ab_cdef),
                rest: vec![[1.0, -0.5, 0.25]],
                skin_alpha: 4.0,
                skin_k: 8,
            })),
        ),
        (
            "spawn",
            encode_server(&ServerMsg::Spawn { car: 3, model: 0 }),
        ),
        (
            "keyframe",
            encode_server(&ServerMsg::Keyframe {
                tick: 42,
                cars: vec![KeyframeCar {
                    car: 1,
                    points: vec![QDisp::ZERO, q],
                    digest: Digest(9),
                }],
            }),
        ),
        (
            "damage",
            encode_server(&ServerMsg::Damage {
                tick: 43,
                cars: vec![CarDamage {
                    car: 1,
                    digest: CarDamage::short_digest(Digest(10)),
                    packed: encode_delta(
                        DeltaHeader {
                            base_ago: 1,
                            stale_ago: 2,
                            part: 0,
                            parts: 1,
                        },
                        &[QDisp::ZERO, QDisp([3, 0, 1000])],
                        &[(1, q)],
                    )
                    .into(),
                }],
            }),
        ),
        (
            "transforms",
            encode_server(&ServerMsg::Transforms {
                tick: 44,
                packed: pack_transforms(&[
                    TransformEntry {
                        car: 0,
                        reference: None,
                        code: QTransform {
                            position: Vec3::new(1.5, 0.0, -2.0),
                            rotation: Quat::IDENTITY,
                            at_rest: false,
                        }
                        .code(),
                    },
                    TransformEntry {
                        car: 2,
                        reference: Some(TransformRef {
                            base_ago: 2,
                            b1: QTransform {
                                position: Vec3::new(0.01, 0.0, 0.0),
                                rotation: Quat::from_rotation_y(0.49),
                                at_rest: false,
                            }
                            .code(),
                            b0: Some((
                                2,
                                QTransform {
                                    position: Vec3::new(0.02, 0.0, 0.0),
                                    rotation: Quat::from_rotation_y(0.48),
                                    at_rest: false,
                                }
                                .code(),
                            )),
                        }),
                        code: QTransform {
                            position: Vec3::ZERO,
                            rotation: Quat::from_rotation_y(0.5),
                            at_rest: true,
                        }
                        .code(),
                    },
                ]),
            }),
        ),
        (
            "disconnect",
            encode_server(&ServerMsg::Disconnect {
                reason: DisconnectReason::Flooding,
            }),
        ),
        (
            "mesh",
            encode_server(&ServerMsg::Mesh(MeshData {
                model: 1,
                positions: vec![[0.0, 1.0, -2.0], [0.5, 0.0, 0.0], [0.0, 0.0, 1.0]],
                triangles: vec![[0, 1, 2]],
            })),
        ),
    ]
}

/// Version 4 (3 had no role in the hello). Every kind of message, client then server, in kind order.
const PINNED: &[(&str, &str)] = &[
    ("hello", "000403746f6b01"),
    ("input", "0107027f03fb"),
    ("ack", "020200fb2c010501fb2b01"),
    ("bye", "03"),
    ("welcome", "000101043cfbe803"),
    (
        "model",
        "01000b64656661756c742d636172fdefcdab8967452301010000803f000000bf0000803e0000804008",
    ),
    ("spawn", "020300"),
    ("keyframe", "032a0101020000000603fb020809"),
    ("damage", "042b01010a000000046b493956"),
    ("transforms", "052c0e1e8001010800fe0608102055aa55"),
    ("disconnect", "060b"),
    (
        "mesh",
        "070103000000000000803f000000c00000003f000000000000000000000000000000000000803f01000102",
    ),
];

#[test]
fn the_protocol_version_pins_the_quantum_and_the_encodings() {
    assert_eq!(PROTOCOL_VERSION, 4, "bump together with the bytes below");
    assert_eq!(
        DISP_QUANTUM_M,
        1.0 / 1024.0,
        "the quantum is part of the format"
    );
    let got = messages();
    for (kind, bytes) in &got {
        println!("(\"{kind}\", \"{}\"),", hex(bytes));
    }
    // One of each kind: a new message kind must be pinned too.
    let kinds = |b: &[u8]| b[0];
    let client: Vec<u8> = got[..4].iter().map(|(_, b)| kinds(b)).collect();
    let server: Vec<u8> = got[4..].iter().map(|(_, b)| kinds(b)).collect();
    assert_eq!(client, (0..4).collect::<Vec<u8>>());
    assert_eq!(server, (0..8).collect::<Vec<u8>>());
    assert_eq!(
        crumple_shared::wire::decode_server(&[8, 0], 16),
        Err(WireError::UnknownKind(8)),
        "a new server message kind: pin it here and bump PROTOCOL_VERSION"
    );
    assert_eq!(
        crumple_shared::wire::decode_client(&[4, 0], 16),
        Err(WireError::UnknownKind(4)),
        "a new client message kind: pin it here and bump PROTOCOL_VERSION"
    );
    assert_eq!(got.len(), PINNED.len(), "one pinned message of each kind");
    for ((kind, bytes), (pk, phex)) in got.iter().zip(PINNED) {
        assert_eq!(kind, pk);
        assert_eq!(
            &hex(bytes),
            phex,
            "{kind}: encoding changed; bump PROTOCOL_VERSION"
        );
    }
}
