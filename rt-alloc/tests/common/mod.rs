//! Shared by the iceoryx2 tests: a private iceoryx2 config, the inner-allocator count of this thread,
//! and percentiles.

#![allow(dead_code)]

use std::time::Duration;

use iceoryx2::prelude::*;

/// An iceoryx2 config whose files cannot meet another test's or a daemon's (prefix by test and pid).
pub fn config(tag: &str) -> iceoryx2::config::Config {
    let mut c = iceoryx2::config::Config::default();
    c.global.prefix = FileName::new(format!("rtd_ra{tag}{}_", std::process::id()).as_bytes()).unwrap();
    c
}

/// A node with iceoryx2's signal handling off (the test harness owns signals).
pub fn node(config: &iceoryx2::config::Config) -> Node<ipc::Service> {
    NodeBuilder::new()
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap()
}

/// Calls of the inner (counting) allocator's `alloc`/`alloc_zeroed`/`realloc` made on this thread.
pub fn inner_allocs() -> u64 {
    rtd_alloc_count::this_thread().allocations
}

/// `(p50, max)` of `v`.
pub fn p50_max(v: &mut [Duration]) -> (Duration, Duration) {
    v.sort();
    (v[v.len() / 2], v[v.len() - 1])
}
