//! iceoryx2 0.10's `loan_uninit` allocates once per loan (the `Rc` that `rtd-rt-alloc`'s pool serves on the
//! daemon's RT thread): counted per thread by a counting global allocator.
//!
//! Run with `cargo test -p rtd-ipc --release --test loan_alloc -- --nocapture` to see the figures.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use rtd_ipc_types::StateSample;

#[global_allocator]
static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;

/// Allocations this thread made so far.
fn allocs() -> u64 {
    rtd_alloc_count::this_thread().allocations
}

const N: u64 = 10_000;

fn percentile(mut v: Vec<Duration>, q: f64) -> Duration {
    v.sort();
    v[((v.len() - 1) as f64 * q) as usize]
}

#[test]
fn iceoryx2_loan_uninit_allocates_once_per_loan() {
    let config = {
        let mut c = iceoryx2::config::Config::default();
        c.global.prefix = FileName::new(format!("rtd_tloan{}_", std::process::id()).as_bytes()).unwrap();
        c
    };
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let svc = node
        .service_builder(&"rtd/loan_test".try_into().unwrap())
        .publish_subscribe::<StateSample>()
        .history_size(1)
        .subscriber_max_buffer_size(64)
        .enable_safe_overflow(true)
        .open_or_create()
        .unwrap();
    let publisher = svc.publisher_builder().max_loaned_samples(2).create().unwrap();
    let subscriber = svc.subscriber_builder().buffer_size(64).create().unwrap();
    let sample = StateSample::ZERO;
    // Warm-up: connection set-up allocates once.
    publisher
        .loan_uninit()
        .unwrap()
        .write_payload(sample)
        .send()
        .unwrap();

    let (mut loan_allocs, mut send_allocs) = (0u64, 0u64);
    let (mut loan_t, mut send_t) = (Vec::new(), Vec::new());
    loan_t.reserve(N as usize);
    send_t.reserve(N as usize);
    for seq in 0..N {
        let mut s = sample;
        s.seq = seq;
        let a0 = allocs();
        let t0 = Instant::now();
        let loaned = publisher.loan_uninit().unwrap();
        let t1 = Instant::now();
        let a1 = allocs();
        loaned.write_payload(s).send().unwrap();
        let t2 = Instant::now();
        let a2 = allocs();
        loan_allocs += a1 - a0;
        send_allocs += a2 - a1;
        loan_t.push(t1 - t0);
        send_t.push(t2 - t1);
        while let Ok(Some(_)) = subscriber.receive() {}
    }
    eprintln!(
        "iceoryx2 0.10 publisher, StateSample: loan_uninit {:.2} allocations/loan (p50 {:?}, p99 {:?}); \
         write_payload+send {:.2} allocations/send (p50 {:?}, p99 {:?})",
        loan_allocs as f64 / N as f64,
        percentile(loan_t.clone(), 0.5),
        percentile(loan_t, 0.99),
        send_allocs as f64 / N as f64,
        percentile(send_t.clone(), 0.5),
        percentile(send_t, 0.99)
    );
    // The documented behaviour of 0.10: exactly one allocation per loan, none per send. If a new
    // iceoryx2 stops allocating, this fails on purpose: revisit the design note in rtd_ipc.
    assert_eq!(loan_allocs, N, "loan_uninit no longer allocates once per loan");
    assert_eq!(send_allocs, 0);
}
