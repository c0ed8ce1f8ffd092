//! Bit-level packing for fixed-width fields.

use super::WireError;

/// Appends fields of 1..=32 bits, least significant bit first.
#[derive(Debug, Default)]
pub(super) struct BitWriter {
    bytes: Vec<u8>,
    acc: u64,
    used: u32,
}

impl BitWriter {
    /// Writes the low `bits` bits of `value`.
    pub(super) fn write(&mut self, value: u32, bits: u32) {
        debug_assert!(bits <= 32);
        let mask = if bits == 32 {
            u32::MAX
        } else {
            (1 << bits) - 1
        };
        self.acc |= u64::from(value & mask) << self.used;
        self.used += bits;
        while self.used >= 8 {
            self.bytes.push(self.acc as u8);
            self.acc >>= 8;
            self.used -= 8;
        }
    }

    /// The packed bytes (the last byte zero-padded).
    pub(super) fn finish(mut self) -> Vec<u8> {
        if self.used > 0 {
            self.bytes.push(self.acc as u8);
        }
        self.bytes
    }
}

/// Reads fields written by [`BitWriter`].
#[derive(Debug)]
pub(super) struct BitReader<'a> {
    bytes: &'a [u8],
    pos: usize,
    acc: u64,
    have: u32,
}

impl<'a> BitReader<'a> {
    pub(super) fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            pos: 0,
            acc: 0,
            have: 0,
        }
    }

    /// Reads `bits` bits.
    pub(super) fn read(&mut self, bits: u32) -> Result<u32, WireError> {
        while self.have < bits {
            let b = *self.bytes.get(self.pos).ok_or(WireError::Truncated)?;
            self.acc |= u64::from(b) << self.have;
            self.pos += 1;
            self.have += 8;
        }
        let mask = if bits == 32 {
            u64::from(u32::MAX)
        } else {
            (1u64 << bits) - 1
        };
        let v = (self.acc & mask) as u32;
        self.acc >>= bits;
        self.have -= bits;
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_mixed_widths() {
        let fields = [
            (5u32, 3u32),
            (0x3ffff, 18),
            (1, 1),
            (0, 9),
            (0xdead_beef, 32),
            (77, 7),
        ];
        let mut w = BitWriter::default();
        for &(v, b) in &fields {
            w.write(v, b);
        }
        let bytes = w.finish();
        assert_eq!(
            bytes.len(),
            (3u32 + 18 + 1 + 9 + 32 + 7).div_ceil(8) as usize
        );
        let mut r = BitReader::new(&bytes);
        for &(v, b) in &fields {
            assert_eq!(r.read(b).unwrap(), v);
        }
        assert_eq!(r.read(8), Err(WireError::Truncated));
    }
}
