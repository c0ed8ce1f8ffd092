//! Admission: which connections the server lets in, and what each may hold.
//!
//! A connection is *pending* from the moment the endpoint accepts it until
//! its hello is accepted (it is then *active*) or it ends. Only active
//! sessions hold one of the `--max-clients` slots; pending ones are bounded
//! in total (`--max-handshakes`) and per remote address
//! (`--max-handshakes-per-addr`), and every pending connection has a hello
//! deadline from its accept (`--hello-deadline-ms`). A connection that
//! arrives when the server is full, or over a pending bound, is refused
//! before the handshake (`quinn::Incoming::refuse`), which costs one packet.
//!
//! Every entry here is removed when its connection ends, so the bookkeeping
//! stays as large as the connections that are open, however many came and
//! went ([`Admission::sizes`]).
//!
//! What it does not do: no bans, no retry tokens (address validation is
//! quinn's), no timers (the transport and the tick loop enforce the deadline).

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tracing::warn;

/// The bounds admission enforces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AdmissionLimits {
    /// Most active (authenticated) sessions.
    pub max_active: u32,
    /// Most connections in the handshake (accepted, no hello accepted yet).
    pub max_pending: u32,
    /// Most pending connections from one remote IP address.
    pub max_pending_per_addr: u32,
}

/// Why a new connection was refused before its handshake.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, thiserror::Error)]
pub enum Refusal {
    /// Every slot is held by an active session.
    #[error("server full")]
    Full,
    /// Too many connections are in the handshake.
    #[error("too many handshakes")]
    TooManyPending,
    /// Too many connections from this address are in the handshake.
    #[error("too many handshakes from one address")]
    TooManyFromAddr,
}

impl Refusal {
    /// Every refusal, in order (index of [`AdmissionSizes::refused`]).
    pub const ALL: [Self; 3] = [Self::Full, Self::TooManyPending, Self::TooManyFromAddr];

    /// A short name for metrics labels.
    pub fn label(self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::TooManyPending => "handshakes",
            Self::TooManyFromAddr => "handshakes_per_addr",
        }
    }

    fn index(self) -> usize {
        match self {
            Self::Full => 0,
            Self::TooManyPending => 1,
            Self::TooManyFromAddr => 2,
        }
    }
}

/// Why [`Admission::authenticate`] did not give a connection a slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SlotError {
    /// Every slot is held.
    #[error("server full")]
    Full,
    /// The connection is not (or no longer) known: it has ended.
    #[error("connection {0} is gone")]
    Gone(u32),
}

/// How large the bookkeeping is, and what it has counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AdmissionSizes {
    /// Connections known (pending and active).
    pub conns: usize,
    /// Remote addresses with a pending connection.
    pub addrs: usize,
    /// Pending connections.
    pub pending: u32,
    /// Active sessions.
    pub active: u32,
    /// Connections refused so far, by [`Refusal::ALL`] index.
    pub refused: [u64; 3],
}

#[derive(Debug)]
struct Conn {
    addr: IpAddr,
    active: bool,
}

#[derive(Debug)]
struct Inner {
    conns: HashMap<u32, Conn>,
    pending_by_addr: HashMap<IpAddr, u32>,
    pending: u32,
    active: u32,
    refused: [u64; 3],
    /// Refusals since the last log line, and when that line was.
    unlogged: [u64; 3],
    last_log: Option<Instant>,
}

/// The admission state shared by the accept loop, the connection tasks and
/// the tick loop.
#[derive(Debug)]
pub struct Admission {
    limits: AdmissionLimits,
    inner: Mutex<Inner>,
}

/// Refusals are summed into one log line at most this often.
const REFUSAL_LOG_EVERY: Duration = Duration::from_secs(10);

impl Admission {
    /// Empty admission state with these bounds.
    pub fn new(limits: AdmissionLimits) -> Self {
        Self {
            limits,
            inner: Mutex::new(Inner {
                conns: HashMap::new(),
                pending_by_addr: HashMap::new(),
                pending: 0,
                active: 0,
                refused: [0; 3],
                unlogged: [0; 3],
                last_log: None,
            }),
        }
    }

    /// The bounds.
    pub fn limits(&self) -> AdmissionLimits {
        self.limits
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // Nothing panics while holding the lock; a poisoned lock still holds
        // consistent counts.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Lets connection `id` from `addr` in as pending, or says why not (and
    /// counts the refusal; one log line sums refusals every 10 s).
    pub fn admit(&self, id: u32, addr: IpAddr, now: Instant) -> Result<(), Refusal> {
        let mut g = self.lock();
        let from_addr = g.pending_by_addr.get(&addr).copied().unwrap_or(0);
        let refusal = if g.active >= self.limits.max_active {
            Some(Refusal::Full)
        } else if g.pending >= self.limits.max_pending {
            Some(Refusal::TooManyPending)
        } else if from_addr >= self.limits.max_pending_per_addr {
            Some(Refusal::TooManyFromAddr)
        } else {
            None
        };
        if let Some(r) = refusal {
            g.refused[r.index()] += 1;
            g.unlogged[r.index()] += 1;
            if g.last_log.is_none_or(|t| now >= t + REFUSAL_LOG_EVERY) {
                let [full, pending, per_addr] = std::mem::take(&mut g.unlogged);
                g.last_log = Some(now);
                warn!(
                    full,
                    handshakes = pending,
                    handshakes_per_addr = per_addr,
                    "refused connections before the handshake (counts since the last such line)"
                );
            }
            return Err(r);
        }
        g.pending += 1;
        *g.pending_by_addr.entry(addr).or_insert(0) += 1;
        g.conns.insert(
            id,
            Conn {
                addr,
                active: false,
            },
        );
        Ok(())
    }

    /// Gives pending connection `id` a slot (its hello was accepted).
    pub fn authenticate(&self, id: u32) -> Result<(), SlotError> {
        let mut g = self.lock();
        let full = g.active >= self.limits.max_active;
        let Some(c) = g.conns.get_mut(&id) else {
            return Err(SlotError::Gone(id));
        };
        if c.active {
            return Ok(());
        }
        if full {
            return Err(SlotError::Full);
        }
        c.active = true;
        let addr = c.addr;
        g.active += 1;
        g.pending = g.pending.saturating_sub(1);
        unpend(&mut g.pending_by_addr, addr);
        Ok(())
    }

    /// Forgets connection `id` (it ended); frees its slot or pending place.
    pub fn release(&self, id: u32) {
        let mut g = self.lock();
        let Some(c) = g.conns.remove(&id) else {
            return;
        };
        if c.active {
            g.active = g.active.saturating_sub(1);
        } else {
            g.pending = g.pending.saturating_sub(1);
            unpend(&mut g.pending_by_addr, c.addr);
        }
    }

    /// The size of the bookkeeping and the refusal counts.
    pub fn sizes(&self) -> AdmissionSizes {
        let g = self.lock();
        AdmissionSizes {
            conns: g.conns.len(),
            addrs: g.pending_by_addr.len(),
            pending: g.pending,
            active: g.active,
            refused: g.refused,
        }
    }
}

fn unpend(by_addr: &mut HashMap<IpAddr, u32>, addr: IpAddr) {
    if let Some(n) = by_addr.get_mut(&addr) {
        *n = n.saturating_sub(1);
        if *n == 0 {
            by_addr.remove(&addr);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn ip(last: u8) -> IpAddr {
        IpAddr::from([10, 0, 0, last])
    }

    #[test]
    fn admission_bounds_pending_per_addr_and_in_total() {
        let a = Admission::new(AdmissionLimits {
            max_active: 2,
            max_pending: 3,
            max_pending_per_addr: 2,
        });
        let t = Instant::now();
        assert_eq!(a.admit(1, ip(1), t), Ok(()));
        assert_eq!(a.admit(2, ip(1), t), Ok(()));
        assert_eq!(a.admit(3, ip(1), t), Err(Refusal::TooManyFromAddr));
        assert_eq!(a.admit(4, ip(2), t), Ok(()));
        assert_eq!(a.admit(5, ip(3), t), Err(Refusal::TooManyPending));
        // An authenticated connection frees its pending place.
        assert_eq!(a.authenticate(1), Ok(()));
        assert_eq!(a.admit(6, ip(1), t), Ok(()));
        assert_eq!(a.authenticate(2), Ok(()));
        // Two active: full, whatever is pending.
        assert_eq!(a.authenticate(4), Err(SlotError::Full));
        assert_eq!(a.admit(7, ip(9), t), Err(Refusal::Full));
        let s = a.sizes();
        assert_eq!((s.conns, s.active, s.pending), (4, 2, 2));
        assert_eq!(s.refused, [1, 1, 1]);
        a.release(1);
        assert_eq!(a.authenticate(4), Ok(()));
        assert_eq!(a.authenticate(99), Err(SlotError::Gone(99)));
    }

    #[test]
    fn admission_forgets_everything_that_ended() {
        let a = Admission::new(AdmissionLimits {
            max_active: 4,
            max_pending: 8,
            max_pending_per_addr: 8,
        });
        let t = Instant::now();
        for id in 0..10_000u32 {
            a.admit(id, ip((id % 200) as u8), t).unwrap();
            if id % 3 == 0 {
                let _ = a.authenticate(id);
            }
            a.release(id);
            // Releasing twice changes nothing.
            a.release(id);
        }
        let s = a.sizes();
        assert_eq!((s.conns, s.addrs, s.pending, s.active), (0, 0, 0, 0));
    }
}
