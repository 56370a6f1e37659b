//! rtd-bridge against the real daemon (`rtd --sim`) on loopback: the state stream, info and statistics
//! cross; commands come back with the daemon's typed verdicts; a setpoint stream is claimed, followed and
//! refused to a second remote planner naming the first as holder; garbage on every commanding key is
//! refused, counted in the bridge's published counters, and the bridge keeps serving.
//!
//! The `rtd` binary comes from `RTD_BIN`, else beside `rtd-bridge` (`cargo build -p rtd --bin rtd`).

mod support;

use std::time::{Duration, Instant};

use rtd_bridge::{BridgeCounters, Remote};
use rtd_ipc_types::{
    JointCommand, JointMode, JointSetpoint, MotionKind, MoveTarget, RejectReason, SetpointSample,
};
use support::{BridgeProc, Sim, remote};
use zenoh::Wait;

const T: Duration = Duration::from_secs(2);

fn counters(r: &Remote) -> BridgeCounters {
    let sub = r.subscribe_bridge_stats().unwrap();
    sub.recv_timeout(Duration::from_secs(3))
        .expect("bridge stats every 500 ms")
}

#[test]
fn states_cross_without_gaps_and_commands_come_back_typed() {
    let sim = Sim::start("state");
    let bridge = BridgeProc::start(&sim.instance, &[]);
    let r = remote(&bridge.endpoint, &sim.instance);
    let info = r.info(T).unwrap();
    assert_eq!(info.joints().len(), 1, "the simulated wrist");
    assert_eq!(info.period_ns, 1_000_000);

    let states = r.subscribe_state().unwrap();
    let first = states.recv_timeout(Duration::from_secs(5)).expect("a state");
    let mut last = first;
    let mut received = 1u64;
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        if let Some(s) = states.recv_timeout(T) {
            assert_eq!(
                s.bridge_seq,
                last.bridge_seq + 1,
                "a state lost on loopback after {received}"
            );
            assert!(s.sample.seq > last.sample.seq);
            last = s;
            received += 1;
        }
    }
    assert!(received > 1000, "{received} states in 2 s at 1 kHz");
    assert_eq!(states.malformed(), 0);

    // Disabled: a move is refused with the daemon's own reason, as it would be locally.
    let move_to_1 = JointCommand::move_to(MoveTarget::Absolute(1.0), 0.0, f64::NAN);
    let reply = r.command(0, move_to_1, T).unwrap();
    assert_eq!(
        reply.outcome(),
        Err(RejectReason::WrongMode {
            mode: JointMode::Disabled
        })
    );
    let reply = r.command(3, JointCommand::enable(), T).unwrap();
    assert!(matches!(
        reply.outcome(),
        Err(RejectReason::UnknownJoint {
            joint: 3,
            joint_count: 1
        })
    ));
    assert_eq!(r.command(0, JointCommand::enable(), T).unwrap().outcome(), Ok(()));
    let deadline = Instant::now() + T;
    while states
        .latest()
        .is_none_or(|s| s.sample.joints[0].mode() != Ok(JointMode::Enabled))
    {
        assert!(Instant::now() < deadline, "the joint did not enable");
        std::thread::sleep(Duration::from_millis(10));
    }
    // Enabled but unhomed: the next reason in the daemon's order.
    let reply = r.command(0, move_to_1, T).unwrap();
    assert_eq!(reply.outcome(), Err(RejectReason::NotHomed));
    let stats = r
        .subscribe_stats()
        .unwrap()
        .recv_timeout(Duration::from_secs(3))
        .expect("daemon stats");
    assert!(stats.cycles > 1000);
    assert_eq!(
        r.command(0, JointCommand::disable(), T).unwrap().outcome(),
        Ok(())
    );
}

#[test]
fn a_remote_stream_is_followed_and_refused_to_a_second_planner() {
    let sim = Sim::start("stream");
    let bridge = BridgeProc::start(&sim.instance, &[]);
    let r = remote(&bridge.endpoint, &sim.instance);
    let other = remote(&bridge.endpoint, &sim.instance);
    for c in [JointCommand::enable(), JointCommand::set_zero(0.0)] {
        assert_eq!(r.command(0, c, T).unwrap().outcome(), Ok(()));
    }
    assert_eq!(r.claim_stream(0, false, T).unwrap().outcome(), Ok(()));
    let held = other.claim_stream(0, false, T).unwrap().outcome();
    assert_eq!(
        held,
        Err(RejectReason::StreamHeld { holder: r.id() }),
        "the holder is named by its remote id"
    );

    // 1 s of a slow ramp, one sample per state received.
    let states = r.subscribe_state().unwrap();
    let mut publisher = r.setpoint_publisher().unwrap();
    let start = states.recv_timeout(T).expect("a state").sample;
    let mut streamed = 0;
    let mut seen_stream = false;
    let mut end = start.joints[0];
    while let Some(s) = states.recv_timeout(T) {
        end = s.sample.joints[0];
        let t = (s.sample.t_ns - start.t_ns) as f64 * 1e-9;
        if t > 1.0 {
            break;
        }
        let mut sample = SetpointSample::new(0, s.sample.seq);
        sample.set(0, JointSetpoint::new(0.1 * t, 0.1));
        publisher.publish(&sample).unwrap();
        streamed += 1;
        seen_stream |= s.sample.joints[0].motion() == Ok(MotionKind::Stream);
    }
    assert!(streamed > 500, "{streamed} samples");
    assert!(seen_stream, "the joint followed the remote stream");
    assert!(
        (end.setpoint_position_rad - 0.1).abs() < 0.01,
        "setpoint {}",
        end.setpoint_position_rad
    );
    // Given back at once: the stream would lapse on its own after its timeout without samples.
    assert_eq!(r.release_stream(0, T).unwrap().outcome(), Ok(()));
    let c = counters(&r);
    assert!(c.setpoints_forwarded >= streamed - 5, "{c:?}");
    assert_eq!(other.claim_stream(0, false, T).unwrap().outcome(), Ok(()));
}

#[test]
fn garbage_on_every_commanding_key_is_refused_counted_and_the_bridge_keeps_serving() {
    let sim = Sim::start("garbage");
    let mut bridge = BridgeProc::start(&sim.instance, &[]);
    let r = remote(&bridge.endpoint, &sim.instance);
    let keys = rtd_bridge::Keys::new(&sim.instance);
    let session = r.session();
    let garbage: [&[u8]; 3] = [b"hello, bridge", &[b'r', b'z', 1, 4, 0, 0], &[]];
    for g in garbage {
        let replies = session
            .get(keys.command())
            .payload(g.to_vec())
            .timeout(T)
            .wait()
            .unwrap();
        let reply = replies.recv_timeout(T).unwrap().expect("an answer, not silence");
        let err = reply.result().expect_err("refused");
        let text = String::from_utf8_lossy(&err.payload().to_bytes()).into_owned();
        assert!(text.starts_with("rtd-bridge: malformed command"), "{text}");
        let replies = session
            .get(keys.stop())
            .payload(g.to_vec())
            .timeout(T)
            .wait()
            .unwrap();
        let reply = replies.recv_timeout(T).unwrap().expect("an answer");
        assert!(reply.result().is_err());
        session.put(keys.setpoint(), g.to_vec()).wait().unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    let c = loop {
        let c = counters(&r);
        if c.malformed_setpoints >= 3 || Instant::now() > deadline {
            break c;
        }
    };
    assert_eq!(
        (c.malformed_commands, c.malformed_stops, c.malformed_setpoints),
        (3, 3, 3),
        "{c:?}"
    );
    assert!(bridge.running(), "{}", bridge.log());
    // Still serving: a valid command and the state stream.
    assert_eq!(r.command(0, JointCommand::enable(), T).unwrap().outcome(), Ok(()));
    assert!(r.subscribe_state().unwrap().recv_timeout(T).is_some());
}

#[test]
fn decimation_sends_every_nth_cycle_and_counts_the_rest() {
    let sim = Sim::start("every");
    let bridge = BridgeProc::start(&sim.instance, &["--rate", "every:10"]);
    let r = remote(&bridge.endpoint, &sim.instance);
    let states = r.subscribe_state().unwrap();
    let mut last = states.recv_timeout(Duration::from_secs(5)).expect("a state");
    for _ in 0..100 {
        let s = states.recv_timeout(T).expect("a state");
        assert_eq!(s.sample.seq % 10, 0);
        assert_eq!(s.bridge_seq, last.bridge_seq + 1);
        last = s;
    }
    let c = counters(&r);
    assert!(c.states_skipped >= 8 * c.states_published, "{c:?}");
}
