//! The one place that knows the binary encoding (bincode 2 with serde, fixed
//! little-endian integers). Everything else calls [`encode`] and [`decode`],
//! so the codec can be swapped (postcard is the maintained alternative).

use serde::{de::DeserializeOwned, Serialize};

/// A decoding or encoding failure.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    /// The bytes could not be decoded into the expected type.
    #[error("malformed bytes: {0}")]
    Decode(String),
    /// The value could not be encoded.
    #[error("cannot encode: {0}")]
    Encode(String),
    /// The input is longer than the limit the caller allows.
    #[error("input of {len} bytes exceeds the limit of {limit}")]
    TooLong {
        /// Bytes offered.
        len: usize,
        /// Bytes allowed.
        limit: usize,
    },
    /// Bytes were left over after a complete value.
    #[error("{0} trailing bytes after the value")]
    Trailing(usize),
}

use bincode::config::{Configuration, LittleEndian, NoLimit, Varint};

/// The encoding: little-endian, variable-length integers.
const CONFIG: Configuration<LittleEndian, Varint, NoLimit> = bincode::config::standard()
    .with_little_endian()
    .with_variable_int_encoding();

/// Hard ceiling on what one decode may allocate, whatever the caller's limit.
const ALLOC_LIMIT: usize = 1 << 24;

/// Encodes a value.
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, CodecError> {
    bincode::serde::encode_to_vec(value, CONFIG).map_err(|e| CodecError::Encode(e.to_string()))
}

/// Decodes exactly one value from `bytes`, which must not exceed `limit` bytes
/// and must hold nothing after the value.
pub fn decode<T: DeserializeOwned>(bytes: &[u8], limit: usize) -> Result<T, CodecError> {
    if bytes.len() > limit {
        return Err(CodecError::TooLong {
            len: bytes.len(),
            limit,
        });
    }
    let cfg = CONFIG.with_limit::<ALLOC_LIMIT>();
    let (value, used) = bincode::serde::decode_from_slice(bytes, cfg)
        .map_err(|e| CodecError::Decode(e.to_string()))?;
    if used != bytes.len() {
        return Err(CodecError::Trailing(bytes.len() - used));
    }
    Ok(value)
}

/// Decodes one value from the start of `bytes`, ignoring what follows (for
/// reading the fields a message of another version shares with ours).
pub fn decode_prefix<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let cfg = CONFIG.with_limit::<ALLOC_LIMIT>();
    bincode::serde::decode_from_slice(bytes, cfg)
        .map(|(value, _)| value)
        .map_err(|e| CodecError::Decode(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_rejects_garbage() {
        let v: (u32, Vec<i32>, String) = (7, vec![-1, 2, 300_000], "car".into());
        let bytes = encode(&v).unwrap();
        let back: (u32, Vec<i32>, String) = decode(&bytes, 1024).unwrap();
        assert_eq!(v, back);
        assert!(matches!(
            decode::<(u32, Vec<i32>, String)>(&bytes[..bytes.len() - 1], 1024),
            Err(CodecError::Decode(_))
        ));
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(matches!(
            decode::<(u32, Vec<i32>, String)>(&extra, 1024),
            Err(CodecError::Trailing(1))
        ));
        assert!(matches!(
            decode::<(u32, Vec<i32>, String)>(&bytes, 2),
            Err(CodecError::TooLong { .. })
        ));
    }
}
