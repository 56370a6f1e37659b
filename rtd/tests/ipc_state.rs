//! State, stats and info over iceoryx2 pub/sub: no gaps, history 1 for late joiners, safe overflow.

mod ipc_support;

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use ipc_support::{daemon, daemon_manual, stats, unique_config};
use rtd::ipc::{Client, RingCapacities};
use rtd_ipc_types::StateSample;
use rtd_ipc_types::service::qos;

const T: Duration = Duration::from_secs(2);

fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn the_state_stream_has_no_sequence_gaps() {
    // Bursts of half a subscriber buffer, each received in full before the next, so the check does not
    // depend on this test thread being scheduled in time on a loaded machine (the daemon-side path is
    // what is tested: ring -> IPC thread -> iceoryx2).
    let config = unique_config("gap");
    let (handle, mut rt) = daemon_manual(&config, 3, &RingCapacities::default());
    let client = Client::connect(&config).unwrap();
    let sub = client.subscribe_state().unwrap();
    let burst = qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE as u64 / 2;
    let mut s = StateSample::ZERO;
    s.joint_count = 3;
    let mut expected = 0u64;
    for round in 0..20u64 {
        for seq in round * burst..(round + 1) * burst {
            s.seq = seq;
            for j in s.joints_mut() {
                j.seq = seq;
            }
            assert!(rt.push_state(&s));
        }
        for _ in 0..burst {
            let got = sub.recv_timeout(T).unwrap();
            assert_eq!(got.seq, expected, "gap or reordering");
            assert_eq!(got.joints().len(), 3);
            assert!(got.joints().iter().all(|j| j.seq == got.seq));
            expected += 1;
        }
    }
    assert_eq!(rt.counters().state_drops, 0);
    let report = handle.shutdown().unwrap();
    assert_eq!((report.state_published, report.publish_errors), (20 * burst, 0));
}

#[test]
fn a_late_joiner_gets_the_latest_state_info_and_stats() {
    let config = unique_config("late");
    let (handle, mut rt) = daemon_manual(&config, 2, &RingCapacities::default());
    let mut s = StateSample::ZERO;
    s.joint_count = 2;
    for seq in 0..50 {
        s.seq = seq;
        assert!(rt.push_state(&s));
    }
    assert!(rt.push_stats(&stats(7)));
    // Wait until the IPC thread has published everything (the ring is empty again).
    wait_until("the state ring to drain", || {
        rt.state_vacant() == RingCapacities::default().state
    });
    std::thread::sleep(Duration::from_millis(20));

    let client = Client::connect(&config).unwrap();
    let sub = client.subscribe_state().unwrap();
    let got = sub.recv_timeout(T).unwrap();
    assert_eq!(got.seq, 49, "history 1 delivers the newest sample");
    assert!(sub.try_recv().unwrap().is_none(), "history is 1 sample, not more");

    let info = client.info(T).unwrap();
    assert_eq!(info.joint_count, 2);
    assert_eq!(info.joint_index("j1"), Some(1));
    assert_eq!(info.bus_names()[0].as_str(), Ok("sim0"));
    assert_eq!(info.pid, std::process::id());

    let st = client.subscribe_stats().unwrap().recv_timeout(T).unwrap();
    assert_eq!((st.seq, st.cycles, st.period.count), (7, 700, 1));
    handle.shutdown().unwrap();
}

#[test]
fn a_slow_subscriber_never_blocks_the_publisher() {
    let config = unique_config("slow");
    let (handle, mut rt) = daemon_manual(&config, 1, &RingCapacities::default());
    let client = Client::connect(&config).unwrap();
    let sub = client.subscribe_state().unwrap(); // never read until the end
    let n = 20 * qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE as u64;
    let mut s = StateSample::ZERO;
    s.joint_count = 1;
    for seq in 0..n {
        s.seq = seq;
        // The RT side never waits: if the IPC thread lags, the ring drops (counted), it does not block.
        while !rt.push_state(&s) {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    wait_until("the state ring to drain", || {
        rt.state_vacant() == RingCapacities::default().state
    });
    std::thread::sleep(Duration::from_millis(20));
    let report = handle.shutdown().unwrap();
    assert_eq!(
        report.state_published, n,
        "the publisher was held up by the full subscriber"
    );
    assert_eq!(report.publish_errors, 0);

    // The subscriber kept only the newest `buffer` samples, oldest overwritten, in order.
    let mut got = Vec::new();
    while let Some(s) = sub.try_recv().unwrap() {
        got.push(s.seq);
    }
    assert!(
        !got.is_empty() && got.len() <= qos::STATE_SUBSCRIBER_MAX_BUFFER_SIZE,
        "{} samples",
        got.len()
    );
    assert_eq!(*got.last().unwrap(), n - 1);
    assert!(
        got.windows(2).all(|w| w[1] == w[0] + 1),
        "not the contiguous tail: {got:?}"
    );
}

#[test]
fn the_fake_rt_loop_streams_to_two_subscribers() {
    let config = unique_config("two");
    let (handle, rt) = daemon(&config, 1);
    let a = Client::connect(&config).unwrap();
    let b = Client::connect(&config).unwrap();
    let (sa, sb) = (a.subscribe_state().unwrap(), b.subscribe_state().unwrap());
    let target = rt.shared.pushed.load(Ordering::SeqCst) + 20;
    let (mut la, mut lb) = (0, 0);
    while la < target || lb < target {
        if let Some(s) = sa.try_recv().unwrap() {
            la = s.seq;
        }
        if let Some(s) = sb.try_recv().unwrap() {
            lb = s.seq;
        }
        std::thread::sleep(Duration::from_micros(100));
    }
    assert!(sa.latest().is_ok() && sb.latest().is_ok());
    handle.shutdown().unwrap();
}
