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
//! Four size classes ([`CLASSES`]): 2048 blocks of 64 B, 1024 of 256 B, 256 of 1 KiB and 64 of 4 KiB,
//! each block aligned to [`BLOCK_ALIGN`] (896 KiB of `.bss`: nothing is allocated or initialised at
//! startup). A request on an RT thread takes a block of the smallest class that fits and is not empty;
//! a request larger than [`MAX_BLOCK`], more aligned than a block, or finding every fitting class
//! empty goes to the inner allocator and is counted ([`RtAllocStats::inner_allocs`], its reasons, and
//! [`RtAllocStats::inner_largest`]). Frees may come from any thread: a pointer inside the pool's
//! address range goes back to its class's free list, a lock-free stack that any thread may push to and
//! pop from without ABA (tagged head, see `pool`); uncontended, an allocation or a free is one load and
//! one compare-exchange. Threads that are not marked use the inner allocator as if this wrapper were
//! not there (plus one thread-local read and, on free, an address-range check).
//!
//! # What iceoryx2 0.10 asks of it (measured)
//! Release build, the shared 2-vCPU AMD EPYC VM (kernel 6.18, preemption `none`, not PREEMPT_RT), each with
//! `cargo test -p rtd-rt-alloc --release --test <name> -- --nocapture`:
//!
//! | on the marked thread (test) | pool blocks | inner calls | time |
//! |---|---|---|---|
//! | publisher `loan_uninit` + `write_payload` + `send`, `StateSample` 5680 B, 1 subscriber, 10 000 cycles (`iceoryx2`) | 1 per cycle (the 48 B `Rc`), high-water 8 | 0 | p50 0.47 µs |
//! | the `send` after a subscriber of another node joined (`update_connections` opens its shared memory), 50 joins (`join`) | 27–28 per join, mostly freed in the call | 0 | p50 117 µs, max 161 µs |
//! | the `send` after a subscriber left, 50 leaves (`join`) | — | 0 | p50 140 µs, max 242 µs |
//! | an ordinary `send` with 1..50 subscribers (`join`) | 1 | 0 | p50 5.2 µs, max 11.5 µs |
//! | `Server::receive` + response `loan_uninit`/`send`, 1000 requests; the first (the client's connection) (`services`) | 84 on the first, then 2 per request | 0 | first 73 µs |
//! | `Subscriber::receive`, `Listener::try_wait`, 1000 each (`services`) | 0 | 0 | |
//!
//! Over 50 joins the publisher's connection table grows by reallocation to 4 KiB (one block of the
//! largest class, kept); the whole join test peaks at 17 blocks. So a subscriber joining or leaving
//! costs the cycle that publishes next about 0.1–0.25 ms of system calls (file opens, `mmap`,
//! `munmap`), not an allocation: at 1 kHz that is 12–25 % of one period, once per join or leave.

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
