//! A car's damage delta in few bits: every point that changed since the
//! client's acknowledged baseline, as its index gap and its displacement
//! *relative to the baseline's value* in order-k exponential-Golomb codes
//! (k chosen per delta for the fewest bits), so a dent settling by a quantum
//! costs a few bits per axis and a fresh crush no more than its range needs.
//! The decoded values are absolute (baseline plus difference), so a client
//! holding the baseline ends bit-exact.
//!
//! A delta too large for one datagram is split into `parts` point ranges
//! ([`part_range`]), each holding every changed point of its range against
//! the same baseline; the client applies a tick once it holds all parts.
//!
//! Layout, least significant bit first:
//!
//! | field | code |
//! |---|---|
//! | ticks from the baseline to the message's tick | exp-Golomb k = 2 |
//! | ticks since the server first sent a state newer than the baseline | exp-Golomb k = 2 |
//! | parts - 1 | exp-Golomb k = 0 |
//! | part (only when parts > 1) | exp-Golomb k = 0 |
//! | k of the values | 3 bits |
//! | points in this part | exp-Golomb k = 0 |
//! | per point: index gap from the previous point + 1 (from the range start) | exp-Golomb k = 0 |
//! | per point: x, y, z minus the baseline's, zigzag | exp-Golomb k |

use std::ops::Range;

use super::bits::{eg_bits, unzigzag, zigzag, BitReader, BitWriter};
use super::WireError;
use crate::quant::QDisp;

/// Most parts one car's delta may be split into.
pub const MAX_PARTS: u32 = 255;

/// What a packed delta says before its points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeltaHeader {
    /// The message's tick minus the baseline's (0: the baseline is the tick).
    pub base_ago: u32,
    /// Ticks since the server first sent this client a state newer than
    /// the baseline (0: now): how long the client has been behind what was
    /// sent, for its staleness figures.
    pub stale_ago: u32,
    /// This part's index.
    pub part: u32,
    /// Parts of this tick's delta (1: not split).
    pub parts: u32,
}

/// The points part `part` of `parts` covers, of a car with `n` points.
pub fn part_range(n: usize, part: u32, parts: u32) -> Range<usize> {
    let parts = parts.max(1) as usize;
    let part = part as usize;
    n * part / parts..n * (part + 1) / parts
}

fn diff(q: QDisp, base: QDisp) -> [u32; 3] {
    let mut d = [0; 3];
    for (o, (a, b)) in d.iter_mut().zip(q.0.iter().zip(base.0)) {
        *o = zigzag(a.wrapping_sub(b));
    }
    d
}

fn cost(changed: &[(u16, QDisp)], base: &[QDisp], k: u32) -> u32 {
    changed
        .iter()
        .map(|&(i, q)| {
            let b = base.get(usize::from(i)).copied().unwrap_or(QDisp::ZERO);
            diff(q, b).iter().map(|&v| eg_bits(v, k)).sum::<u32>()
        })
        .sum()
}

/// Packs one part: `changed` are `(index, absolute value)`, ascending,
/// all inside the part's range; `base` is the baseline's state of every point.
pub fn encode_delta(header: DeltaHeader, base: &[QDisp], changed: &[(u16, QDisp)]) -> Vec<u8> {
    let k = (0..8u32)
        .min_by_key(|&k| cost(changed, base, k))
        .unwrap_or(0);
    let range = part_range(base.len(), header.part, header.parts);
    let mut w = BitWriter::default();
    w.write_eg(header.base_ago, 2);
    w.write_eg(header.stale_ago, 2);
    w.write_eg(header.parts.saturating_sub(1), 0);
    if header.parts > 1 {
        w.write_eg(header.part, 0);
    }
    w.write(k, 3);
    w.write_eg(changed.len() as u32, 0);
    let mut next = range.start as u32;
    for &(i, q) in changed {
        let i = u32::from(i);
        w.write_eg(i.saturating_sub(next), 0);
        next = i + 1;
        let b = base.get(i as usize).copied().unwrap_or(QDisp::ZERO);
        for v in diff(q, b) {
            w.write_eg(v, k);
        }
    }
    w.finish()
}

/// Packs a whole delta (`changed`: every point that changed since the
/// baseline, ascending) into as few parts as keep each within `max_bytes`
/// (1, 2, 4, … up to [`MAX_PARTS`] ranges); `None` if even that does not fit.
pub fn encode_split(
    base_ago: u32,
    stale_ago: u32,
    base: &[QDisp],
    changed: &[(u16, QDisp)],
    max_bytes: usize,
) -> Option<Vec<Vec<u8>>> {
    let mut parts = 1u32;
    loop {
        let mut out = Vec::with_capacity(parts as usize);
        let mut from = 0;
        for part in 0..parts {
            let range = part_range(base.len(), part, parts);
            let to = from
                + changed[from..]
                    .iter()
                    .take_while(|(i, _)| usize::from(*i) < range.end)
                    .count();
            let header = DeltaHeader {
                base_ago,
                stale_ago,
                part,
                parts,
            };
            out.push(encode_delta(header, base, &changed[from..to]));
            from = to;
        }
        if out.iter().all(|p| p.len() <= max_bytes) {
            return Some(out);
        }
        if parts >= MAX_PARTS {
            return None;
        }
        parts = (parts * 2).min(MAX_PARTS);
    }
}

/// Reads a packed delta's header.
pub fn decode_header(packed: &[u8]) -> Result<DeltaHeader, WireError> {
    let mut r = BitReader::new(packed);
    read_header(&mut r)
}

fn read_header(r: &mut BitReader<'_>) -> Result<DeltaHeader, WireError> {
    let base_ago = r.read_eg(2)?;
    let stale_ago = r.read_eg(2)?;
    let parts = r.read_eg(0)?.saturating_add(1);
    if parts > MAX_PARTS {
        return Err(WireError::OutOfRange("damage parts"));
    }
    let part = if parts > 1 { r.read_eg(0)? } else { 0 };
    if part >= parts {
        return Err(WireError::OutOfRange("damage part index"));
    }
    Ok(DeltaHeader {
        base_ago,
        stale_ago,
        part,
        parts,
    })
}

/// Unpacks a delta against `base` (the baseline's state): its header and
/// the absolute `(index, value)` of every changed point of its range,
/// ascending. Indices outside the part's range, values outside
/// ±[`crate::quant::DISP_LIMIT_Q`] and trailing bits are refused.
pub fn decode_delta(
    packed: &[u8],
    base: &[QDisp],
) -> Result<(DeltaHeader, Vec<(u16, QDisp)>), WireError> {
    let mut r = BitReader::new(packed);
    let header = read_header(&mut r)?;
    let range = part_range(base.len(), header.part, header.parts);
    let k = r.read(3)?;
    let count = r.read_eg(0)? as usize;
    if count > range.len() {
        return Err(WireError::OutOfRange("damage point count"));
    }
    let mut points = Vec::with_capacity(count);
    let mut next = range.start as u64;
    for _ in 0..count {
        let i = next + u64::from(r.read_eg(0)?);
        if i >= range.end as u64 {
            return Err(WireError::OutOfRange("damage point index"));
        }
        next = i + 1;
        let b = base[i as usize];
        let mut q = [0i32; 3];
        for (o, bc) in q.iter_mut().zip(b.0) {
            *o = bc.wrapping_add(unzigzag(r.read_eg(k)?));
        }
        let q = QDisp(q);
        if !q.is_in_range() {
            return Err(WireError::OutOfRange("displacement"));
        }
        points.push((i as u16, q));
    }
    if !r.at_end() {
        return Err(WireError::Malformed("bits after a damage delta".into()));
    }
    Ok((header, points))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quant::DISP_LIMIT_Q;

    fn base(n: usize) -> Vec<QDisp> {
        (0..n as i32)
            .map(|i| QDisp([i * 7 - 200, -i, (i * 13) % 300]))
            .collect()
    }

    #[test]
    fn round_trips_small_and_large_changes_in_few_bits() {
        let b = base(60);
        let settle: Vec<(u16, QDisp)> = (0..60u16)
            .step_by(3)
            .map(|i| {
                let q = b[usize::from(i)].0;
                (i, QDisp([q[0] + 1, q[1] - 1, q[2]]))
            })
            .collect();
        let h = DeltaHeader {
            base_ago: 6,
            stale_ago: 3,
            part: 0,
            parts: 1,
        };
        let packed = encode_delta(h, &b, &settle);
        // 20 points, one quantum on two axes: 3 bits of gap and 7 of values
        // a point (the f32 baseline would be 20 * 96 bits = 240 bytes).
        assert!(packed.len() <= 28, "{} bytes", packed.len());
        assert_eq!(decode_delta(&packed, &b).unwrap(), (h, settle));
        let crush = vec![
            (0, QDisp([DISP_LIMIT_Q, -DISP_LIMIT_Q, 0])),
            (59, QDisp([-DISP_LIMIT_Q, 5, 3])),
        ];
        let packed = encode_delta(h, &b, &crush);
        assert_eq!(decode_delta(&packed, &b).unwrap().1, crush);
        assert_eq!(decode_header(&packed).unwrap(), h);
    }

    #[test]
    fn a_large_delta_splits_into_ranges_that_each_decode() {
        let b = vec![QDisp::ZERO; 512];
        let all: Vec<(u16, QDisp)> = (0..512u16)
            .map(|i| (i, QDisp([i32::from(i) * 7, -300, 1000 - i32::from(i)])))
            .collect();
        let parts = encode_split(0, 0, &b, &all, 400).unwrap();
        assert!(parts.len() > 1 && parts.iter().all(|p| p.len() <= 400));
        let mut got = Vec::new();
        for (k, p) in parts.iter().enumerate() {
            let (h, pts) = decode_delta(p, &b).unwrap();
            assert_eq!((h.part, h.parts), (k as u32, parts.len() as u32));
            assert!(pts
                .iter()
                .all(|(i, _)| part_range(512, h.part, h.parts).contains(&usize::from(*i))));
            got.extend(pts);
        }
        assert_eq!(got, all);
        assert!(encode_split(0, 0, &b, &all, 2).is_none());
    }

    #[test]
    fn hostile_deltas_are_refused() {
        let b = base(10);
        let h = DeltaHeader {
            base_ago: 0,
            stale_ago: 0,
            part: 0,
            parts: 1,
        };
        // An index past the end.
        let mut w = BitWriter::default();
        w.write_eg(0, 2);
        w.write_eg(0, 2);
        w.write_eg(0, 0);
        w.write(0, 3);
        w.write_eg(1, 0);
        w.write_eg(10, 0);
        for _ in 0..3 {
            w.write_eg(0, 0);
        }
        assert!(decode_delta(&w.finish(), &b).is_err());
        // Out of range after adding the baseline.
        let far = vec![(1, QDisp([DISP_LIMIT_Q + 1, 0, 0]))];
        assert!(matches!(
            decode_delta(&encode_delta(h, &b, &far), &b),
            Err(WireError::OutOfRange(_))
        ));
        // Truncated and trailing.
        let ok = encode_delta(h, &b, &[(2, QDisp([5, 5, 5]))]);
        assert!(decode_delta(&ok[..ok.len() - 1], &b).is_err());
        let mut extra = ok.clone();
        extra.push(0xff);
        assert!(decode_delta(&extra, &b).is_err());
        assert!(decode_delta(&[], &b).is_err());
    }
}
