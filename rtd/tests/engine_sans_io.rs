//! Issue 13, section 2: the engine only reacts. It never reads a clock and never waits: every time comes in as
//! an argument (`begin` → `handle_frame` → `poll_deadline` → `finish`), and the deterministic rig jumps its
//! manual clock from event to event instead of sleeping, so simulated time runs far faster than real time.

use core::time::Duration;
use std::time::Instant;

use rtd::engine::{Engine, EngineSettings, JointSettings};
use rtd::rig::Rig;
use rtd_can::bus::CanBus;
use rtd_ipc_types::{Command, JointMode, JointState, MoveTarget};
use rtd_joint_sim::{SimBus, SimJoint, SimJointConfig};
use rtd_time::{ManualClock, Nanos};
use std::sync::Arc;

const PERIOD: Duration = Duration::from_millis(1);

/// 10 000 cycles of a move and a hold on a joint whose boards answer 300 µs after the SYNC (inside the 500 µs
/// window). The rig jumps its clock to the answers: every frame arrives in its window and no cycle sleeps.
/// Before, `SimBus::wait_rx` slept the window out in real time on a clock that did not move (≥ 5 s for these
/// cycles) and every answer came a cycle late.
#[test]
fn ten_thousand_simulated_cycles_run_without_sleeping() {
    let sim = SimJointConfig {
        reply_latency_ns: 300_000,
        ..SimJointConfig::default()
    };
    let mut rig = Rig::single(JointSettings::paper_wrist("j"), sim, PERIOD).unwrap();
    rig.run(5);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Absolute(1.0),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
    let start = rig.now();
    let t0 = Instant::now();
    rig.run(10_000);
    let wall = t0.elapsed();
    let simulated = rig.now().saturating_sub(start).as_duration();
    println!(
        "10 000 cycles ({simulated:?} simulated) in {wall:?} of wall time ({:.0}× real time)",
        simulated.as_secs_f64() / wall.as_secs_f64()
    );
    assert_eq!(simulated, Duration::from_secs(10));
    let c = rig.engine.joint_counters(0).unwrap();
    assert_eq!((c.missed, c.late), (0, 0), "{c:?}");
    let s = rig.state(0);
    assert_eq!(
        s.mode(),
        Ok(JointMode::Enabled),
        "{:?}",
        rig.engine.first_fault(0)
    );
    assert!((s.position_rad - 1.0).abs() < 0.005, "{s:?}");
    // Generous (a debug build on a shared VM): the sleeping rig needed ≥ 5 s of sleep alone.
    assert!(wall < Duration::from_secs(5), "{wall:?}");
}

/// The four steps by hand, with times that only the caller knows: the deadline is the cycle's `now` plus the
/// receive window while frames are missing and `None` once all arrived; the states carry the `now` of
/// `begin`, whatever `now` `finish` is given; a frame handled after `finish` counts as late.
#[test]
fn the_caller_owns_the_times_and_the_deadline() {
    let settings = EngineSettings::paper_sim();
    let mut engine = Engine::new(&settings.validate().unwrap());
    let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
    let sim = SimJoint::new(SimJointConfig::default()).unwrap();
    let mut buses = [SimBus::new(clock.clone(), vec![sim])];
    let mut states = [JointState::ZERO];

    assert_eq!(engine.poll_deadline(), None, "no cycle running");
    let now = Nanos::from_secs(1);
    engine.begin(now, &mut buses);
    assert_eq!(engine.poll_deadline(), Some(now + settings.rx_window));
    assert!(engine.awaits(0));
    // The boards answer the SYNC at once: one resolver sample and one motor status.
    let mut got = 0;
    while let Ok(Some(event)) = buses[0].try_recv() {
        engine.handle_frame(now + Nanos(100_000), 0, event);
        got += 1;
    }
    assert!(got >= 2, "{got}");
    assert_eq!(engine.poll_deadline(), None, "every expected frame is in");
    assert!(!engine.awaits(0));
    let report = engine.finish(now + Nanos(200_000), &mut buses, &mut states);
    assert_eq!(report.missed_frames, 0);
    assert_eq!(report.rx_wait_ns, 200_000);
    assert_eq!(states[0].t_ns, now.as_nanos(), "the cycle's time is begin's");
    assert_eq!(engine.poll_deadline(), None, "the cycle is over");

    // Next cycle: nothing arrives. The deadline stays until finish, which counts both frames missed.
    clock.set(now + PERIOD);
    let next = now + PERIOD;
    buses[0].joints_mut()[0].faults_mut().resolver_silent = true;
    engine.begin(next, &mut buses);
    while let Ok(Some(event)) = buses[0].try_recv() {
        engine.handle_frame(next, 0, event);
    }
    assert_eq!(engine.poll_deadline(), Some(next + settings.rx_window));
    let report = engine.finish(next + settings.rx_window, &mut buses, &mut states);
    assert_eq!(report.missed_frames, 1, "the resolver sample");
    let late_before = engine.joint_counters(0).unwrap().late;
    buses[0].joints_mut()[0].faults_mut().resolver_silent = false;
    engine.begin(next + PERIOD, &mut buses);
    let mut events = Vec::new();
    while let Ok(Some(event)) = buses[0].try_recv() {
        events.push(event);
    }
    let mut states2 = [JointState::ZERO];
    engine.finish(next + PERIOD, &mut buses, &mut states2);
    for event in events {
        engine.handle_frame(next + PERIOD, 0, event);
    }
    assert!(
        engine.joint_counters(0).unwrap().late > late_before,
        "after finish: late"
    );
}
