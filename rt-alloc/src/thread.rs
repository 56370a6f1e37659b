//! Which threads are real-time threads: a per-thread mark, set by [`enter_rt`] for as long as its guard
//! lives.
//!
//! The mark is a const-initialised thread-local without a destructor, so reading it from inside the
//! allocator never allocates; a thread whose thread-locals are being torn down reads as unmarked.

use core::cell::Cell;
use core::marker::PhantomData;

thread_local! {
    static DEPTH: Cell<u32> = const { Cell::new(0) };
}

/// True while the calling thread holds at least one [`RtThread`] guard.
#[must_use]
pub fn is_rt_thread() -> bool {
    DEPTH.try_with(Cell::get).is_ok_and(|d| d > 0)
}

/// Marks the calling thread as a real-time thread until the returned guard is dropped: its small
/// allocations come from the pool, and whatever it asks of the inner allocator is counted (see the
/// crate doc). Guards nest; the thread is unmarked when the last one drops. Call it in the RT thread's
/// setup, after the setup's own allocations and before the cycle.
#[must_use = "the thread is an RT thread only while the guard lives"]
pub fn enter_rt() -> RtThread {
    DEPTH.with(|d| d.set(d.get().saturating_add(1)));
    RtThread {
        _not_send: PhantomData,
    }
}

/// The mark of [`enter_rt`]; dropping it unmarks the thread (it is not `Send`: it belongs to the
/// thread that made it).
#[derive(Debug)]
pub struct RtThread {
    _not_send: PhantomData<*const ()>,
}

impl Drop for RtThread {
    fn drop(&mut self) {
        let _ = DEPTH.try_with(|d| d.set(d.get().saturating_sub(1)));
    }
}
