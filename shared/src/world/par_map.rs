//! An order-preserving parallel map over a slice on scoped threads: the
//! result is the serial map's whatever the thread count, for a pure `f`.

/// `items.iter().map(f).collect()`, with the items split into up to
/// `threads` contiguous runs, the first on the calling thread and the
/// others on scoped threads. One thread, or fewer than two items, spawns
/// nothing.
pub(super) fn par_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let threads = threads.clamp(1, items.len().max(1));
    if threads == 1 {
        return items.iter().map(f).collect();
    }
    let run = items.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let mut runs = items.chunks(run);
        let first = runs.next().unwrap_or_default();
        let handles: Vec<_> = runs
            .map(|chunk| scope.spawn(move || chunk.iter().map(f).collect::<Vec<R>>()))
            .collect();
        let mut out: Vec<R> = first.iter().map(f).collect();
        for h in handles {
            match h.join() {
                Ok(v) => out.extend(v),
                Err(p) => std::panic::resume_unwind(p),
            }
        }
        out
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_order_at_any_thread_count() {
        let items: Vec<u32> = (0..37).collect();
        let serial: Vec<u64> = items.iter().map(|&x| u64::from(x) * 3 + 1).collect();
        for threads in [1, 2, 3, 4, 64] {
            assert_eq!(par_map(&items, threads, |&x| u64::from(x) * 3 + 1), serial);
        }
        assert!(par_map(&[] as &[u32], 4, |&x| x).is_empty());
    }
}
