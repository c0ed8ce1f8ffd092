//! A simulated network link in virtual time, for tests, the lab and load
//! experiments of the sans-IO sessions: one direction of a connection with a
//! reliable ordered stream and seeded datagram loss, delay, reordering and
//! duplication. No clock, no OS randomness: time is milliseconds passed in,
//! randomness a seed.

use super::{Channel, Transmit};
use crate::rng::SplitMix64;

/// How a link mistreats datagrams (the stream is always reliable and ordered).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impairment {
    /// Probability that a datagram is lost.
    pub loss: f64,
    /// Probability that a datagram is held back by `reorder_ms`.
    pub reorder: f64,
    /// Probability that a datagram arrives twice.
    pub duplicate: f64,
    /// One-way delay, ms (plus up to 10 ms of jitter).
    pub delay_ms: u64,
    /// Extra delay of a reordered datagram, ms.
    pub reorder_ms: u64,
    /// Seed of the link's generator.
    pub seed: u64,
}

impl Impairment {
    /// A clean link with 20 ms of delay.
    pub const NONE: Self = Self {
        loss: 0.0,
        reorder: 0.0,
        duplicate: 0.0,
        delay_ms: 20,
        reorder_ms: 40,
        seed: 1,
    };
}

/// One direction of a simulated connection.
#[derive(Clone, Debug)]
pub struct SimPipe {
    rng: SplitMix64,
    impair: Impairment,
    queue: Vec<(u64, u64, Transmit)>,
    sent: u64,
    stream_at: u64,
    /// Bytes offered, by channel: stream, datagram.
    pub bytes_offered: (u64, u64),
    /// Datagrams dropped.
    pub dropped: u64,
}

impl SimPipe {
    /// A pipe with these impairments; `salt` decorrelates pipes that share a seed.
    pub fn new(impair: Impairment, salt: u64) -> Self {
        Self {
            rng: SplitMix64::new(impair.seed ^ salt.wrapping_mul(0x9E37_79B9)),
            impair,
            queue: Vec::new(),
            sent: 0,
            stream_at: 0,
            bytes_offered: (0, 0),
            dropped: 0,
        }
    }

    /// Sends at virtual time `now_ms`.
    pub fn send(&mut self, now_ms: u64, t: Transmit) {
        self.sent += 1;
        let at = now_ms + self.impair.delay_ms + self.rng.next_u64() % 10;
        match t.channel {
            Channel::Stream => {
                self.bytes_offered.0 += t.bytes.len() as u64;
                // Reliable and ordered: never lost, never overtakes.
                self.stream_at = self.stream_at.max(at);
                self.queue.push((self.stream_at, self.sent, t));
            }
            Channel::Datagram => {
                self.bytes_offered.1 += t.bytes.len() as u64;
                if self.rng.chance(self.impair.loss) {
                    self.dropped += 1;
                    return;
                }
                let extra = if self.rng.chance(self.impair.reorder) {
                    self.impair.reorder_ms
                } else {
                    0
                };
                if self.rng.chance(self.impair.duplicate) {
                    self.queue.push((at + 15, self.sent, t.clone()));
                }
                self.queue.push((at + extra, self.sent, t));
            }
        }
    }

    /// Everything due by `now_ms`, in delivery order.
    pub fn deliver(&mut self, now_ms: u64) -> Vec<Transmit> {
        self.queue.sort_by_key(|(at, seq, _)| (*at, *seq));
        let n = self
            .queue
            .iter()
            .take_while(|(at, _, _)| *at <= now_ms)
            .count();
        self.queue.drain(..n).map(|(_, _, t)| t).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dgram(i: u8) -> Transmit {
        Transmit {
            channel: Channel::Datagram,
            bytes: vec![i],
        }
    }

    #[test]
    fn loss_and_duplication_follow_the_seed() {
        let impair = Impairment {
            loss: 0.1,
            duplicate: 0.05,
            reorder: 0.05,
            ..Impairment::NONE
        };
        let run = || {
            let mut p = SimPipe::new(impair, 3);
            for i in 0..2000u32 {
                p.send(u64::from(i), dgram(i as u8));
            }
            let got = p.deliver(u64::MAX);
            (got.len(), p.dropped)
        };
        let (got, dropped) = run();
        assert_eq!(run(), (got, dropped));
        assert!((150..250).contains(&dropped), "{dropped} dropped of 2000");
        assert!(got > 2000 - dropped as usize, "duplicates must arrive");
    }

    #[test]
    fn the_stream_stays_ordered() {
        let mut p = SimPipe::new(Impairment::NONE, 0);
        for i in 0..50u8 {
            p.send(
                u64::from(i),
                Transmit {
                    channel: Channel::Stream,
                    bytes: vec![i],
                },
            );
        }
        let got: Vec<u8> = p
            .deliver(u64::MAX)
            .into_iter()
            .map(|t| t.bytes[0])
            .collect();
        assert_eq!(got, (0..50).collect::<Vec<u8>>());
    }
}
