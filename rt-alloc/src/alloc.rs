//! [`RtAlloc`]: the global allocator that routes RT threads' small requests to the pool.
//!
//! - `alloc`/`alloc_zeroed` on an RT thread ([`crate::enter_rt`]): a block of the smallest class that
//!   fits (`size ≤ block`, `align ≤ BLOCK_ALIGN`), or the next larger class if that one is empty; else
//!   the inner allocator, counted. On any other thread: the inner allocator, not counted.
//! - `dealloc` on any thread: a pointer inside the pool goes back to its class (lock-free, O(1)),
//!   anything else to the inner allocator (counted when on an RT thread).
//! - `realloc` of a pool block: in place while the new size fits the block, else a new allocation
//!   (by the rules above), a copy and the block's free. Of inner memory: the inner allocator's
//!   `realloc`, counted on an RT thread.
//!
//! Zero-sized requests (which `std` never makes) are served like one byte.

use core::alloc::{GlobalAlloc, Layout};

use crate::classes::POOL;
use crate::pool::{BLOCK_ALIGN, Class};
use crate::stats::{COUNTERS, bump, to_inner};
use crate::thread::is_rt_thread;

/// A global allocator that serves RT threads' small allocations from a static pool and forwards
/// everything else to `A` (see the crate doc).
///
/// ```ignore
/// #[global_allocator]
/// static GLOBAL: rtd_rt_alloc::RtAlloc<std::alloc::System> = rtd_rt_alloc::RtAlloc::new(std::alloc::System);
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct RtAlloc<A> {
    inner: A,
}

impl<A> RtAlloc<A> {
    /// Wraps `inner`, which serves every request the pool does not.
    pub const fn new(inner: A) -> Self {
        Self { inner }
    }

    /// The inner allocator.
    pub const fn inner(&self) -> &A {
        &self.inner
    }
}

/// True if `ptr` points into the pool's storage (a block the pool handed out, or inside one).
#[must_use]
pub fn in_pool(ptr: *const u8) -> bool {
    owner(ptr.cast_mut()).is_some()
}

/// The class a pointer belongs to, if it is a pool block.
fn owner(ptr: *mut u8) -> Option<&'static Class> {
    POOL.iter().find(|c| c.contains(ptr))
}

/// A block for `layout` from the smallest class that fits and has one; counts the miss otherwise.
fn from_pool(layout: Layout) -> Option<*mut u8> {
    if layout.align() > BLOCK_ALIGN {
        to_inner(&COUNTERS.inner_too_big, layout.size());
        return None;
    }
    let mut fits = false;
    for class in POOL.iter().filter(|c| layout.size() <= c.block()) {
        fits = true;
        if let Some(p) = class.pop() {
            bump(&COUNTERS.pool_allocs);
            return Some(p);
        }
    }
    let reason = if fits {
        &COUNTERS.inner_pool_empty
    } else {
        &COUNTERS.inner_too_big
    };
    to_inner(reason, layout.size());
    None
}

impl<A: GlobalAlloc> RtAlloc<A> {
    /// Frees `ptr`, a pool block or memory from the inner allocator.
    ///
    /// # Safety
    /// As `GlobalAlloc::dealloc`.
    unsafe fn free(&self, ptr: *mut u8, layout: Layout, rt: bool) {
        if let Some(class) = owner(ptr) {
            // SAFETY: `ptr` lies in `class` and was handed out by `alloc`/`realloc` (the caller's
            // contract), which only return block starts; it is freed once.
            unsafe { class.push(ptr) };
            bump(&COUNTERS.pool_frees);
            if !rt {
                bump(&COUNTERS.pool_frees_elsewhere);
            }
        } else {
            if rt {
                bump(&COUNTERS.inner_frees);
            }
            // SAFETY: `ptr` is not in the pool, so it came from the inner allocator with `layout`.
            unsafe { self.inner.dealloc(ptr, layout) }
        }
    }
}

// SAFETY: pool blocks are `BLOCK_ALIGN`-aligned, at least as large as the requests they serve, owned
// by one caller from `alloc` to `dealloc` (the free list hands each block out once), and recognised
// on free by their address; every other request is forwarded to `A` unchanged with the caller's
// contract, and only memory that came from `A` is returned to it.
unsafe impl<A: GlobalAlloc> GlobalAlloc for RtAlloc<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if is_rt_thread()
            && let Some(p) = from_pool(layout)
        {
            return p;
        }
        // SAFETY: the caller's contract, forwarded.
        unsafe { self.inner.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if is_rt_thread()
            && let Some(p) = from_pool(layout)
        {
            // SAFETY: `p` is a block of at least `layout.size()` bytes that the caller now owns.
            unsafe { p.write_bytes(0, layout.size()) };
            return p;
        }
        // SAFETY: the caller's contract, forwarded.
        unsafe { self.inner.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, forwarded.
        unsafe { self.free(ptr, layout, is_rt_thread()) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let rt = is_rt_thread();
        let Some(class) = owner(ptr) else {
            if rt {
                to_inner(&COUNTERS.inner_reallocs, new_size);
            }
            // SAFETY: `ptr` is not in the pool, so it came from the inner allocator with `layout`;
            // the rest of the caller's contract is forwarded.
            return unsafe { self.inner.realloc(ptr, layout, new_size) };
        };
        if new_size <= class.block() {
            return ptr; // the block already holds it; alignment does not change in a realloc
        }
        // SAFETY: the caller guarantees `new_size`, rounded up to `layout.align()`, does not overflow.
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        // SAFETY: `new_layout` has a non-zero size (it is larger than a block).
        let new = unsafe { self.alloc(new_layout) };
        if !new.is_null() {
            // SAFETY: both are valid for `layout.size()` bytes (the old block holds the old
            // contents, the new allocation is larger) and distinct allocations.
            unsafe { core::ptr::copy_nonoverlapping(ptr, new, layout.size()) };
            // SAFETY: `ptr` is a live pool block allocated with `layout`, not used after this.
            unsafe { self.free(ptr, layout, rt) };
        }
        new
    }
}
