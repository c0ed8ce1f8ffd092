//! Rate limits for log lines that hostile traffic can cause.
//!
//! Every line a connection can trigger is logged at most once per reason for
//! that connection ([`LoggedReasons`]), and at most [`RateLog::per_window`]
//! times per kind across all connections in a window; the rest are counted
//! and the count rides on the next line of that kind (`suppressed = N`).
//!
//! What it does not do: no sampling, no log sinks; it only decides.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use crumple_shared::wire::DisconnectReason;

/// Which reasons a connection has already been logged for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoggedReasons(u64);

impl LoggedReasons {
    /// True the first time `reason` is seen for this connection.
    pub fn first(&mut self, reason: DisconnectReason) -> bool {
        let bit = 1u64 << (reason.code() % 64);
        let first = self.0 & bit == 0;
        self.0 |= bit;
        first
    }
}

#[derive(Clone, Copy, Debug)]
struct Window {
    start: Instant,
    lines: u32,
    suppressed: u64,
}

/// Per-kind line budget.
#[derive(Clone, Debug)]
pub struct RateLog {
    window: Duration,
    per_window: u32,
    kinds: BTreeMap<&'static str, Window>,
    suppressed_total: u64,
}

impl RateLog {
    /// At most `per_window` lines of each kind per `window`.
    pub fn new(window: Duration, per_window: u32) -> Self {
        Self {
            window,
            per_window,
            kinds: BTreeMap::new(),
            suppressed_total: 0,
        }
    }

    /// Lines per window and kind.
    pub fn per_window(&self) -> u32 {
        self.per_window
    }

    /// Whether a line of `kind` may be logged at `now`: `Some(n)` with the
    /// lines of this kind suppressed since the last one logged, or `None`
    /// (counted).
    pub fn allow(&mut self, kind: &'static str, now: Instant) -> Option<u64> {
        let w = self.kinds.entry(kind).or_insert(Window {
            start: now,
            lines: 0,
            suppressed: 0,
        });
        if now >= w.start + self.window {
            w.start = now;
            w.lines = 0;
        }
        if w.lines < self.per_window {
            w.lines += 1;
            Some(std::mem::take(&mut w.suppressed))
        } else {
            w.suppressed += 1;
            self.suppressed_total += 1;
            None
        }
    }

    /// Lines suppressed so far, all kinds.
    pub fn suppressed_total(&self) -> u64 {
        self.suppressed_total
    }

    /// Kinds tracked (bounded by the call sites, not by traffic).
    pub fn kinds(&self) -> usize {
        self.kinds.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratelog_budget_per_kind_and_window() {
        let t = Instant::now();
        let mut r = RateLog::new(Duration::from_secs(10), 2);
        assert_eq!(r.allow("a", t), Some(0));
        assert_eq!(r.allow("a", t), Some(0));
        assert_eq!(r.allow("a", t), None);
        assert_eq!(r.allow("a", t), None);
        assert_eq!(r.allow("b", t), Some(0));
        // A new window: the count of what was dropped rides on the next line.
        assert_eq!(r.allow("a", t + Duration::from_secs(10)), Some(2));
        assert_eq!(r.suppressed_total(), 2);
        assert_eq!(r.kinds(), 2);
    }

    #[test]
    fn ratelog_once_per_reason_per_connection() {
        let mut l = LoggedReasons::default();
        assert!(l.first(DisconnectReason::Malformed));
        assert!(!l.first(DisconnectReason::Malformed));
        assert!(l.first(DisconnectReason::Flooding));
        for r in DisconnectReason::ALL {
            l.first(r);
        }
        assert!(DisconnectReason::ALL.iter().all(|r| !l.first(*r)));
    }
}
