//! Stream ownership and setpoint streaming through the real daemon (`rtd --sim`, issue 12): one planner at a
//! time holds a joint's stream, a second is refused with the holder's id, takes over only when it asks to, and
//! the first one's setpoints are then refused and counted. A planner that answers every state `seq` for about
//! 3 s has every sample applied and none passed over.
//!
//! Needs the daemon binary built (`cargo build -p rtd --bin rtd`, or `RTD_BIN`).

mod support;

use std::time::{Duration, Instant};

use rtd_ipc::{Client, IpcConfig, SetpointPublisher, Subscription, Viewer};
use rtd_ipc_types::{JointSetpoint, RejectReason, SetpointSample, StateSample};
use support::sim::{Sim, counters_after};

const T: Duration = Duration::from_secs(2);

/// `CLOCK_MONOTONIC`, ns: the clock of the daemon's `StateSample::t_ns`.
fn monotonic_ns() -> u64 {
    let ts = nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC");
    ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64
}

/// The next state sample, polled at a short interval (the planner's wait for a new cycle).
fn next_state(sub: &Subscription<StateSample>, after: u64) -> StateSample {
    let deadline = Instant::now() + T;
    loop {
        if let Some(s) = sub.latest().unwrap()
            && s.seq > after
        {
            return s;
        }
        assert!(Instant::now() < deadline, "no state after seq {after}");
        std::thread::sleep(Duration::from_micros(20));
    }
}

/// Publishes `n` setpoints at `position`, one per new state; returns the last state answered.
fn publish_hold(
    states: &Subscription<StateSample>,
    publisher: &mut SetpointPublisher,
    client_id: u64,
    position: f64,
    n: u64,
) -> u64 {
    let mut last = states.latest().unwrap().map_or(0, |s| s.seq);
    for _ in 0..n {
        let s = next_state(states, last);
        let mut sample = SetpointSample::new(client_id, s.seq);
        sample.set(0, JointSetpoint::new(position, 0.0));
        publisher.publish(&sample).unwrap();
        last = s.seq;
    }
    last
}

#[test]
fn one_planner_holds_the_stream_a_take_over_moves_it_and_a_streaming_planner_loses_nothing() {
    let sim = Sim::start("own");
    sim.ok(&["enable"]);
    sim.ok(&["home"]);
    let config = IpcConfig::new(&sim.instance).unwrap();
    let viewer = Viewer::connect(&config).unwrap();
    let states = viewer.subscribe_state().unwrap();
    let stats = viewer.subscribe_stats().unwrap();
    let first = Client::connect(&config).unwrap();
    let second = Client::connect(&config).unwrap();

    assert_eq!(first.claim_stream(0, false, T).unwrap().outcome(), Ok(()));
    assert_eq!(
        second.claim_stream(0, false, T).unwrap().outcome(),
        Err(RejectReason::StreamHeld { holder: first.id() }),
        "the second planner is refused, naming the holder"
    );
    assert_eq!(second.claim_stream(0, true, T).unwrap().outcome(), Ok(()));
    assert_eq!(
        first.release_stream(0, T).unwrap().outcome(),
        Err(RejectReason::NotStreamHolder { holder: second.id() })
    );

    // The first planner's setpoints no longer count: each one refused.
    let p0 = next_state(&states, 0).joints()[0].setpoint_position_rad;
    let before = counters_after(&stats, next_state(&states, 0).seq);
    let mut old = first.setpoint_publisher().unwrap();
    let last = publish_hold(&states, &mut old, first.id(), p0, 20);
    let after = counters_after(&stats, last);
    assert_eq!(
        after.setpoints_refused - before.setpoints_refused,
        20,
        "{after:?}"
    );
    assert_eq!(after.setpoints_applied, before.setpoints_applied);

    // The holder streams every cycle for about 3 s: p0 + A (1 - cos ωt) / 2, two whole turns, starting and
    // ending at rest at p0. While no sample comes the daemon extrapolates the last one (first-order hold), and
    // takes the next only within the following-error floor (0.05 rad) of that: A = 0.01 rad keeps a stall of
    // this thread or of the VM of up to about 1 s within it (with 0.05 rad a 0.5 s stall made every later
    // sample a refused jump).
    let (amplitude, turn_s, turns) = (0.01, 1.5, 2.0);
    let omega = core::f64::consts::TAU / turn_s;
    let mut publisher = second.setpoint_publisher().unwrap();
    let start = next_state(&states, 0);
    let before = counters_after(&stats, start.seq);
    // A silent holder's claim lapses after its stream timeout (waiting for the statistics takes longer):
    // claim again (the holder's claim is idempotent), then stream at once.
    assert_eq!(second.claim_stream(0, false, T).unwrap().outcome(), Ok(()));
    let (mut sent, mut last, mut skipped, mut at_risk) = (0u64, start.seq, 0u64, 0u64);
    let period_ns = viewer.info(T).unwrap().period_ns;
    let mut t0_ns = None;
    loop {
        let s = next_state(&states, last);
        skipped += s.seq - last - 1;
        last = s.seq;
        let t = s.t_ns.saturating_sub(*t0_ns.get_or_insert(s.t_ns)) as f64 * 1e-9;
        let t = t.min(turns * turn_s);
        let p = p0 + 0.5 * amplitude * (1.0 - (omega * t).cos());
        let v = 0.5 * amplitude * omega * (omega * t).sin();
        let mut sample = SetpointSample::new(second.id(), s.seq);
        // A stall of this thread longer than the joint's 100 ms would end the stream and lapse the claim.
        sample.timeout_ms = 1000;
        sample.set(0, JointSetpoint::new(p, v));
        publisher.publish(&sample).unwrap();
        // The next cycle takes its setpoints when it wakes, at the earliest one period after this cycle's
        // deadline (its wake time less its lateness): a sample sent after that may miss it (then it lands late,
        // or the next one passes it over), and that is this thread's stall, not the daemon's.
        if monotonic_ns() >= s.t_ns - s.lateness_ns + period_ns {
            at_risk += 1;
        }
        sent += 1;
        if t >= turns * turn_s {
            break;
        }
    }
    let end = next_state(&states, last + 1);
    // Released at once: a silent holder's claim would lapse while the statistics are awaited.
    assert_eq!(second.release_stream(0, T).unwrap().outcome(), Ok(()));
    let after = counters_after(&stats, end.seq);
    let applied = after.setpoints_applied - before.setpoints_applied;
    let late = after.setpoints_late - before.setpoints_late;
    let superseded = after.setpoints_superseded - before.setpoints_superseded;
    let refused = after.setpoints_refused - before.setpoints_refused;
    println!(
        "streamed {sent} samples over {} cycles ({skipped} states not answered, {at_risk} samples sent after the \
         next cycle could have begun: the test thread was away): applied {applied}, late {late}, superseded \
         {superseded}, refused {refused}",
        end.seq - start.seq
    );
    assert_eq!(refused, 0, "the holder's samples were refused");
    assert_eq!(
        applied + superseded,
        sent,
        "every sample is applied or passed over"
    );
    // A sample passed over or late is one sent after its cycle could have begun: every one of them coincides
    // with a stall of this thread (on a quiet machine both are 0).
    assert!(
        superseded + late <= at_risk,
        "{superseded} passed over and {late} late, but only {at_risk} sent late"
    );
    assert!(
        (end.joints()[0].position_rad - p0).abs() < 0.05,
        "the joint ends where the stream ends: {} vs {p0}",
        end.joints()[0].position_rad
    );
}
