//! What a subscriber joining (and leaving) costs the publishing RT thread: iceoryx2 0.10's `send`
//! runs `update_connections`, which opens a new subscriber's shared memory (or releases a gone one's)
//! on the sending thread. Counted (pool blocks, inner-allocator calls) and timed over 50 joins and 50
//! leaves, beside ordinary sends of the same run.
//!
//! Figures: `cargo test -p rtd-rt-alloc --release --test join -- --nocapture`.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc_types::StateSample;
use rtd_ipc_types::service::qos;
use rtd_rt_alloc::{RtAlloc, enter_rt, stats};

#[global_allocator]
static GLOBAL: RtAlloc<rtd_alloc_count::CountingAllocator> = RtAlloc::new(rtd_alloc_count::CountingAllocator);

const JOINS: usize = 50;
const SERVICE: &str = "rtd/rt-alloc/join";

fn wait_until(counter: &AtomicUsize, value: usize) {
    let until = Instant::now() + Duration::from_secs(30);
    while counter.load(Ordering::Acquire) != value {
        assert!(Instant::now() < until, "the subscriber thread did not follow");
        std::thread::sleep(Duration::from_micros(200));
    }
}

#[test]
fn subscriber_joins_and_leaves_stay_in_the_pool() {
    let config = common::config("join");
    let node = common::node(&config);
    let svc = node
        .service_builder(&common::service(SERVICE))
        .publish_subscribe::<StateSample>()
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(64)
        .max_nodes(4)
        .history_size(qos::STATE_HISTORY_SIZE)
        .subscriber_max_buffer_size(qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE)
        .enable_safe_overflow(true)
        .open_or_create()
        .unwrap();
    let publisher = svc
        .publisher_builder()
        .max_loaned_samples(qos::PUBLISHER_MAX_LOANED_SAMPLES)
        .create()
        .unwrap();
    // Subscribers live on their own thread and node (as in another process); `alive` counts them,
    // `target` is what the publisher asks for next.
    let (alive, target) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let (a2, t2, c2) = (alive.clone(), target.clone(), config.clone());
    let subscribers = std::thread::spawn(move || {
        let node = common::node(&c2);
        let svc = node
            .service_builder(&common::service(SERVICE))
            .publish_subscribe::<StateSample>()
            .max_subscribers(64)
            .subscriber_max_buffer_size(qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE)
            .open()
            .unwrap();
        let mut subs = Vec::new();
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            let want = t2.load(Ordering::Acquire);
            if want == usize::MAX || Instant::now() > until {
                break;
            }
            while subs.len() < want {
                subs.push(svc.subscriber_builder().create().unwrap());
            }
            subs.truncate(want);
            a2.store(subs.len(), Ordering::Release);
            std::thread::sleep(Duration::from_micros(100));
        }
    });

    let mut s = StateSample::ZERO;
    let (mut join_t, mut leave_t, mut plain_t) = (Vec::new(), Vec::new(), Vec::new());
    let mut join_blocks = Vec::new();
    let (inner_before, before);
    {
        let _rt = enter_rt();
        inner_before = common::inner_allocs();
        before = stats();
        let send = |s: &mut StateSample| {
            s.seq += 1;
            let t0 = Instant::now();
            publisher.loan_uninit().unwrap().write_payload(*s).send().unwrap();
            t0.elapsed()
        };
        send(&mut s);
        for n in 1..=JOINS {
            target.store(n, Ordering::Release);
            wait_until(&alive, n);
            let blocks = stats().pool_allocs;
            join_t.push(send(&mut s));
            join_blocks.push(stats().pool_allocs - blocks);
            for _ in 0..3 {
                plain_t.push(send(&mut s));
            }
        }
        for n in (0..JOINS).rev() {
            target.store(n, Ordering::Release);
            wait_until(&alive, n);
            leave_t.push(send(&mut s));
            plain_t.push(send(&mut s));
        }
    }
    let inner = common::inner_allocs() - inner_before;
    let after = stats();
    target.store(usize::MAX, Ordering::Release);
    subscribers.join().unwrap();
    assert_eq!(
        inner, 0,
        "a join or leave reached the inner allocator {inner} times"
    );
    assert_eq!(after.inner_frees, before.inner_frees);
    let ((jp50, jmax), (lp50, lmax), (pp50, pmax)) = (
        common::p50_max(&mut join_t),
        common::p50_max(&mut leave_t),
        common::p50_max(&mut plain_t),
    );
    join_blocks.sort_unstable();
    eprintln!(
        "publisher send on a marked thread, 1..={JOINS} subscribers: join send p50 {jp50:?} max {jmax:?} \
         ({}..={} pool blocks each); leave send p50 {lp50:?} max {lmax:?}; ordinary send p50 {pp50:?} max {pmax:?}; \
         0 inner-allocator calls; pool high-water {} blocks ({} B of blocks: {:?}), in use after {}",
        join_blocks[0],
        join_blocks[join_blocks.len() - 1],
        after.high_water(),
        after.high_water_bytes(),
        after.classes.map(|c| (c.block_bytes, c.high_water)),
        after.in_use(),
    );
}
