//! Setpoint streams and stops, engine side (issue 12): who holds a joint's stream (claim, take-over, release,
//! lapse), how the setpoint service's samples are taken (refused, superseded, applied, late, all counted), the
//! torque feedforward, and the stop events that no client reason refuses. Deterministic: SimBus + ManualClock
//! through `rtd::rig::Rig`; samples are handed in before the cycle that applies them, as the RT
//! loop does.

mod rig_support;

use rig_support::enabled_homed;

use rtd::engine::JointSettings;
use rtd::rig::Rig;
use rtd_ipc_types::{
    Command, CommandRequest, JointCommand, JointMode, JointSetpoint, MotionKind, RejectReason,
    SetpointSample, StopAction, StopEvent, StopTarget,
};

const MOTOR_NODE: u8 = 2;
const PLANNER: u64 = 0xA11CE;
const OTHER: u64 = 0xB0B;

fn request(rig: &mut Rig, client: u64, command: JointCommand) -> Result<(), RejectReason> {
    let now = rig.now();
    rig.engine
        .handle_request(now, &CommandRequest::new(0, command).from_client(client))
        .outcome()
}

fn claim(rig: &mut Rig, client: u64, take_over: bool) -> Result<(), RejectReason> {
    request(rig, client, JointCommand::stream_claim(take_over))
}

/// A sample of `client` answering the last state's seq, joint 0 at `position_rad`.
fn sample(rig: &Rig, client: u64, position_rad: f64) -> SetpointSample {
    let mut s = SetpointSample::new(client, rig.state(0).seq);
    s.timeout_ms = 20;
    s.set(0, JointSetpoint::new(position_rad, 0.0));
    s
}

fn offer(rig: &mut Rig, s: &SetpointSample) {
    let now = rig.now();
    rig.engine.handle_setpoints(now, s);
}

fn counters(rig: &Rig) -> rtd_ipc_types::JointCanCounters {
    rig.engine.joint_counters(0).unwrap()
}

#[test]
fn one_client_holds_a_stream_a_second_is_refused_and_takes_over_only_explicitly() {
    let mut rig = enabled_homed();
    assert_eq!(rig.engine.stream_holder(0), None);
    claim(&mut rig, PLANNER, false).unwrap();
    claim(&mut rig, PLANNER, false).unwrap(); // the holder again: idempotent
    assert_eq!(rig.engine.stream_holder(0), Some(PLANNER));
    assert_eq!(
        claim(&mut rig, OTHER, false),
        Err(RejectReason::StreamHeld { holder: PLANNER })
    );
    assert_eq!(
        request(&mut rig, OTHER, JointCommand::stream_release()),
        Err(RejectReason::NotStreamHolder { holder: PLANNER })
    );
    // The request-response stream of a non-holder does not disturb the held stream; the holder's works.
    assert_eq!(
        request(&mut rig, OTHER, JointCommand::stream(0.0, 0.0, 0.0, 50)),
        Err(RejectReason::NotStreamHolder { holder: PLANNER })
    );
    request(&mut rig, PLANNER, JointCommand::stream(0.0, 0.0, 0.0, 50)).unwrap();
    // Take-over.
    claim(&mut rig, OTHER, true).unwrap();
    assert_eq!(rig.engine.stream_holder(0), Some(OTHER));
    assert_eq!(
        request(&mut rig, PLANNER, JointCommand::stream_release()),
        Err(RejectReason::NotStreamHolder { holder: OTHER })
    );
    request(&mut rig, OTHER, JointCommand::stream_release()).unwrap();
    assert_eq!(rig.engine.stream_holder(0), None);
    assert_eq!(
        request(&mut rig, OTHER, JointCommand::stream_release()),
        Err(RejectReason::NotStreamHolder { holder: 0 })
    );
    // Nobody holds it: the anonymous stream command works as it always did.
    request(&mut rig, 0, JointCommand::stream(0.0, 0.0, 0.0, 50)).unwrap();
    // A direct caller without a client id cannot claim.
    assert!(rig.command(0, Command::StreamClaim { take_over: false }).is_err());
}

#[test]
fn a_silent_holder_loses_its_claim_once_the_joint_is_at_rest_and_a_streaming_one_keeps_it() {
    let mut rig = enabled_homed();
    claim(&mut rig, PLANNER, false).unwrap();
    // Streaming for 200 ms (10× its 20 ms timeout): the claim holds.
    for _ in 0..200 {
        let s = sample(&rig, PLANNER, 0.0);
        offer(&mut rig, &s);
        rig.step();
    }
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Stream));
    assert_eq!(rig.engine.stream_holder(0), Some(PLANNER));
    // The planner crashes: the stream times out and the reference comes to rest; then the claim lapses.
    rig.run(10);
    assert_eq!(
        rig.engine.stream_holder(0),
        Some(PLANNER),
        "lapsed before the timeout"
    );
    rig.run(100);
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Idle));
    assert_eq!(rig.engine.stream_holder(0), None);
    claim(&mut rig, OTHER, false).unwrap();
    // A claim that never streams lapses after the joint's configured timeout (100 ms), not before.
    rig.run(50);
    assert_eq!(rig.engine.stream_holder(0), Some(OTHER));
    rig.run(60);
    assert_eq!(rig.engine.stream_holder(0), None);
}

#[test]
fn a_disabled_joint_keeps_its_claim_while_streamed_and_refuses_the_setpoints() {
    let mut rig = enabled_homed();
    claim(&mut rig, PLANNER, false).unwrap();
    rig.command(0, Command::Disable).unwrap();
    for _ in 0..5 {
        let s = sample(&rig, PLANNER, 0.0);
        offer(&mut rig, &s);
        rig.step();
    }
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Disabled));
    assert_eq!(rig.engine.stream_holder(0), Some(PLANNER));
    let c = counters(&rig);
    assert_eq!((c.setpoints_applied, c.setpoints_refused), (0, 5));
}

#[test]
fn samples_from_a_non_holder_of_another_schema_or_not_finite_are_refused_and_counted() {
    let mut rig = enabled_homed();
    // Nobody holds the stream: refused.
    let s = sample(&rig, PLANNER, 0.0);
    offer(&mut rig, &s);
    rig.step();
    claim(&mut rig, PLANNER, false).unwrap();
    let s = sample(&rig, OTHER, 0.0);
    offer(&mut rig, &s);
    let mut s = sample(&rig, PLANNER, 0.0);
    s.schema_version += 1;
    offer(&mut rig, &s);
    let s = sample(&rig, PLANNER, f64::NAN);
    offer(&mut rig, &s);
    let mut s = sample(&rig, PLANNER, 0.0);
    s.joints[0].velocity_rad_s = f64::INFINITY;
    offer(&mut rig, &s);
    let mut s = sample(&rig, PLANNER, 0.0);
    s.timeout_ms = 10_001;
    offer(&mut rig, &s);
    // Outside the soft limits: taken, then refused by the gate at the control step.
    let s = sample(&rig, PLANNER, 1e3);
    offer(&mut rig, &s);
    rig.step();
    let c = counters(&rig);
    assert_eq!((c.setpoints_refused, c.setpoints_applied), (7, 0), "{c:?}");
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Idle));
    // A joint index past the daemon's joints is ignored; the joint's own entry still counts.
    let mut s = sample(&rig, PLANNER, 0.0);
    s.set(5, JointSetpoint::new(0.0, 0.0));
    offer(&mut rig, &s);
    rig.step();
    assert_eq!(counters(&rig).setpoints_applied, 1);
}

#[test]
fn a_newer_sample_in_the_same_cycle_supersedes_and_only_the_last_is_applied() {
    let mut rig = enabled_homed();
    claim(&mut rig, PLANNER, false).unwrap();
    for p in [0.001, 0.002, 0.003] {
        let s = sample(&rig, PLANNER, p);
        offer(&mut rig, &s);
    }
    rig.step();
    let c = counters(&rig);
    assert_eq!(
        (c.setpoints_superseded, c.setpoints_applied, c.setpoints_late),
        (2, 1, 0)
    );
    assert!((rig.state(0).setpoint_position_rad - 0.003).abs() < 1e-12);
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Stream));
}

#[test]
fn a_setpoint_applied_past_the_cycle_after_its_seq_is_counted_late() {
    let mut rig = enabled_homed();
    claim(&mut rig, PLANNER, false).unwrap();
    // On time: answers the last state, applied in the next cycle.
    let s = sample(&rig, PLANNER, 0.0);
    offer(&mut rig, &s);
    rig.step();
    assert_eq!(counters(&rig).setpoints_late, 0);
    // Answering a state two cycles old.
    let mut s = sample(&rig, PLANNER, 0.0);
    s.answers_seq -= 1;
    offer(&mut rig, &s);
    rig.step();
    let c = counters(&rig);
    assert_eq!((c.setpoints_applied, c.setpoints_late), (2, 1));
}

#[test]
fn the_torque_feedforward_adds_its_current_and_nan_means_none() {
    let settings = JointSettings::paper_wrist("j");
    let per_amp_nm = settings.model.torque_constant_nm_per_a * settings.model.gear_ratio;
    let run = |torque_ff_nm: f64| {
        let mut rig = enabled_homed();
        claim(&mut rig, PLANNER, false).unwrap();
        let mut s = sample(&rig, PLANNER, 0.0);
        s.joints[0].torque_ff_nm = torque_ff_nm;
        offer(&mut rig, &s);
        rig.step();
        rig.state(0).iq_command_a
    };
    let none = run(f64::NAN);
    let with = run(0.5 * per_amp_nm);
    assert!((with - none - 0.5).abs() < 1e-9, "{none} {with}");
    // Through the current limit: never past it.
    let limit = settings.limits.current_a;
    assert!(run(1e3 * per_amp_nm) <= limit);
}

#[test]
fn a_stop_of_every_joint_while_streaming_zeroes_the_current_in_that_cycle() {
    let mut rig = enabled_homed();
    claim(&mut rig, PLANNER, false).unwrap();
    for _ in 0..20 {
        let s = sample(&rig, PLANNER, 0.0);
        offer(&mut rig, &s);
        rig.step();
    }
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Stream));
    let now = rig.now();
    rig.engine.handle_stop(
        now,
        StopEvent {
            target: StopTarget::All,
            action: StopAction::Disable,
        },
    );
    // The planner keeps streaming: the stop holds.
    let s = sample(&rig, PLANNER, 0.0);
    offer(&mut rig, &s);
    rig.step();
    let st = rig.state(0);
    assert_eq!(st.mode(), Ok(JointMode::Disabled));
    assert_eq!(st.iq_command_a, 0.0);
    let cmd = rig.buses[0].last_command(MOTOR_NODE).unwrap();
    assert!(!cmd.enable);
    assert_eq!(cmd.iq_a, 0.0);
    assert_eq!(rig.engine.stop_events(), 1);
}

#[test]
fn a_quick_stop_event_ramps_a_stream_to_rest_and_a_stop_for_no_joint_is_counted_and_ignored() {
    let mut rig = enabled_homed();
    claim(&mut rig, PLANNER, false).unwrap();
    let mut p = 0.0;
    for _ in 0..50 {
        p += 1e-3;
        let mut s = sample(&rig, PLANNER, p);
        s.joints[0].velocity_rad_s = 1.0;
        offer(&mut rig, &s);
        rig.step();
    }
    let now = rig.now();
    rig.engine.handle_stop(
        now,
        StopEvent {
            target: StopTarget::Joint(9),
            action: StopAction::Disable,
        },
    );
    assert_eq!(rig.engine.stop_events(), 1);
    rig.step();
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Enabled));
    let now = rig.now();
    rig.engine.handle_stop(
        now,
        StopEvent {
            target: StopTarget::Joint(0),
            action: StopAction::QuickStop,
        },
    );
    for _ in 0..5 {
        let s = sample(&rig, PLANNER, p);
        offer(&mut rig, &s);
        rig.step();
    }
    assert_eq!(rig.state(0).mode(), Ok(JointMode::QuickStop));
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Stopping));
    rig.run(100);
    assert_eq!(rig.state(0).setpoint_velocity_rad_s, 0.0);
    assert_eq!(rig.engine.stop_events(), 2);
    // A stop never depends on the joint's state: a quick-stop of a disabled joint is no error, nothing moves.
    rig.command(0, Command::Disable).unwrap();
    let now = rig.now();
    rig.engine.handle_stop(
        now,
        StopEvent {
            target: StopTarget::All,
            action: StopAction::QuickStop,
        },
    );
    rig.step();
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Disabled));
    assert_eq!(rig.engine.stop_events(), 3);
}
