//! The engine's cycle does not allocate: a counting global allocator over 10 000+ cycles (after warm-up) of
//! moves, jog, a setpoint stream, a fault and its clear, loop overruns (the warning, the timing fault, refused
//! commands), on the simulated joint (SimBus + ManualClock); and 10 000+ cycles of the setpoint service's
//! samples, stream claims (held, refused, taken over, lapsed) and stop events.
//! Commands go through `Engine::handle_command` in the same thread, as the daemon's RT thread does.

use std::time::Duration;

use rtd::engine::JointSettings;
use rtd::rig::Rig;
use rtd_ipc_types::{Command, FaultBits, MoveTarget};
use rtd_joint_sim::SimJointConfig;

#[global_allocator]
static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;

/// `f`'s result with the allocations and bytes it made on this thread.
fn counted<R>(f: impl FnOnce() -> R) -> (R, u64, u64) {
    assert!(rtd_alloc_count::is_installed());
    let (r, a) = rtd_alloc_count::count(f);
    (r, a.allocations, a.bytes)
}

#[test]
fn ten_thousand_cycles_of_moves_jog_stream_and_a_fault_allocate_nothing() {
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        SimJointConfig::default(),
        Duration::from_millis(1),
    )
    .expect("rig");
    // Warm-up: first cycles, enable, homing, one short move.
    rig.run(10);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Relative(0.1),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
    rig.run(300);

    let ((cycles, saw_fault), allocations, bytes) = counted(|| {
        let mut cycles = 0u32;
        let mut saw_fault = false;
        let mut cycle = |rig: &mut Rig, n: u32| {
            for _ in 0..n {
                rig.step();
                cycles += 1;
            }
        };
        // The paper's move and back.
        rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Absolute(4.712),
                max_velocity_rad_s: None,
                max_acceleration_rad_s2: None,
            },
        )
        .unwrap();
        cycle(&mut rig, 1500);
        rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Absolute(0.0),
                max_velocity_rad_s: Some(4.0),
                max_acceleration_rad_s2: Some(50.0),
            },
        )
        .unwrap();
        cycle(&mut rig, 2000);
        // Jog with renewals, then let the deadman expire.
        for _ in 0..10 {
            rig.command(
                0,
                Command::Jog {
                    velocity_rad_s: 1.5,
                    max_acceleration_rad_s2: None,
                    deadman_ms: 150,
                },
            )
            .unwrap();
            cycle(&mut rig, 100);
        }
        cycle(&mut rig, 500);
        // A stream of setpoints from the held position, then silence (timeout → ramp to rest).
        let mut p = rig.state(0).setpoint_position_rad;
        for _ in 0..1000 {
            p += 0.5e-3;
            rig.command(
                0,
                Command::Stream {
                    position_rad: p,
                    velocity_rad_s: 0.5,
                    acceleration_rad_s2: 0.0,
                    timeout_ms: None,
                },
            )
            .unwrap();
            cycle(&mut rig, 1);
        }
        cycle(&mut rig, 500);
        // A fault (resolver silent), latched, then cleared and re-enabled.
        rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = true;
        cycle(&mut rig, 100);
        saw_fault = saw_fault || rig.state(0).faults.contains(FaultBits::RESOLVER_FEEDBACK_LOST);
        rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = false;
        cycle(&mut rig, 2000);
        rig.command(0, Command::ClearFaults).unwrap();
        cycle(&mut rig, 10);
        rig.command(0, Command::Enable).unwrap();
        rig.command(0, Command::QuickStop).unwrap();
        cycle(&mut rig, 100);
        // A burst of overruns past the budget: the overrun warning, then the timing fault, refused commands
        // (their reasons are values, not strings), the window drains, cleared.
        rig.command(0, Command::Enable).unwrap();
        for _ in 0..8 {
            rig.stall(2);
            cycle(&mut rig, 3);
        }
        let saw_timing = rig.state(0).faults.contains(FaultBits::TIMING)
            && rig.command(0, Command::ClearFaults).is_err()
            && rig.command(0, Command::SetZero { position_rad: 50.0 }).is_err();
        cycle(&mut rig, 200);
        rig.command(0, Command::ClearFaults).unwrap();
        cycle(&mut rig, 10);
        rig.command(0, Command::Enable).unwrap();
        cycle(&mut rig, 2500);
        (cycles, saw_fault && saw_timing)
    });
    assert!(cycles >= 10_000, "{cycles} cycles");
    assert!(
        saw_fault,
        "the run must include a latched fault and the timing fault"
    );
    assert!(rig.state(0).faults.is_empty(), "cleared at the end");
    assert_eq!((allocations, bytes), (0, 0), "allocations in {cycles} cycles");
}

#[test]
fn setpoint_streams_claims_and_stop_events_allocate_nothing() {
    use rtd_ipc_types::{
        CommandRequest, JointCommand, JointSetpoint, SetpointSample, StopAction, StopEvent, StopTarget,
    };
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        SimJointConfig::default(),
        Duration::from_millis(1),
    )
    .expect("rig");
    rig.run(10);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.run(10);
    let request = |rig: &mut Rig, client: u64, command: JointCommand| {
        let now = rig.now();
        rig.engine
            .handle_request(now, &CommandRequest::new(0, command).from_client(client))
            .outcome()
    };
    let ((cycles, applied), allocations, bytes) = counted(|| {
        let mut cycles = 0u32;
        for round in 0..5u32 {
            let planner = 0x100 + u64::from(round);
            request(&mut rig, planner, JointCommand::stream_claim(true)).unwrap();
            // Refused: another client's claim and release.
            let refused = request(&mut rig, 7, JointCommand::stream_claim(false)).is_err()
                && request(&mut rig, 7, JointCommand::stream_release()).is_err();
            assert!(refused);
            let mut p = rig.state(0).setpoint_position_rad;
            for i in 0..1800 {
                p += if i < 900 { 0.5e-3 } else { -0.5e-3 };
                let v = if i < 900 { 0.5 } else { -0.5 };
                let mut s = SetpointSample::new(planner, rig.state(0).seq);
                s.timeout_ms = 20;
                s.set(0, JointSetpoint::new(p, v));
                let now = rig.now();
                rig.engine.handle_setpoints(now, &s);
                if i % 100 == 0 {
                    // A superseding sample, and one from a non-holder.
                    rig.engine.handle_setpoints(now, &s);
                    rig.engine
                        .handle_setpoints(now, &SetpointSample { client_id: 7, ..s });
                }
                rig.step();
                cycles += 1;
            }
            let now = rig.now();
            let action = if round % 2 == 0 {
                StopAction::QuickStop
            } else {
                StopAction::Disable
            };
            rig.engine.handle_stop(
                now,
                StopEvent {
                    target: StopTarget::All,
                    action,
                },
            );
            rig.engine.handle_stop(
                now,
                StopEvent {
                    target: StopTarget::Joint(40),
                    action,
                },
            );
            for _ in 0..300 {
                rig.step();
                cycles += 1;
            }
            rig.command(0, Command::Enable).unwrap();
            // Silent past its timeout and at rest: the claim lapsed.
            assert_eq!(rig.engine.stream_holder(0), None);
        }
        (
            cycles,
            rig.engine.joint_counters(0).map_or(0, |c| c.setpoints_applied),
        )
    });
    assert!(cycles >= 10_000, "{cycles} cycles");
    assert!(applied >= 9_000, "{applied} setpoints applied");
    assert_eq!(rig.engine.stop_events(), 10);
    assert_eq!((allocations, bytes), (0, 0), "allocations in {cycles} cycles");
}

#[test]
fn the_counter_sees_allocations() {
    let (v, allocations, bytes) = counted(|| vec![0u8; 100]);
    assert_eq!(v.len(), 100);
    assert!(allocations >= 1 && bytes >= 100, "{allocations} {bytes}");
}
