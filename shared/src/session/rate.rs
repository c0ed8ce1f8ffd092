//! A token bucket: how many datagrams a client may send, by time rather than
//! per tick, so a burst the transport delivers at once after a stall (of
//! either side) is not mistaken for a flood.

/// `rate_hz` tokens a second, at most `burst` held; starts full.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct TokenBucket {
    /// Tokens held, in thousandths.
    milli: u64,
    rate_hz: u32,
    burst: u32,
    at_ms: Option<u64>,
}

impl TokenBucket {
    pub(crate) fn new(rate_hz: u32, burst: u32) -> Self {
        Self {
            milli: u64::from(burst) * 1000,
            rate_hz,
            burst,
            at_ms: None,
        }
    }

    /// Takes one token at `now_ms` (time never runs backwards here: an
    /// earlier `now_ms` counts as the latest seen); false: none left.
    pub(crate) fn take(&mut self, now_ms: u64) -> bool {
        let last = self.at_ms.unwrap_or(now_ms);
        let elapsed = now_ms.saturating_sub(last);
        self.at_ms = Some(last.max(now_ms));
        let cap = u64::from(self.burst) * 1000;
        self.milli = self
            .milli
            .saturating_add(elapsed.saturating_mul(u64::from(self.rate_hz)))
            .min(cap);
        if self.milli >= 1000 {
            self.milli -= 1000;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_burst_then_the_rate() {
        let mut b = TokenBucket::new(100, 50);
        assert_eq!((0..80).filter(|_| b.take(0)).count(), 50);
        // 100 ms later: 10 more.
        assert_eq!((0..80).filter(|_| b.take(100)).count(), 10);
        // A long pause refills only up to the burst.
        assert_eq!((0..80).filter(|_| b.take(60_000)).count(), 50);
        // Time going backwards adds nothing.
        assert!(!b.take(10));
    }
}
