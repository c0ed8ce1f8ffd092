//! Bit-level packing: fixed-width fields and exponential-Golomb codes
//! (small numbers in few bits, any `u32` in at most 65 + k).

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

    /// Writes `v` as an order-`k` exponential-Golomb code
    /// ([`eg_bits`] bits): `(v >> k) + 1` in unary length then binary,
    /// then the low `k` bits of `v`.
    pub(super) fn write_eg(&mut self, v: u32, k: u32) {
        let m = (u64::from(v) >> k) + 1;
        let len = 64 - m.leading_zeros();
        // The unary prefix, `len - 1` zeros then a one, a field at a time
        // (the bits go out low first).
        let mut zeros = len - 1;
        while zeros > 31 {
            self.write(0, 31);
            zeros -= 31;
        }
        self.write(1 << zeros, zeros + 1);
        let rest = m & !(1u64 << (len - 1));
        // `len - 1` is at most 32.
        if len > 1 {
            self.write(rest as u32, len - 1);
        }
        if k > 0 {
            self.write(v, k);
        }
    }

    /// Bits written so far.
    pub(super) fn bits(&self) -> usize {
        self.bytes.len() * 8 + self.used as usize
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

    /// Reads an order-`k` exponential-Golomb code of a `u32`; a code for a
    /// larger number is [`WireError::Malformed`].
    pub(super) fn read_eg(&mut self, k: u32) -> Result<u32, WireError> {
        let mut zeros = 0;
        while self.read(1)? == 0 {
            zeros += 1;
            if zeros > 32 {
                return Err(WireError::Malformed("exp-Golomb code too long".into()));
            }
        }
        let rest = if zeros > 0 {
            u64::from(self.read(zeros)?)
        } else {
            0
        };
        let m = (1u64 << zeros) | rest;
        let low = if k > 0 { u64::from(self.read(k)?) } else { 0 };
        let v = ((m - 1) << k) | low;
        u32::try_from(v).map_err(|_| WireError::Malformed("exp-Golomb value over u32".into()))
    }

    /// Whether only zero padding (less than a byte) is left.
    pub(super) fn at_end(&self) -> bool {
        self.pos == self.bytes.len() && self.have < 8 && self.acc == 0
    }
}

/// Bits of `v` as an order-`k` exponential-Golomb code.
pub(super) fn eg_bits(v: u32, k: u32) -> u32 {
    let m = (u64::from(v) >> k) + 1;
    let len = 64 - m.leading_zeros();
    2 * len - 1 + k
}

/// Zigzag: small magnitudes of either sign to small unsigned numbers.
pub(super) fn zigzag(v: i32) -> u32 {
    ((v << 1) ^ (v >> 31)) as u32
}

/// The inverse of [`zigzag`].
pub(super) fn unzigzag(u: u32) -> i32 {
    ((u >> 1) as i32) ^ -((u & 1) as i32)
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

    #[test]
    fn exp_golomb_round_trips_and_costs_what_it_says() {
        let values = [0u32, 1, 2, 3, 7, 8, 100, 4095, 65_535, 1 << 31, u32::MAX];
        for k in [0, 1, 2, 5] {
            let mut w = BitWriter::default();
            let mut bits = 0;
            for &v in &values {
                w.write_eg(v, k);
                bits += eg_bits(v, k) as usize;
                assert_eq!(w.bits(), bits, "v {v} k {k}");
            }
            let bytes = w.finish();
            let mut r = BitReader::new(&bytes);
            for &v in &values {
                assert_eq!(r.read_eg(k).unwrap(), v);
            }
            assert!(r.at_end());
        }
        assert_eq!(eg_bits(0, 0), 1);
        assert_eq!(eg_bits(3, 2), 3);
        // All zeros never ends.
        let mut r = BitReader::new(&[0; 16]);
        assert!(matches!(r.read_eg(0), Err(WireError::Malformed(_))));
        for v in [0, 1, -1, 2, -2, i32::MAX, i32::MIN] {
            assert_eq!(unzigzag(zigzag(v)), v);
        }
        assert_eq!(zigzag(-1), 1);
        assert_eq!(zigzag(1), 2);
    }

    /// The prefix written as one field gives the bits it gave one bit at a
    /// time (the wire format must not change).
    #[test]
    fn exp_golomb_bits_are_the_definitions() {
        fn by_definition(w: &mut BitWriter, v: u32, k: u32) {
            let m = (u64::from(v) >> k) + 1;
            let len = 64 - m.leading_zeros();
            for _ in 1..len {
                w.write(0, 1);
            }
            w.write(1, 1);
            if len > 1 {
                w.write((m & !(1u64 << (len - 1))) as u32, len - 1);
            }
            if k > 0 {
                w.write(v, k);
            }
        }
        let values = [0u32, 1, 2, 3, 7, 8, 100, 4095, 65_535, 1 << 31, u32::MAX];
        for k in [0, 1, 2, 5, 31] {
            for offset in 0..8 {
                let (mut fast, mut slow) = (BitWriter::default(), BitWriter::default());
                fast.write(0x5a, offset);
                slow.write(0x5a, offset);
                for &v in &values {
                    fast.write_eg(v, k);
                    by_definition(&mut slow, v, k);
                }
                assert_eq!(fast.finish(), slow.finish(), "k {k} offset {offset}");
            }
        }
    }
}
