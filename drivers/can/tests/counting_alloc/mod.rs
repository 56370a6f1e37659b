//! The counting global allocator shared by this crate's allocation tests (`no_alloc.rs`,
//! `udp_no_alloc.rs`). Only the allocations of a thread that set [`COUNTING`] are counted: libtest's
//! own thread allocates at unpredictable moments.
//!
//! Each test binary installs it with `#[global_allocator] static GLOBAL: Counting = Counting;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// Counts allocations and reallocations of counting threads, and forwards everything to `System`.
pub struct Counting;

/// Allocations (and reallocations) counted so far.
pub static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Whether allocations of this thread are counted (const-initialised, no destructor: reading it
    /// never allocates).
    pub static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// A test-only allocator: it counts and forwards every call to the system allocator unchanged.
#[allow(unsafe_code)]
// SAFETY: every method forwards to `System` with the caller's arguments, so `System`'s guarantees hold.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
