//! Wire errors.

/// Why bytes could not be read as a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The bytes are not a valid message.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// The message kind is not one this protocol knows.
    #[error("unknown message kind {0}")]
    UnknownKind(u8),
    /// A message or frame is larger than allowed.
    #[error("message of {len} bytes exceeds the limit of {limit}")]
    TooLarge {
        /// Bytes offered.
        len: usize,
        /// Bytes allowed.
        limit: usize,
    },
    /// A value is outside its allowed range.
    #[error("value out of range: {0}")]
    OutOfRange(&'static str),
    /// The message ended early.
    #[error("message ended early")]
    Truncated,
}
