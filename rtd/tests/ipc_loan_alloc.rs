//! Measures what the module doc of `rtd::ipc` claims: iceoryx2 0.10's `loan_uninit` allocates per
//! loan, the RT side's ring operations do not. Allocations are counted per thread by a counting global
//! allocator, so tests running in parallel do not disturb each other.
//!
//! Run with `cargo test -p rtd --release --test ipc_loan_alloc -- --nocapture --test-threads=1` to see
//! the figures.

mod ipc_support;

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use rtd::ipc::RingCapacities;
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
fn rt_ring_operations_do_not_allocate() {
    // The real arrangement: default rings, the IPC thread publishing what this "RT" thread pushes.
    let config = ipc_support::unique_config("alloc");
    let (handle, mut rt) = ipc_support::daemon_manual(&config, 64, &RingCapacities::default());
    let mut s = StateSample::ZERO;
    s.joint_count = 64;
    let warm_up = 2 * RingCapacities::default().state as u64; // every ring slot touched once
    let mut times = Vec::with_capacity(N as usize);
    let mut before = 0;
    for seq in 0..warm_up + N {
        if seq == warm_up {
            before = allocs();
        }
        s.seq = seq;
        let t0 = Instant::now();
        let pushed = rt.push_state(&s);
        let _ = rt.pop_command();
        let dt = t0.elapsed();
        if seq >= warm_up {
            times.push(dt);
        }
        if !pushed {
            std::thread::sleep(Duration::from_micros(500)); // let the IPC thread catch up
        }
        // Pace below the IPC thread's rate, like a 10 kHz loop.
        let until = t0 + Duration::from_micros(100);
        while Instant::now() < until {
            std::hint::spin_loop();
        }
    }
    let after = allocs();
    assert_eq!(after - before, 0, "RtIpc allocated in the RT path");
    let drops = rt.counters().state_drops;
    let report = handle.shutdown().unwrap();
    assert_eq!(report.state_published + drops, warm_up + N);
    eprintln!(
        "RtIpc push_state(5.6 KiB)+pop_command with the IPC thread publishing: 0 allocations over {N}; \
         p50 {:?}, p99 {:?}, max {:?}; ring-full drops {drops}",
        percentile(times.clone(), 0.5),
        percentile(times.clone(), 0.99),
        percentile(times, 1.0)
    );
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
    // iceoryx2 stops allocating, this fails on purpose: revisit the design note in rtd::ipc.
    assert_eq!(loan_allocs, N, "loan_uninit no longer allocates once per loan");
    assert_eq!(send_allocs, 0);
}

#[test]
fn ring_to_subscriber_latency() {
    use rtd_time::{Clock, MonotonicClock};
    let mut config = ipc_support::unique_config("lat");
    config.poll_interval = rtd::ipc::IpcConfig::DEFAULT_POLL_INTERVAL;
    let (handle, mut rt) = ipc_support::daemon_manual(&config, 1, &RingCapacities::default());
    let client = rtd::ipc::Client::connect(&config).unwrap();
    let sub = client.subscribe_state().unwrap();
    let clock = MonotonicClock;
    let mut s = StateSample::ZERO;
    s.joint_count = 1;
    let n = 1000u64;
    let mut lat = Vec::with_capacity(n as usize);
    for seq in 0..n {
        s.seq = seq;
        s.t_ns = clock.now().0;
        assert!(rt.push_state(&s));
        // Spin until it arrives (like a 1 kHz loop feeding a busy-polling subscriber).
        let got = loop {
            if let Some(got) = sub.try_recv().unwrap() {
                break got;
            }
            std::hint::spin_loop();
        };
        assert_eq!(got.seq, seq);
        lat.push(Duration::from_nanos(clock.now().0 - got.t_ns));
        std::thread::sleep(Duration::from_millis(1));
    }
    handle.shutdown().unwrap();
    eprintln!(
        "RT ring -> IPC thread (poll {:?}) -> iceoryx2 -> subscriber: p50 {:?}, p99 {:?}, max {:?} over {n}",
        config.poll_interval,
        percentile(lat.clone(), 0.5),
        percentile(lat.clone(), 0.99),
        percentile(lat, 1.0)
    );
}
