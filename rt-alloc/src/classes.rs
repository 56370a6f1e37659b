//! The pool's size classes and their static storage, defined once.
//!
//! Sized from what iceoryx2 0.10 allocates on a publishing thread (measured by `tests/iceoryx2.rs` and
//! `tests/join.rs`, see the crate doc): a loan is one 48-byte `Rc` (align 8), freed at `send`; a
//! subscriber joining (the next `send`'s `update_connections`) makes 28 allocations of 1 to 182 bytes,
//! mostly freed within the call; a request-response client's first request makes 84 on the serving
//! thread, later ones one of 24 bytes; and the publisher's table of connections grows as subscribers
//! join, by reallocation to 1, 2 and 4 KiB at 50 subscribers (one block, kept). So: many small blocks,
//! fewer medium ones, a few of 1 and 4 KiB. 896 KiB of `.bss` in all.

use core::sync::atomic::AtomicU32;

use crate::pool::{Class, Storage};

/// Number of size classes.
pub const CLASSES: usize = 4;

const SMALL: usize = 64;
const SMALL_N: usize = 2048;
const MEDIUM: usize = 256;
const MEDIUM_N: usize = 1024;
const LARGE: usize = 1024;
const LARGE_N: usize = 256;
const HUGE: usize = 4096;
const HUGE_N: usize = 64;

/// The largest request the pool serves, bytes.
pub const MAX_BLOCK: usize = HUGE;

static SMALL_MEM: Storage<{ SMALL * SMALL_N }> = Storage::new();
static MEDIUM_MEM: Storage<{ MEDIUM * MEDIUM_N }> = Storage::new();
static LARGE_MEM: Storage<{ LARGE * LARGE_N }> = Storage::new();
static HUGE_MEM: Storage<{ HUGE * HUGE_N }> = Storage::new();
static SMALL_NEXT: [AtomicU32; SMALL_N] = [const { AtomicU32::new(0) }; SMALL_N];
static MEDIUM_NEXT: [AtomicU32; MEDIUM_N] = [const { AtomicU32::new(0) }; MEDIUM_N];
static LARGE_NEXT: [AtomicU32; LARGE_N] = [const { AtomicU32::new(0) }; LARGE_N];
static HUGE_NEXT: [AtomicU32; HUGE_N] = [const { AtomicU32::new(0) }; HUGE_N];

/// The classes, smallest block first.
pub(crate) static POOL: [Class; CLASSES] = [
    Class::new(SMALL_MEM.base(), SMALL, &SMALL_NEXT),
    Class::new(MEDIUM_MEM.base(), MEDIUM, &MEDIUM_NEXT),
    Class::new(LARGE_MEM.base(), LARGE, &LARGE_NEXT),
    Class::new(HUGE_MEM.base(), HUGE, &HUGE_NEXT),
];
