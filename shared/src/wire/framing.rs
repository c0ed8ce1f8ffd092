//! Length-prefixed frames on a byte stream: a `u32` little-endian length,
//! then the message. The decoder takes bytes in any chunking and refuses a
//! frame longer than its limit before buffering it.

use std::collections::VecDeque;

use super::WireError;

/// Prefixes a message with its length.
pub fn frame(message: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(message.len() + 4);
    out.extend_from_slice(&(message.len() as u32).to_le_bytes());
    out.extend_from_slice(message);
    out
}

/// Reassembles frames from stream bytes.
#[derive(Debug)]
pub struct FrameDecoder {
    limit: usize,
    buf: Vec<u8>,
    ready: VecDeque<Vec<u8>>,
}

impl FrameDecoder {
    /// A decoder that refuses frames longer than `limit` bytes.
    pub fn new(limit: usize) -> Self {
        Self {
            limit,
            buf: Vec::new(),
            ready: VecDeque::new(),
        }
    }

    /// Adds stream bytes; complete frames become available to [`Self::next_frame`].
    pub fn push(&mut self, bytes: &[u8]) -> Result<(), WireError> {
        self.buf.extend_from_slice(bytes);
        loop {
            let Some(head) = self.buf.get(..4) else {
                return Ok(());
            };
            let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
            if len > self.limit {
                return Err(WireError::TooLarge {
                    len,
                    limit: self.limit,
                });
            }
            if self.buf.len() < 4 + len {
                return Ok(());
            }
            let rest = self.buf.split_off(4 + len);
            let mut whole = std::mem::replace(&mut self.buf, rest);
            whole.drain(..4);
            self.ready.push_back(whole);
        }
    }

    /// The next complete frame.
    pub fn next_frame(&mut self) -> Option<Vec<u8>> {
        self.ready.pop_front()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reassembles_any_chunking_and_refuses_oversize() {
        let msgs: Vec<Vec<u8>> = (0..5u8).map(|i| vec![i; i as usize * 3]).collect();
        let stream: Vec<u8> = msgs.iter().flat_map(|m| frame(m)).collect();
        for chunk in [1, 2, 3, 7, 100] {
            let mut d = FrameDecoder::new(64);
            let mut got = Vec::new();
            for c in stream.chunks(chunk) {
                d.push(c).unwrap();
                while let Some(f) = d.next_frame() {
                    got.push(f);
                }
            }
            assert_eq!(got, msgs, "chunk {chunk}");
        }
        let mut d = FrameDecoder::new(8);
        assert!(matches!(
            d.push(&frame(&[0; 9])),
            Err(WireError::TooLarge { len: 9, limit: 8 })
        ));
    }
}
