//! The RT thread's other iceoryx2 ports stay within the pool too: it serves commands
//! (request-response `Server::receive`, the response's `loan_uninit` + `send`), takes setpoints
//! (`Subscriber::receive`) and drains a stop event service (`Listener::try_wait`). The peers (a
//! command client, a setpoint publisher, a notifier) live on another thread and node, as in another
//! process; the first request is a new client's connection, set up on the serving thread.
//!
//! Figures: `cargo test -p rtd-rt-alloc --release --test services -- --nocapture`.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc_types::{CommandReply, CommandRequest, JointCommand, JointState};
use rtd_rt_alloc::{RtAlloc, enter_rt, stats};

#[global_allocator]
static GLOBAL: RtAlloc<rtd_alloc_count::CountingAllocator> = RtAlloc::new(rtd_alloc_count::CountingAllocator);

const ROUNDS: u64 = 1000;
const COMMANDS: &str = "rtd/rt-alloc/command";
const SETPOINTS: &str = "rtd/rt-alloc/setpoint";
const STOP: &str = "rtd/rt-alloc/stop";

#[test]
fn serving_commands_taking_setpoints_and_draining_events_stay_in_the_pool() {
    let config = common::config("svc");
    let node = common::node(&config);
    let rr = node
        .service_builder(&common::service(COMMANDS))
        .request_response::<CommandRequest, CommandReply>()
        .open_or_create()
        .unwrap();
    let server = rr.server_builder().create().unwrap();
    let topic = node
        .service_builder(&common::service(SETPOINTS))
        .publish_subscribe::<JointState>()
        .history_size(1)
        .subscriber_max_buffer_size(4)
        .enable_safe_overflow(true)
        .open_or_create()
        .unwrap();
    let subscriber = topic.subscriber_builder().create().unwrap();
    let event = node
        .service_builder(&common::service(STOP))
        .event()
        .open_or_create()
        .unwrap();
    let listener = event.listener_builder().create().unwrap();

    let ready = Arc::new(AtomicBool::new(false));
    let replies = Arc::new(AtomicU64::new(0));
    let (r2, rep2, c2) = (ready.clone(), replies.clone(), config.clone());
    let peer = std::thread::spawn(move || {
        let node = common::node(&c2);
        let rr = node
            .service_builder(&common::service(COMMANDS))
            .request_response::<CommandRequest, CommandReply>()
            .open()
            .unwrap();
        let client = rr.client_builder().create().unwrap();
        let topic = node
            .service_builder(&common::service(SETPOINTS))
            .publish_subscribe::<JointState>()
            .open()
            .unwrap();
        let publisher = topic.publisher_builder().create().unwrap();
        let notifier = node
            .service_builder(&common::service(STOP))
            .event()
            .open()
            .unwrap()
            .notifier_builder()
            .create()
            .unwrap();
        r2.store(true, Ordering::Release);
        let until = Instant::now() + Duration::from_secs(60);
        for i in 0..ROUNDS {
            let mut sp = JointState::ZERO;
            sp.seq = i;
            publisher.send_copy(sp).unwrap();
            notifier.notify().unwrap();
            let pending = client
                .send_copy(CommandRequest::new(0, JointCommand::enable()))
                .unwrap();
            loop {
                if pending.receive().unwrap().is_some() {
                    rep2.fetch_add(1, Ordering::Release);
                    break;
                }
                assert!(Instant::now() < until, "no reply");
                std::thread::sleep(Duration::from_micros(50));
            }
        }
    });
    while !ready.load(Ordering::Acquire) {
        std::thread::sleep(Duration::from_millis(1));
    }

    let (mut served, mut setpoints, mut events) = (0u64, 0u64, 0u64);
    let mut first_request = None;
    let (inner_before, before);
    {
        let _rt = enter_rt();
        inner_before = common::inner_allocs();
        before = stats();
        let until = Instant::now() + Duration::from_secs(60);
        while replies.load(Ordering::Acquire) < ROUNDS && Instant::now() < until {
            let t0 = Instant::now();
            if let Some(active) = server.receive().unwrap() {
                let response = active.loan_uninit().unwrap();
                response
                    .write_payload(CommandReply::accepted(active.payload().joint))
                    .send()
                    .unwrap();
                served += 1;
                first_request.get_or_insert(t0.elapsed());
            }
            while let Some(sp) = subscriber.receive().unwrap() {
                assert_eq!(sp.payload().seq, setpoints);
                setpoints += 1;
            }
            listener.try_wait(|_| events += 1).unwrap();
            std::thread::sleep(Duration::from_micros(20));
        }
    }
    let inner = common::inner_allocs() - inner_before;
    let after = stats();
    peer.join().unwrap();
    assert_eq!((served, setpoints), (ROUNDS, ROUNDS));
    assert!(events > 0);
    assert_eq!(
        inner, 0,
        "the RT side's ports reached the inner allocator {inner} times: {after:?}"
    );
    assert_eq!(after.inner_frees, before.inner_frees);
    eprintln!(
        "marked thread: {served} requests served (receive + response loan/send; the first, with the new \
         client's connection, took {:?}), {setpoints} setpoints received, {events} events drained: \
         0 inner-allocator calls, {} pool allocations; pool high-water {} blocks ({:?})",
        first_request.unwrap_or_default(),
        after.pool_allocs - before.pool_allocs,
        after.high_water(),
        after.classes.map(|c| (c.block_bytes, c.high_water)),
    );
}
