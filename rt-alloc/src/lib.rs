//! A global allocator for real-time threads: their small allocations come from a preallocated,
//! bounded pool in static memory in O(1), never from malloc; whatever does reach the inner
//! allocator from a real-time thread is counted.
//!
//! Why: iceoryx2 0.10's `Publisher::loan_uninit` allocates one 48-byte `Rc` per loan (freed at
//! `send`), so a thread that publishes allocates every cycle. glibc's malloc is not bounded in time
//! (locks, `brk`, `mmap`), so the RT thread must not call it. With [`RtAlloc`] as the global
//! allocator and [`enter_rt`] in the RT thread's setup, the loan's `Rc` is a pool block.
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: rtd_rt_alloc::RtAlloc<std::alloc::System> = rtd_rt_alloc::RtAlloc::new(std::alloc::System);
//!
//! // in the RT thread, after its setup allocated what it needs:
//! let _rt = rtd_rt_alloc::enter_rt();
//! loop { /* cycle: publisher.loan_uninit()?.write_payload(s).send()?; … */ }
//! // anywhere, any time (the daemon's statistics):
//! let s: rtd_rt_alloc::RtAllocStats = rtd_rt_alloc::stats();
//! assert_eq!(s.inner_calls(), 0);
//! ```
//!
//! # The pool
//! Three size classes ([`CLASSES`]): 2048 blocks of 64 B, 1024 of 256 B, 256 of 1 KiB, each block
//! aligned to [`BLOCK_ALIGN`] (640 KiB of `.bss`: nothing is allocated or initialised at startup).
//! A request on an RT thread takes a block of the smallest class that fits and is not empty; a
//! request larger than [`MAX_BLOCK`], more aligned than a block, or finding every fitting class empty
//! goes to the inner allocator and is counted ([`RtAllocStats::inner_allocs`] and its reasons).
//! Frees may come from any thread: a pointer inside the pool's address range goes back to its
//! class's free list, a lock-free stack that any thread may push to and pop from without ABA (tagged
//! head, see `pool`); uncontended, an allocation or a free is one load and one compare-exchange.
//! Threads that are not marked use the inner allocator as if this wrapper were not there (plus one
//! thread-local read and, on free, an address-range check).
//!
//! # What iceoryx2 0.10 asks of it (measured)
//! Release build, the shared 2-vCPU VM of `/work/.library/env` (see the tests for the commands):
//! - publisher `loan_uninit` + `write_payload` + `send` of a `StateSample` (5.6 KiB): one 48-byte block
//!   per cycle, freed at `send`; 0 calls of the inner allocator over 10 000 cycles
//!   (`tests/iceoryx2.rs`, high-water mark printed).
//! - a subscriber joining: the publisher's next `send` runs `update_connections`, which opens the
//!   new subscriber's shared memory on the publishing thread: 28 allocations of 1..182 bytes, mostly
//!   freed within the call; all from the pool. Its cost on the RT cycle is in `tests/join.rs`
//!   (`JOIN_FIGURES` below).
//! - request-response `Server::receive`: 84 allocations on a client's first request (the connection),
//!   then one of 24 bytes per request; the response's `loan_uninit` + `send` one of 48 bytes;
//!   `Subscriber::receive` and `Listener::try_wait` none. All within the pool (`tests/services.rs`).
//!
//! # What it does not do
//! Make anything else real-time: iceoryx2's connection set-up still opens files and maps shared
//! memory (system calls) on the thread that sends; the pool only keeps it out of malloc. It does not
//! see allocations C libraries make through their own allocators.

// An allocator is unsafe code by nature (`GlobalAlloc`, raw blocks of static memory); the workspace
// denies it elsewhere. Every unsafe block here carries its `// SAFETY:` argument (clippy's
// `undocumented_unsafe_blocks` stays denied).
#![allow(unsafe_code)]

mod alloc;
mod classes;
mod pool;
mod stats;
mod thread;

pub use alloc::{RtAlloc, in_pool};
pub use classes::{CLASSES, MAX_BLOCK};
pub use pool::{BLOCK_ALIGN, ClassStats};
pub use stats::{RtAllocStats, stats};
pub use thread::{RtThread, enter_rt, is_rt_thread};
