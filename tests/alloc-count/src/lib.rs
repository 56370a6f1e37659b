//! A counting global allocator for the workspace's allocation tests, defined once.
//!
//! rtd promises that nothing in its real-time cycle allocates (the engine, the RT loop, the codecs and
//! buses, the simulated boards). The tests prove it by installing [`CountingAllocator`] as the test
//! binary's global allocator and counting what a piece of code allocates on **its own thread**:
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;
//!
//! let ((), counted) = rtd_alloc_count::count(|| engine.cycle(now, &mut buses));
//! assert_eq!(counted.allocations, 0);
//! ```
//!
//! [`largest`] gives the largest single request instead: the corpus replay of the fuzz targets bounds it, as
//! libFuzzer's `-malloc_limit_mb` does in a campaign.
//!
//! Counts are per thread (const-initialised thread-locals without destructors, so counting never
//! allocates itself): libtest's harness and the other tests of the binary allocate concurrently on
//! their own threads and do not disturb the measurement. Frees are not counted; a reallocation counts as
//! an allocation of its new size.
//!
//! What it does not do: count other threads' allocations (measure inside the thread that runs the code),
//! or see allocations made by C libraries through their own allocators.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// A global allocator that forwards to [`System`] and counts each thread's allocations.
#[derive(Clone, Copy, Debug, Default)]
pub struct CountingAllocator;

/// What a thread allocated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Allocations {
    /// Calls of `alloc`, `alloc_zeroed` and `realloc`.
    pub allocations: u64,
    /// Bytes requested by those calls (the new size for `realloc`).
    pub bytes: u64,
}

impl core::ops::Sub for Allocations {
    type Output = Allocations;
    fn sub(self, earlier: Allocations) -> Allocations {
        Allocations {
            allocations: self.allocations.wrapping_sub(earlier.allocations),
            bytes: self.bytes.wrapping_sub(earlier.bytes),
        }
    }
}

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

fn note(size: usize) {
    // `try_with`: a thread's last allocations may come while its thread-locals are being torn down.
    let _ = ALLOCATIONS.try_with(|a| a.set(a.get().wrapping_add(1)));
    let _ = BYTES.try_with(|b| b.set(b.get().wrapping_add(size as u64)));
    let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
}

/// Everything the calling thread allocated so far (while [`CountingAllocator`] was the global allocator).
#[must_use]
pub fn this_thread() -> Allocations {
    Allocations {
        allocations: ALLOCATIONS.with(Cell::get),
        bytes: BYTES.with(Cell::get),
    }
}

/// Runs `f` and returns its result with what it allocated on the calling thread.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, Allocations) {
    let before = this_thread();
    let result = f();
    (result, this_thread() - before)
}

/// Runs `f` and returns its result with the largest single allocation (bytes; the new size for `realloc`) it
/// asked for on the calling thread. Nested calls each see their own largest.
pub fn largest<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let outer = LARGEST.with(|l| l.replace(0));
    let result = f();
    let inner = LARGEST.with(|l| l.replace(outer.max(l.get())));
    (result, inner)
}

/// True if [`CountingAllocator`] is the global allocator of this binary: a test that asserts "zero
/// allocations" checks this first, so that a binary without it cannot pass vacuously.
#[must_use]
pub fn is_installed() -> bool {
    let (v, counted) = count(|| std::hint::black_box(Vec::<u8>::with_capacity(16)));
    drop(v);
    counted.allocations > 0
}

// A test-only allocator: it counts on the calling thread and forwards every call to `System` unchanged.
#[allow(unsafe_code)]
// SAFETY: every method forwards to `System` with the caller's arguments, so `System`'s guarantees hold; the
// counting touches only const-initialised thread-locals without destructors, which never allocate.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with this layout (every allocation above forwards to it).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static GLOBAL: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_this_threads_allocations_only() {
        assert!(is_installed());
        let ((), none) = count(|| {
            let a = [1u8; 64];
            std::hint::black_box(a);
        });
        assert_eq!(none, Allocations::default());
        let (v, some) = count(|| vec![0u8; 100]);
        assert_eq!(some.allocations, 1);
        assert_eq!(some.bytes, 100);
        drop(v);
        // Another thread's allocations are its own.
        let ((), here) = count(|| {
            std::thread::spawn(|| std::hint::black_box(vec![0u8; 1 << 20]))
                .join()
                .map(drop)
                .unwrap_or(());
        });
        assert!(here.bytes < 1 << 20, "{here:?}");
    }

    #[test]
    fn largest_is_the_biggest_single_request_of_this_thread() {
        let ((), big) = largest(|| {
            let small = std::hint::black_box(vec![0u8; 10]);
            let ((), inner) = largest(|| drop(std::hint::black_box(vec![0u8; 3000])));
            assert_eq!(inner, 3000);
            drop(std::hint::black_box(vec![0u8; 2000]));
            drop(small);
        });
        assert_eq!(
            big, 3000,
            "the nested call's request counts for the outer one too"
        );
        let ((), none) = largest(|| std::hint::black_box(()));
        assert_eq!(none, 0);
    }
}
