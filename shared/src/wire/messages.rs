//! The messages.

use serde::{Deserialize, Serialize};

use super::{WireError, MAX_TOKEN_LEN};
use crate::codec::{self, CodecError};
use crate::digest::Digest;
use crate::mesh::RenderMesh;
use crate::quant::QDisp;
use crate::world::CarInput;

/// Driver input quantised to a byte per axis. `-128` is not a valid throttle
/// or steer (the range is symmetric).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WireInput {
    /// -127 ..= 127 (full reverse ..= full throttle).
    pub throttle: i8,
    /// 0 ..= 255.
    pub brake: u8,
    /// -127 ..= 127 (full right ..= full left).
    pub steer: i8,
}

impl WireInput {
    /// Quantises an input (sanitised first).
    pub fn from_input(input: CarInput) -> Self {
        let i = input.sanitised();
        Self {
            throttle: (i.throttle * 127.0).round() as i8,
            brake: (i.brake * 255.0).round() as u8,
            steer: (i.steer * 127.0).round() as i8,
        }
    }

    /// The input this stands for; `-128` throttle or steer is refused.
    pub fn to_input(self) -> Result<CarInput, WireError> {
        if self.throttle == i8::MIN || self.steer == i8::MIN {
            return Err(WireError::OutOfRange("input axis -128"));
        }
        Ok(CarInput {
            throttle: f32::from(self.throttle) / 127.0,
            brake: f32::from(self.brake) / 255.0,
            steer: f32::from(self.steer) / 127.0,
        })
    }
}

/// What a client joins as (in its [`ClientMsg::Hello`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Role {
    /// Drives a car if one is free (a full server of cars still admits it
    /// as a watcher: its welcome then carries no car).
    #[default]
    Driver,
    /// Never gets a car: it takes a client slot and is sent every car's
    /// damage and transforms, and any input it sends is
    /// [`DisconnectReason::NotYourCar`].
    Spectator,
}

/// From a client to the server.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ClientMsg {
    /// First message on the stream: protocol version, access token and role.
    Hello {
        /// [`super::PROTOCOL_VERSION`] of the client.
        protocol: u16,
        /// Access token (empty when the server needs none).
        token: String,
        /// Driver or spectator (since protocol 4).
        role: Role,
    },
    /// Datagram: the newest input for the client's car.
    Input {
        /// Increases with every input; older ones are ignored.
        seq: u32,
        /// The car the client drives.
        car: u32,
        /// The input.
        input: WireInput,
    },
    /// Datagram: the tick of the damage state the client now holds, per
    /// car, and of the newest transforms message it received.
    Ack {
        /// `(car, tick)` pairs.
        cars: Vec<(u32, u64)>,
        /// Tick of the newest transforms message received (0: none new).
        transforms: u64,
    },
    /// Stream: the client leaves.
    Bye,
}

/// A car model: what a client needs to rebuild its meshes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Model id, unique within the session.
    pub model: u32,
    /// Name of the render-mesh asset (`default-car` is built in).
    pub asset: String,
    /// Digest of the asset's positions and triangles.
    pub mesh_digest: Digest,
    /// Rest positions of the control points (exact `f32`).
    pub rest: Vec<[f32; 3]>,
    /// Skinning falloff power.
    pub skin_alpha: f32,
    /// Skinning influences per vertex (0 = dense).
    pub skin_k: u16,
}

/// Largest render mesh the server sends to a client that lacks the asset:
/// [`MeshData::wire_bytes`] (12 bytes per vertex, 12 per triangle) at most.
pub const MAX_MESH_BYTES: usize = 4 * 1024 * 1024;

/// A model's render mesh, sent once per model on the stream to clients that
/// may not have the asset: positions as raw `f32` (bit-exact, so the
/// client's digest matches), triangles as `u32` indices (variable-length on
/// the wire). The client checks it against [`ModelInfo::mesh_digest`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeshData {
    /// The model it belongs to.
    pub model: u32,
    /// Vertex positions (car frame, metres).
    pub positions: Vec<[f32; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

impl MeshData {
    /// The mesh of model `model`, refused ([`WireError::TooLarge`]) when
    /// over [`MAX_MESH_BYTES`].
    pub fn new(model: u32, mesh: &RenderMesh) -> Result<Self, WireError> {
        let len = Self::bytes_for(mesh.positions.len(), mesh.triangles.len());
        if len > MAX_MESH_BYTES {
            return Err(WireError::TooLarge {
                len,
                limit: MAX_MESH_BYTES,
            });
        }
        Ok(Self {
            model,
            positions: mesh.positions.iter().map(|p| p.to_array()).collect(),
            triangles: mesh.triangles.clone(),
        })
    }

    fn bytes_for(vertices: usize, triangles: usize) -> usize {
        vertices
            .saturating_mul(12)
            .saturating_add(triangles.saturating_mul(12))
    }

    /// The size that counts against [`MAX_MESH_BYTES`].
    pub fn wire_bytes(&self) -> usize {
        Self::bytes_for(self.positions.len(), self.triangles.len())
    }

    /// The render mesh (validated like any mesh).
    pub fn to_mesh(&self) -> Result<RenderMesh, crate::mesh::MeshError> {
        RenderMesh::new(
            self.positions
                .iter()
                .map(|p| glam::Vec3::from_array(*p))
                .collect(),
            self.triangles.clone(),
            &crate::mesh::MeshLimits::default(),
        )
    }
}

/// One car's complete damage state.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyframeCar {
    /// The car.
    pub car: u32,
    /// Every control point's quantised displacement.
    pub points: Vec<QDisp>,
    /// Digest of that state ([`crate::world::digest_points`]).
    pub digest: Digest,
}

/// One car's damage changes (or one part of them, by point range): every
/// point that changed after the client's acknowledged baseline, coded
/// against the baseline's values ([`super::damage_code`]). Applying all
/// parts to the baseline gives exactly the server's state at the message's
/// tick.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CarDamage {
    /// The car.
    pub car: u32,
    /// The low 32 bits of the digest of the car's whole state at the
    /// message's tick ([`crate::world::digest_points`]).
    pub digest: [u8; 4],
    /// Baseline, part and points ([`super::damage_code`]). Shared: the
    /// server hands the same encoding to every client with the same
    /// baseline (on the wire, the same bytes as a `Vec<u8>`).
    pub packed: std::sync::Arc<[u8]>,
}

impl CarDamage {
    /// The wire form of a digest.
    pub fn short_digest(d: Digest) -> [u8; 4] {
        (d.0 as u32).to_le_bytes()
    }
}

/// Why a connection is closed (sent as the QUIC close code).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, thiserror::Error)]
pub enum DisconnectReason {
    /// The server is shutting down.
    #[error("server shutting down")]
    Shutdown,
    /// The client said goodbye.
    #[error("client left")]
    ClientLeft,
    /// No free slot.
    #[error("server full")]
    ServerFull,
    /// Missing, expired or forged token.
    #[error("invalid token")]
    BadToken,
    /// Another protocol version.
    #[error("protocol version mismatch")]
    ProtocolVersion,
    /// Bytes that are not a message.
    #[error("malformed message")]
    Malformed,
    /// A message kind this protocol does not know.
    #[error("unknown message kind")]
    UnknownKind,
    /// A message or frame over its size limit.
    #[error("message too large")]
    TooLarge,
    /// Input for a car the client does not drive.
    #[error("input for a car the client does not own")]
    NotYourCar,
    /// An input value out of range.
    #[error("input value out of range")]
    BadInput,
    /// A message in the wrong phase (e.g. input before hello).
    #[error("message out of order")]
    OutOfOrder,
    /// Too many messages.
    #[error("too many messages")]
    Flooding,
    /// No message for too long.
    #[error("timed out")]
    Timeout,
    /// Another session holds the same token subject (the older one is
    /// replaced, or the newer one refused, as the server is configured).
    #[error("another session holds this identity")]
    DuplicateIdentity,
    /// State was sent but not acknowledged for longer than the limit.
    #[error("no acknowledgement for too long")]
    AckTimeout,
}

impl DisconnectReason {
    /// Every reason, in code order.
    pub const ALL: [Self; 15] = [
        Self::Shutdown,
        Self::ClientLeft,
        Self::ServerFull,
        Self::BadToken,
        Self::ProtocolVersion,
        Self::Malformed,
        Self::UnknownKind,
        Self::TooLarge,
        Self::NotYourCar,
        Self::BadInput,
        Self::OutOfOrder,
        Self::Flooding,
        Self::Timeout,
        Self::DuplicateIdentity,
        Self::AckTimeout,
    ];

    /// The application close code (QUIC `VarInt`).
    pub fn code(self) -> u32 {
        Self::ALL.iter().position(|r| *r == self).unwrap_or(0) as u32 + 1
    }

    /// The reason of a close code, if it is one of ours.
    pub fn from_code(code: u64) -> Option<Self> {
        code.checked_sub(1)
            .and_then(|i| Self::ALL.get(usize::try_from(i).ok()?).copied())
    }
}

/// From the server to a client.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ServerMsg {
    /// Stream: the client is in.
    Welcome {
        /// The client's id.
        client: u32,
        /// The car it drives, if any.
        car: Option<u32>,
        /// Server ticks per second.
        tick_hz: u16,
        /// The server's current tick.
        tick: u64,
    },
    /// Stream: a car model.
    Model(ModelInfo),
    /// Stream: a car of a model exists.
    Spawn {
        /// The car.
        car: u32,
        /// Its model.
        model: u32,
    },
    /// Stream: complete damage state of some cars at a tick.
    Keyframe {
        /// The tick.
        tick: u64,
        /// The cars.
        cars: Vec<KeyframeCar>,
    },
    /// Datagram: damage changes at a tick.
    Damage {
        /// The tick.
        tick: u64,
        /// Per car.
        cars: Vec<CarDamage>,
    },
    /// Datagram: transforms of some cars at a tick.
    Transforms {
        /// The tick.
        tick: u64,
        /// The cars, coded against the client's acknowledged transforms
        /// ([`super::transform::pack_transforms`]).
        packed: Vec<u8>,
    },
    /// Stream: the server closes the connection.
    Disconnect {
        /// Why.
        reason: DisconnectReason,
    },
    /// Stream: a model's render mesh (after its [`ServerMsg::Model`], for
    /// every model but the built-in default car).
    Mesh(MeshData),
}

const CLIENT_KINDS: u8 = 4;
const SERVER_KINDS: u8 = 8;

fn decode<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    kinds: u8,
    limit: usize,
) -> Result<T, WireError> {
    match bytes.first() {
        None => return Err(WireError::Truncated),
        Some(&k) if k >= kinds => return Err(WireError::UnknownKind(k)),
        Some(_) => {}
    }
    codec::decode(bytes, limit).map_err(|e| match e {
        CodecError::TooLong { len, limit } => WireError::TooLarge { len, limit },
        other => WireError::Malformed(other.to_string()),
    })
}

/// Encodes a client message.
pub fn encode_client(msg: &ClientMsg) -> Vec<u8> {
    // Encoding plain data into a Vec cannot fail.
    codec::encode(msg).unwrap_or_default()
}

/// Encodes a server message.
pub fn encode_server(msg: &ServerMsg) -> Vec<u8> {
    codec::encode(msg).unwrap_or_default()
}

/// The protocol version a hello frame announces, read from its start only:
/// a hello of another version may have other fields after it (protocol 3's
/// had no role), and is then refused for its version, not as malformed.
/// `None` if the bytes do not start like a hello.
pub fn hello_protocol(bytes: &[u8]) -> Option<u16> {
    /// The fields every version's hello starts with.
    #[derive(Deserialize)]
    enum HelloHead {
        Hello { protocol: u16 },
    }
    match codec::decode_prefix::<HelloHead>(bytes) {
        Ok(HelloHead::Hello { protocol }) => Some(protocol),
        Err(_) => None,
    }
}

/// Decodes a client message of at most `limit` bytes and checks its values.
pub fn decode_client(bytes: &[u8], limit: usize) -> Result<ClientMsg, WireError> {
    let msg: ClientMsg = decode(bytes, CLIENT_KINDS, limit)?;
    if let ClientMsg::Hello { token, .. } = &msg {
        if token.len() > MAX_TOKEN_LEN {
            return Err(WireError::TooLarge {
                len: token.len(),
                limit: MAX_TOKEN_LEN,
            });
        }
    }
    Ok(msg)
}

/// Decodes a server message of at most `limit` bytes and checks its values.
pub fn decode_server(bytes: &[u8], limit: usize) -> Result<ServerMsg, WireError> {
    let msg: ServerMsg = decode(bytes, SERVER_KINDS, limit)?;
    let in_range = |q: &QDisp| q.is_in_range();
    let ok = match &msg {
        // Damage deltas are checked where they are applied, against the
        // baseline ([`super::damage_code::decode_delta`]).
        ServerMsg::Keyframe { cars, .. } => cars.iter().all(|c| c.points.iter().all(in_range)),
        ServerMsg::Model(m) => {
            m.rest.iter().all(|p| p.iter().all(|c| c.is_finite())) && m.skin_alpha.is_finite()
        }
        ServerMsg::Mesh(m) => {
            if m.wire_bytes() > MAX_MESH_BYTES {
                return Err(WireError::TooLarge {
                    len: m.wire_bytes(),
                    limit: MAX_MESH_BYTES,
                });
            }
            m.positions.iter().all(|p| p.iter().all(|c| c.is_finite()))
        }
        _ => true,
    };
    if ok {
        Ok(msg)
    } else {
        Err(WireError::OutOfRange("displacement or model value"))
    }
}

#[cfg(test)]
mod tests {
    use super::super::MAX_SERVER_FRAME;
    use super::*;

    #[test]
    fn every_reason_has_a_distinct_code() {
        for r in DisconnectReason::ALL {
            assert_eq!(DisconnectReason::from_code(u64::from(r.code())), Some(r));
        }
        assert_eq!(DisconnectReason::from_code(0), None);
        assert_eq!(DisconnectReason::from_code(999), None);
    }

    #[test]
    fn unknown_kinds_and_garbage_are_typed_errors() {
        assert_eq!(decode_client(&[], 100), Err(WireError::Truncated));
        assert_eq!(
            decode_client(&[9, 1, 2], 100),
            Err(WireError::UnknownKind(9))
        );
        assert!(matches!(
            decode_client(&[0, 0xff, 0xff], 100),
            Err(WireError::Malformed(_))
        ));
        let hello = encode_client(&ClientMsg::Hello {
            protocol: 1,
            token: "x".repeat(MAX_TOKEN_LEN + 1),
            role: Role::Driver,
        });
        assert!(matches!(
            decode_client(&hello, 4096),
            Err(WireError::TooLarge { .. })
        ));
        assert!(matches!(
            decode_client(&hello, 10),
            Err(WireError::TooLarge { .. })
        ));
    }

    #[test]
    fn a_hello_of_any_version_shows_its_version() {
        let hello = encode_client(&ClientMsg::Hello {
            protocol: 4,
            token: "tok".into(),
            role: Role::Spectator,
        });
        assert_eq!(hello_protocol(&hello), Some(4));
        // Protocol 3's hello: kind, version, token, no role.
        let v3 = [0u8, 3, 3, b't', b'o', b'k'];
        assert!(decode_client(&v3, 100).is_err());
        assert_eq!(hello_protocol(&v3), Some(3));
        // A version over 250 (a varint of three bytes).
        let big = encode_client(&ClientMsg::Hello {
            protocol: 9000,
            token: String::new(),
            role: Role::Driver,
        });
        assert_eq!(hello_protocol(&big), Some(9000));
        assert_eq!(hello_protocol(&encode_client(&ClientMsg::Bye)), None);
        assert_eq!(hello_protocol(&[]), None);
    }

    #[test]
    fn inputs_round_trip_and_refuse_minus_128() {
        let i = CarInput {
            throttle: 0.5,
            brake: 1.0,
            steer: -1.0,
        };
        let w = WireInput::from_input(i);
        let back = w.to_input().unwrap();
        assert!((back.throttle - 0.5).abs() < 0.01 && back.brake == 1.0 && back.steer == -1.0);
        let bad = WireInput {
            throttle: i8::MIN,
            ..w
        };
        assert!(bad.to_input().is_err());
    }

    #[test]
    fn meshes_round_trip_bit_exact_and_are_bounded() {
        let mesh = crate::mesh::default_car();
        let data = MeshData::new(3, &mesh).unwrap_or_else(|e| panic!("{e}"));
        let bytes = encode_server(&ServerMsg::Mesh(data.clone()));
        // Raw f32 positions plus small varint indices: under 12 + 12 bytes
        // per vertex and triangle, over 12 per vertex.
        assert!(bytes.len() <= data.wire_bytes() + 16, "{}", bytes.len());
        assert!(bytes.len() > mesh.positions.len() * 12);
        match decode_server(&bytes, MAX_SERVER_FRAME) {
            Ok(ServerMsg::Mesh(back)) => {
                assert_eq!(back, data);
                let m = back.to_mesh().unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(m.digest(), mesh.digest());
            }
            other => panic!("{other:?}"),
        }
        // Over the limit: refused when built and when decoded.
        let n = MAX_MESH_BYTES / 12 + 1;
        let big = MeshData {
            model: 0,
            positions: vec![[0.0; 3]; n],
            triangles: vec![],
        };
        let bytes = encode_server(&ServerMsg::Mesh(big));
        assert!(matches!(
            decode_server(&bytes, MAX_SERVER_FRAME),
            Err(WireError::TooLarge {
                limit: MAX_MESH_BYTES,
                ..
            })
        ));
        let nan = MeshData {
            model: 0,
            positions: vec![[f32::NAN; 3]],
            triangles: vec![],
        };
        assert!(matches!(
            decode_server(&encode_server(&ServerMsg::Mesh(nan)), MAX_SERVER_FRAME),
            Err(WireError::OutOfRange(_))
        ));
    }

    #[test]
    fn out_of_range_displacements_are_refused() {
        let msg = ServerMsg::Keyframe {
            tick: 3,
            cars: vec![KeyframeCar {
                car: 0,
                points: vec![QDisp([1 << 20, 0, 0])],
                digest: Digest(1),
            }],
        };
        let bytes = encode_server(&msg);
        assert!(matches!(
            decode_server(&bytes, 1 << 16),
            Err(WireError::OutOfRange(_))
        ));
    }
}
