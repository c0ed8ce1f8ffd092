//! The wire format: every message between server and client, its encoding,
//! and the quantisation of what it carries.
//!
//! Messages are serde types encoded by [`crate::codec`] (bincode 2, variable
//! length integers). Car transforms are bit-packed, coded against the
//! client's acknowledged transforms ([`transform`]); damage travels as the
//! core's quantised control-point displacements ([`crate::quant::QDisp`]),
//! only the points that changed, coded against the client's acknowledged
//! baseline ([`damage_code`]).
//! On the reliable stream every message is a length-prefixed frame
//! ([`framing`]). Decoding is bounded and typed: nothing here panics on
//! hostile bytes.
//!
//! What it does not do: decide what to send when (that is
//! [`crate::session`]) or touch sockets.

mod bits;
pub mod damage_code;
mod error;
pub mod framing;
mod messages;
pub mod transform;

pub use error::WireError;
pub use messages::{
    decode_client, decode_server, encode_client, encode_server, hello_protocol, CarDamage,
    ClientMsg, DisconnectReason, KeyframeCar, MeshData, ModelInfo, Role, ServerMsg, WireInput,
    MAX_MESH_BYTES,
};
pub use transform::{QTransform, QtCode};

/// Protocol version; a client with another version is refused (2: the
/// damage quantum is 2^-10 m, render meshes ride the stream; 3: damage and
/// transforms coded against acknowledged baselines, acks carry transforms,
/// damage split by point ranges; 4: the hello carries a [`Role`], driver or
/// spectator; pinned with the encodings in `tests/issue_8_protocol_pin.rs`).
pub const PROTOCOL_VERSION: u16 = 4;
/// Largest frame a client may send on its stream, bytes.
pub const MAX_CLIENT_FRAME: usize = 4 * 1024;
/// Largest frame the server sends on a stream, bytes (a keyframe of many cars).
pub const MAX_SERVER_FRAME: usize = 8 * 1024 * 1024;
/// Largest datagram either side accepts, bytes.
pub const MAX_DATAGRAM: usize = 64 * 1024;
/// Longest token a client may present, bytes.
pub const MAX_TOKEN_LEN: usize = 512;
