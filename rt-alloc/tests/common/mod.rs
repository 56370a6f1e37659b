//! Shared by the iceoryx2 tests: a private iceoryx2 config, the inner-allocator count of this thread,
//! and percentiles.

#![allow(dead_code)]

use std::time::Duration;

use iceoryx2::prelude::*;

/// An iceoryx2 config whose files cannot meet a daemon's (prefix by test; a fixed prefix, because
/// iceoryx2 keeps one node-counter file per prefix in `/dev/shm` for good).
pub fn config(tag: &str) -> iceoryx2::config::Config {
    let mut c = iceoryx2::config::Config::default();
    c.global.prefix = FileName::new(format!("rtd_ra{tag}_").as_bytes()).unwrap();
    c
}

/// Service `name` of this test process (the pid keeps concurrent runs apart).
pub fn service(name: &str) -> ServiceName {
    ServiceName::new(&format!("{name}/{}", std::process::id())).unwrap()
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
