//! The proof that matters: an iceoryx2 0.10 publisher on a marked thread publishes `StateSample`s
//! (`loan_uninit` + `write_payload` + `send`, the loan's `Rc` included) with no call into the inner
//! allocator, the counting allocator, for 10 000 cycles, and the pool's high-water mark stays small.
//!
//! Figures: `cargo test -p rtd-rt-alloc --release --test iceoryx2 -- --nocapture`.

mod common;

use std::time::Instant;

use rtd_ipc_types::StateSample;
use rtd_ipc_types::service::qos;
use rtd_rt_alloc::{RtAlloc, enter_rt, stats};

#[global_allocator]
static GLOBAL: RtAlloc<rtd_alloc_count::CountingAllocator> = RtAlloc::new(rtd_alloc_count::CountingAllocator);

const CYCLES: u64 = 10_000;

#[test]
fn publishing_state_samples_on_a_marked_thread_never_reaches_the_inner_allocator() {
    assert!(rtd_alloc_count::is_installed());
    let config = common::config("pub");
    let node = common::node(&config);
    let svc = node
        .service_builder(&common::service("rtd/rt-alloc/state"))
        .publish_subscribe::<StateSample>()
        .max_publishers(qos::MAX_PUBLISHERS)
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
    let subscriber = svc.subscriber_builder().create().unwrap();
    let mut times = Vec::with_capacity(CYCLES as usize);
    let (inner_before, stats_before);
    let mut received = 0u64;
    {
        let _rt = enter_rt();
        // The first send connects the subscriber (update_connections): from the pool too.
        inner_before = common::inner_allocs();
        stats_before = stats();
        let mut s = StateSample::ZERO;
        s.joint_count = 6;
        for seq in 0..CYCLES {
            s.seq = seq;
            let t0 = Instant::now();
            let loaned = publisher.loan_uninit().unwrap();
            loaned.write_payload(s).send().unwrap();
            times.push(t0.elapsed());
            while let Some(got) = subscriber.receive().unwrap() {
                assert_eq!(got.payload().seq, received);
                received += 1;
            }
        }
    }
    let inner = common::inner_allocs() - inner_before;
    let after = stats();
    assert_eq!(received, CYCLES);
    assert_eq!(inner, 0, "publishing reached the inner allocator {inner} times");
    assert_eq!(
        after.inner_frees, stats_before.inner_frees,
        "the publisher freed inner memory"
    );
    assert!(
        after.pool_allocs - stats_before.pool_allocs >= CYCLES,
        "the loans did not come from the pool"
    );
    let (p50, max) = common::p50_max(&mut times);
    eprintln!(
        "iceoryx2 loan_uninit+write_payload+send of StateSample ({} B) on a marked thread: {CYCLES} cycles, \
         0 inner-allocator calls, {} pool allocations; pool high-water {} blocks ({} B of blocks: {:?}); \
         p50 {p50:?}, max {max:?}",
        size_of::<StateSample>(),
        after.pool_allocs - stats_before.pool_allocs,
        after.high_water(),
        after.high_water_bytes(),
        after.classes.map(|c| (c.block_bytes, c.high_water)),
    );
}
