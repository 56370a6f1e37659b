//! The allocator's counters and their `Copy` snapshot, for the daemon's statistics.

use core::sync::atomic::{AtomicU64, Ordering};

use crate::classes::{CLASSES, POOL};
use crate::pool::ClassStats;

/// What the pool and the RT threads' calls into the inner allocator came to so far (process-wide).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtAllocStats {
    /// Each size class, smallest block first.
    pub classes: [ClassStats; CLASSES],
    /// Allocations (`alloc`, `alloc_zeroed`, `realloc` to a new block) on RT threads served by the pool.
    pub pool_allocs: u64,
    /// Pool blocks freed (on any thread).
    pub pool_frees: u64,
    /// Pool blocks freed by threads that are not RT threads (included in `pool_frees`).
    pub pool_frees_elsewhere: u64,
    /// Calls of the inner allocator's `alloc`/`alloc_zeroed`/`realloc` made on RT threads: the
    /// allocations that reached the system allocator from a real-time thread. Zero is the goal.
    pub inner_allocs: u64,
    /// Of `inner_allocs`: requests larger than the largest block or more aligned than a block.
    pub inner_too_big: u64,
    /// Of `inner_allocs`: requests that fit a block but found every class that fits empty.
    pub inner_pool_empty: u64,
    /// Of `inner_allocs`: reallocations of memory that came from the inner allocator.
    pub inner_reallocs: u64,
    /// The largest request (bytes; the new size of a reallocation) an RT thread made of the inner
    /// allocator: what a larger block class would have to hold.
    pub inner_largest: u64,
    /// Calls of the inner allocator's `dealloc` made on RT threads (memory allocated before the
    /// thread was marked, or past the pool, freed in the cycle).
    pub inner_frees: u64,
}

impl RtAllocStats {
    /// Blocks allocated now, all classes.
    #[must_use]
    pub fn in_use(&self) -> u64 {
        self.classes.iter().map(|c| u64::from(c.in_use)).sum()
    }

    /// The sum of the classes' high-water marks, blocks (an upper bound of the most blocks ever in use
    /// at once).
    #[must_use]
    pub fn high_water(&self) -> u64 {
        self.classes.iter().map(|c| u64::from(c.high_water)).sum()
    }

    /// The classes' high-water marks in bytes of blocks.
    #[must_use]
    pub fn high_water_bytes(&self) -> u64 {
        self.classes
            .iter()
            .map(|c| u64::from(c.high_water) * u64::from(c.block_bytes))
            .sum()
    }

    /// Calls into the inner allocator made on RT threads (`inner_allocs + inner_frees`).
    #[must_use]
    pub fn inner_calls(&self) -> u64 {
        self.inner_allocs + self.inner_frees
    }
}

pub(crate) struct Counters {
    pub(crate) pool_allocs: AtomicU64,
    pub(crate) pool_frees: AtomicU64,
    pub(crate) pool_frees_elsewhere: AtomicU64,
    pub(crate) inner_too_big: AtomicU64,
    pub(crate) inner_pool_empty: AtomicU64,
    pub(crate) inner_reallocs: AtomicU64,
    pub(crate) inner_frees: AtomicU64,
    pub(crate) inner_largest: AtomicU64,
}

pub(crate) static COUNTERS: Counters = Counters {
    pool_allocs: AtomicU64::new(0),
    pool_frees: AtomicU64::new(0),
    pool_frees_elsewhere: AtomicU64::new(0),
    inner_too_big: AtomicU64::new(0),
    inner_pool_empty: AtomicU64::new(0),
    inner_reallocs: AtomicU64::new(0),
    inner_frees: AtomicU64::new(0),
    inner_largest: AtomicU64::new(0),
};

pub(crate) fn bump(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

/// Counts a request of `size` bytes that an RT thread makes of the inner allocator, for `reason`.
pub(crate) fn to_inner(reason: &AtomicU64, size: usize) {
    bump(reason);
    COUNTERS.inner_largest.fetch_max(size as u64, Ordering::Relaxed);
}

/// A snapshot of the allocator's counters (see [`RtAllocStats`]). Lock-free and allocation-free: it may be
/// called on any thread, the RT thread included.
#[must_use]
pub fn stats() -> RtAllocStats {
    let c = &COUNTERS;
    let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
    let (too_big, empty, reallocs) = (
        get(&c.inner_too_big),
        get(&c.inner_pool_empty),
        get(&c.inner_reallocs),
    );
    RtAllocStats {
        classes: core::array::from_fn(|i| POOL.get(i).map(|k| k.stats()).unwrap_or_default()),
        pool_allocs: get(&c.pool_allocs),
        pool_frees: get(&c.pool_frees),
        pool_frees_elsewhere: get(&c.pool_frees_elsewhere),
        inner_allocs: too_big + empty + reallocs,
        inner_too_big: too_big,
        inner_pool_empty: empty,
        inner_reallocs: reallocs,
        inner_largest: get(&c.inner_largest),
        inner_frees: get(&c.inner_frees),
    }
}
