//! One size class of the pool: `N` blocks of `S` bytes in static memory and a lock-free free list.
//!
//! Blocks are handed out first from the free list, then, while some were never used, by bumping
//! [`Class::fresh`], so nothing has to be initialised at startup and the storage stays in `.bss`
//! (zero pages until first touched; `mlockall` locks them). The free list is a Treiber stack of
//! block indices whose links live beside the storage (`next`), not inside the blocks, so no thread
//! ever reads memory another thread is using. Its head packs a 32-bit tag with the index, and every
//! successful push or pop bumps the tag: a pop that read a head which was popped and pushed back
//! meanwhile fails its compare-exchange instead of installing a stale link (no ABA), so any number of
//! threads may push (free) and pop (allocate). A push or pop retries only when another thread changed
//! the head between its load and its compare-exchange; uncontended, each is one load and one CAS.
//!
//! What it does not do: decide which thread may use it, or count calls into other allocators (see
//! `alloc`); split or merge blocks (each class has one block size).

use core::cell::UnsafeCell;
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// Every block's alignment (a cache line: blocks never share one).
pub const BLOCK_ALIGN: usize = 64;

/// The storage of a class: `B` bytes, cache-line aligned, never initialised.
#[repr(C, align(64))]
pub(crate) struct Storage<const B: usize>(UnsafeCell<MaybeUninit<[u8; B]>>);

// SAFETY: the storage is only reached through `Class`, which hands each block to one owner at a time
// (a block is either on the free list, never used, or owned by the caller that popped it).
unsafe impl<const B: usize> Sync for Storage<B> {}

impl<const B: usize> Storage<B> {
    pub(crate) const fn new() -> Self {
        Self(UnsafeCell::new(MaybeUninit::uninit()))
    }
    pub(crate) const fn base(&'static self) -> *mut u8 {
        self.0.get().cast::<u8>()
    }
}

/// Index value meaning "no block" in `head` and `next` (indices are stored plus one).
const NIL: u32 = 0;

/// One size class (see the module doc).
pub(crate) struct Class {
    base: *mut u8,
    block: usize,
    blocks: u32,
    next: &'static [AtomicU32],
    /// `tag << 32 | (index + 1)` of the top of the free list, `NIL` index when empty.
    head: AtomicU64,
    /// Blocks `0..fresh` have been handed out at least once.
    fresh: AtomicU32,
    in_use: AtomicU32,
    high_water: AtomicU32,
    allocs: AtomicU64,
    empty: AtomicU64,
}

// SAFETY: `base` points to static storage that `Class` hands out block by block (see `Storage`); every
// other field is atomic or immutable.
unsafe impl Sync for Class {}

/// What a class has done so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClassStats {
    /// Size of each block, bytes.
    pub block_bytes: u32,
    /// Blocks in the class.
    pub blocks: u32,
    /// Blocks allocated now.
    pub in_use: u32,
    /// Most blocks ever allocated at once.
    pub high_water: u32,
    /// Blocks handed out so far.
    pub allocs: u64,
    /// Requests of this size that found the class empty (served by a larger class or the inner
    /// allocator).
    pub empty: u64,
}

impl Class {
    /// A class of `blocks` blocks of `block` bytes at `base`, with `next.len() == blocks` links.
    pub(crate) const fn new(base: *mut u8, block: usize, next: &'static [AtomicU32]) -> Self {
        assert!(block.is_multiple_of(BLOCK_ALIGN) || BLOCK_ALIGN.is_multiple_of(block));
        assert!(next.len() < u32::MAX as usize);
        Self {
            base,
            block,
            blocks: next.len() as u32,
            next,
            head: AtomicU64::new(NIL as u64),
            fresh: AtomicU32::new(0),
            in_use: AtomicU32::new(0),
            high_water: AtomicU32::new(0),
            allocs: AtomicU64::new(0),
            empty: AtomicU64::new(0),
        }
    }

    /// Size of each block, bytes.
    pub(crate) const fn block(&self) -> usize {
        self.block
    }

    /// True if `ptr` lies in this class's storage.
    pub(crate) fn contains(&self, ptr: *mut u8) -> bool {
        let (p, b) = (ptr as usize, self.base as usize);
        p >= b && p < b + self.block * self.blocks as usize
    }

    /// A free block, or `None` when every block is in use (counted).
    pub(crate) fn pop(&self) -> Option<*mut u8> {
        let index = self.pop_free().or_else(|| self.bump());
        let Some(index) = index else {
            self.empty.fetch_add(1, Ordering::Relaxed);
            return None;
        };
        self.allocs.fetch_add(1, Ordering::Relaxed);
        let now = self.in_use.fetch_add(1, Ordering::Relaxed) + 1;
        self.high_water.fetch_max(now, Ordering::Relaxed);
        // SAFETY: `index < blocks`, so the offset stays inside the class's storage.
        Some(unsafe { self.base.add(index as usize * self.block) })
    }

    fn pop_free(&self) -> Option<u32> {
        let mut head = self.head.load(Ordering::Acquire);
        loop {
            let top = (head & u64::from(u32::MAX)) as u32;
            if top == NIL {
                return None;
            }
            let index = top - 1;
            let next = self
                .next
                .get(index as usize)
                .map_or(NIL, |n| n.load(Ordering::Relaxed));
            let new = (((head >> 32) + 1) << 32) | u64::from(next);
            match self
                .head
                .compare_exchange_weak(head, new, Ordering::Acquire, Ordering::Acquire)
            {
                Ok(_) => return Some(index),
                Err(seen) => head = seen,
            }
        }
    }

    fn bump(&self) -> Option<u32> {
        self.fresh
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |f| {
                (f < self.blocks).then_some(f + 1)
            })
            .ok()
    }

    /// Returns the block at `ptr` to the free list.
    ///
    /// # Safety
    /// `ptr` is the start of a block of this class that [`Class::pop`] handed out and that is not
    /// used any more (each block is pushed once per pop).
    pub(crate) unsafe fn push(&self, ptr: *mut u8) {
        let index = ((ptr as usize - self.base as usize) / self.block) as u32;
        let Some(link) = self.next.get(index as usize) else {
            return;
        };
        // Before the block can be popped again, so `in_use` never counts it twice.
        self.in_use.fetch_sub(1, Ordering::Relaxed);
        let mut head = self.head.load(Ordering::Relaxed);
        loop {
            link.store((head & u64::from(u32::MAX)) as u32, Ordering::Relaxed);
            let new = (((head >> 32) + 1) << 32) | u64::from(index + 1);
            match self
                .head
                .compare_exchange_weak(head, new, Ordering::Release, Ordering::Relaxed)
            {
                Ok(_) => break,
                Err(seen) => head = seen,
            }
        }
    }

    pub(crate) fn stats(&self) -> ClassStats {
        ClassStats {
            block_bytes: self.block as u32,
            blocks: self.blocks,
            in_use: self.in_use.load(Ordering::Relaxed),
            high_water: self.high_water.load(Ordering::Relaxed),
            allocs: self.allocs.load(Ordering::Relaxed),
            empty: self.empty.load(Ordering::Relaxed),
        }
    }
}
