//! Bounds on what one connection may cost the server, and the token bucket
//! that enforces rates.

use std::time::{Duration, Instant};

/// Per-connection limits (sizes in bytes, rates per second).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest datagram a client may send.
    pub max_datagram: usize,
    /// Largest chunk read from the stream at once.
    pub max_chunk: usize,
    /// Sustained stream bytes per second from one client.
    pub stream_bytes_per_s: f64,
    /// Stream bytes a client may send in a burst.
    pub stream_burst: f64,
    /// Sustained datagrams per second from one client.
    pub datagrams_per_s: f64,
    /// Datagrams a client may send in a burst.
    pub datagram_burst: f64,
    /// Bytes queued for a client's stream before it counts as too slow.
    pub max_stream_backlog: usize,
    /// Time from the accept by which the handshake, the stream and an
    /// accepted hello must all be done (`--hello-deadline-ms`).
    pub hello_deadline: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_datagram: 1400,
            max_chunk: 16 * 1024,
            stream_bytes_per_s: 64.0 * 1024.0,
            stream_burst: 64.0 * 1024.0,
            datagrams_per_s: 600.0,
            datagram_burst: 300.0,
            max_stream_backlog: 16 * 1024 * 1024,
            hello_deadline: Duration::from_secs(5),
        }
    }
}

/// A token bucket: `rate` tokens per second up to `burst`.
#[derive(Clone, Debug)]
pub struct Bucket {
    tokens: f64,
    rate: f64,
    burst: f64,
    last: Instant,
}

impl Bucket {
    /// A full bucket at `now`.
    pub fn new(rate: f64, burst: f64, now: Instant) -> Self {
        Self {
            tokens: burst,
            rate,
            burst,
            last: now,
        }
    }

    /// Takes `n` tokens at `now`; false (and nothing taken) when there are too few.
    pub fn take(&mut self, n: f64, now: Instant) -> bool {
        let dt = now.saturating_duration_since(self.last).as_secs_f64();
        self.last = now;
        self.tokens = (self.tokens + dt * self.rate).min(self.burst);
        if self.tokens >= n {
            self.tokens -= n;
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
    fn bucket_limits_bursts_and_refills() {
        let t0 = Instant::now();
        let mut b = Bucket::new(10.0, 5.0, t0);
        assert!((0..5).all(|_| b.take(1.0, t0)));
        assert!(!b.take(1.0, t0));
        assert!(b.take(1.0, t0 + Duration::from_millis(100)));
        assert!(!b.take(1.0, t0 + Duration::from_millis(100)));
        // Never more than the burst, however long it rested.
        let later = t0 + Duration::from_secs(100);
        assert!(b.take(5.0, later));
        assert!(!b.take(1.0, later));
    }
}
