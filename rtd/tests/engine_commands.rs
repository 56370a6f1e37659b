//! Command handling: every command that needs another state is rejected with its typed reason; motion
//! commands behave as specified (bumpless enable, jog deadman, stream timeout, soft limits, homing restore).

use core::time::Duration;

use rtd::engine::{HomingRecord, JointSettings, RestoreOutcome};
use rtd::rig::Rig;
use rtd_ipc_types::{
    Command, CommandField, CommandRequest, HomingRestore, JointCommand, JointMode, MotionKind, MoveTarget,
    RejectReason, WarningBits,
};
use rtd_joint_sim::SimJointConfig;

fn rig_at(initial_position_rad: f64) -> Rig {
    let sim = SimJointConfig {
        initial_position_rad,
        ..SimJointConfig::default()
    };
    let mut rig = Rig::single(JointSettings::paper_wrist("j"), sim, Duration::from_millis(1)).unwrap();
    rig.run(3);
    rig
}

fn move_to(p: f64) -> Command {
    Command::MoveTo {
        target: MoveTarget::Absolute(p),
        max_velocity_rad_s: None,
        max_acceleration_rad_s2: None,
    }
}

fn jog(v: f64, deadman_ms: u32) -> Command {
    Command::Jog {
        velocity_rad_s: v,
        max_acceleration_rad_s2: None,
        deadman_ms,
    }
}

fn stream(p: f64, v: f64) -> Command {
    Command::Stream {
        position_rad: p,
        velocity_rad_s: v,
        acceleration_rad_s2: 0.0,
        timeout_ms: Some(50),
    }
}

fn enabled_homed() -> Rig {
    let mut rig = rig_at(0.0);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.run(3);
    rig
}

#[test]
fn motion_needs_an_enabled_joint() {
    let mut rig = rig_at(0.0);
    let disabled = Err(RejectReason::WrongMode {
        mode: JointMode::Disabled,
    });
    assert_eq!(rig.command(0, move_to(1.0)), disabled);
    assert_eq!(rig.command(0, jog(1.0, 100)), disabled);
    assert_eq!(rig.command(0, stream(0.0, 0.0)), disabled);
    assert_eq!(rig.command(0, Command::QuickStop), disabled);
    // Quick-stop holds until re-enabled.
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::QuickStop).unwrap();
    rig.run(2);
    assert_eq!(rig.state(0).mode(), Ok(JointMode::QuickStop));
    let qs = Err(RejectReason::WrongMode {
        mode: JointMode::QuickStop,
    });
    assert_eq!(
        rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Relative(0.1),
                max_velocity_rad_s: None,
                max_acceleration_rad_s2: None
            }
        ),
        qs
    );
    rig.command(0, Command::Enable).unwrap();
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Relative(0.1),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
}

#[test]
fn absolute_moves_and_streams_need_homing_relative_moves_do_not() {
    let mut rig = rig_at(0.3);
    rig.command(0, Command::Enable).unwrap();
    assert_eq!(rig.command(0, move_to(1.0)), Err(RejectReason::NotHomed));
    assert_eq!(rig.command(0, stream(0.3, 0.0)), Err(RejectReason::NotHomed));
    assert!(rig.state(0).warnings.contains(WarningBits::NOT_HOMED));
    // Unhomed, the position counts from the first sample's motor angle within its turn.
    let start = rig.state(0).position_rad;
    assert!(
        (start - (0.3_f64 * 80.0).rem_euclid(core::f64::consts::TAU) / 80.0).abs() < 1e-4,
        "{start}"
    );
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Relative(0.5),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
    rig.run(1000);
    assert!(
        (rig.state(0).position_rad - start - 0.5).abs() < 0.005,
        "{:?}",
        rig.state(0)
    );
    let fe_before = rig.state(0).following_error_rad;
    rig.command(0, Command::SetZero { position_rad: 2.0 }).unwrap();
    rig.run(1);
    assert!((rig.state(0).position_rad - 2.0).abs() < 1e-3);
    assert!(rig.state(0).homed());
    // Re-homing does not move the joint: the setpoint shifted with the coordinates.
    assert!(
        (rig.state(0).following_error_rad - fe_before).abs() < 1e-4,
        "{:?}",
        rig.state(0)
    );
    rig.command(0, move_to(1.5)).unwrap();
}

#[test]
fn targets_and_bounds_outside_the_joints_limits_are_rejected() {
    let mut rig = enabled_homed();
    let l = JointSettings::paper_wrist("j").limits;
    assert_eq!(
        rig.command(0, move_to(11.0)),
        Err(RejectReason::OutsideLimits {
            value: 11.0,
            min: l.position_min_rad,
            max: l.position_max_rad
        })
    );
    assert_eq!(
        rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Absolute(1.0),
                max_velocity_rad_s: Some(20.0),
                max_acceleration_rad_s2: None
            }
        ),
        Err(RejectReason::LimitExceeded {
            field: CommandField::Velocity,
            value: 20.0,
            limit: l.velocity_rad_s
        })
    );
    assert_eq!(
        rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Absolute(1.0),
                max_velocity_rad_s: None,
                max_acceleration_rad_s2: Some(1e4)
            }
        ),
        Err(RejectReason::LimitExceeded {
            field: CommandField::Acceleration,
            value: 1e4,
            limit: l.acceleration_rad_s2
        })
    );
    assert!(matches!(
        rig.command(0, jog(-9.0, 100)),
        Err(RejectReason::LimitExceeded {
            field: CommandField::Velocity,
            ..
        })
    ));
    assert!(matches!(
        rig.command(0, stream(0.0, 9.0)),
        Err(RejectReason::LimitExceeded {
            field: CommandField::Velocity,
            ..
        })
    ));
    assert!(matches!(
        rig.command(0, stream(12.0, 0.0)),
        Err(RejectReason::OutsideLimits { .. })
    ));
    // A stream that starts away from the joint is a jump.
    assert!(matches!(
        rig.command(0, stream(1.0, 0.0)),
        Err(RejectReason::InvalidArgument {
            field: CommandField::Position,
            ..
        })
    ));
    // A slower move than the limits is fine.
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Absolute(1.0),
            max_velocity_rad_s: Some(2.0),
            max_acceleration_rad_s2: Some(10.0),
        },
    )
    .unwrap();
}

#[test]
fn set_zero_is_refused_while_moving_and_faults_block_everything_but_clear() {
    let mut rig = enabled_homed();
    rig.command(0, move_to(2.0)).unwrap();
    rig.run(10);
    assert_eq!(
        rig.command(0, Command::SetZero { position_rad: 0.0 }),
        Err(RejectReason::Busy)
    );
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = true;
    rig.run(20);
    let faults = rig.state(0).faults;
    assert!(!faults.is_empty());
    for cmd in [
        Command::Enable,
        Command::Disable,
        Command::QuickStop,
        move_to(0.0),
        Command::SetZero { position_rad: 0.0 },
    ] {
        assert_eq!(
            rig.command(0, cmd),
            Err(RejectReason::Faulted { faults }),
            "{cmd:?}"
        );
    }
}

#[test]
fn requests_are_validated_against_the_joint_count_and_the_wire_rules() {
    let mut rig = rig_at(0.0);
    let now = rig.now();
    let reply = rig
        .engine
        .handle_request(now, &CommandRequest::new(3, JointCommand::enable()));
    assert_eq!(
        reply.outcome(),
        Err(RejectReason::UnknownJoint {
            joint: 3,
            joint_count: 1
        })
    );
    let reply = rig
        .engine
        .handle_request(now, &CommandRequest::new(0, JointCommand::jog(1.0, 0.0, 0)));
    assert!(matches!(
        reply.outcome(),
        Err(RejectReason::InvalidArgument {
            field: CommandField::Timeout,
            ..
        })
    ));
    let reply = rig
        .engine
        .handle_request(now, &CommandRequest::new(0, JointCommand::enable()));
    assert_eq!(reply.outcome(), Ok(()));
    assert_eq!(reply.joint(), 0);
}

#[test]
fn enable_is_bumpless() {
    // The joint rests at 1.234 rad; enabling must not pull it anywhere.
    let mut rig = rig_at(1.234);
    rig.command(0, Command::SetZero { position_rad: 1.234 }).unwrap();
    rig.run(2);
    rig.command(0, Command::Enable).unwrap();
    let mut max_iq = 0.0_f64;
    let mut max_dev = 0.0_f64;
    for _ in 0..500 {
        rig.step();
        let s = rig.state(0);
        max_iq = max_iq.max(s.iq_command_a.abs());
        max_dev = max_dev.max((s.position_rad - 1.234).abs());
    }
    assert!(max_iq < 0.05, "current kick on enable: {max_iq} A");
    assert!(max_dev < 1e-3, "position moved by {max_dev} rad");
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Idle));
}

#[test]
fn jog_ramps_to_its_velocity_and_stops_when_the_deadman_expires() {
    let mut rig = enabled_homed();
    rig.command(0, jog(2.0, 200)).unwrap();
    rig.run(100);
    let s = rig.state(0);
    assert_eq!(s.motion(), Ok(MotionKind::Jog));
    assert!((s.setpoint_velocity_rad_s - 2.0).abs() < 1e-9);
    // No renewal: after 200 ms the deadman ramps to rest and holds.
    rig.run(105);
    assert!(rig.state(0).warnings.contains(WarningBits::JOG_DEADMAN));
    rig.run(100);
    let s = rig.state(0);
    assert_eq!(s.setpoint_velocity_rad_s, 0.0);
    assert_eq!(s.motion(), Ok(MotionKind::Idle));
    let held = s.setpoint_position_rad;
    rig.run(100);
    assert_eq!(rig.state(0).setpoint_position_rad, held);
}

#[test]
fn a_stream_that_stops_decelerates_to_rest_and_holds() {
    let mut rig = enabled_homed();
    // A planner ramps up to 2 rad/s at 100 rad/s², one setpoint per cycle.
    let (mut p, mut v) = (0.0_f64, 0.0_f64);
    for _ in 0..40 {
        let a = if v < 2.0 { 100.0 } else { 0.0 };
        v = (v + 0.1).min(2.0);
        p += v * 1e-3;
        rig.command(
            0,
            Command::Stream {
                position_rad: p,
                velocity_rad_s: v,
                acceleration_rad_s2: a,
                timeout_ms: Some(20),
            },
        )
        .unwrap();
        rig.step();
    }
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Stream));
    // The planner goes quiet: within 20 ms it is still extrapolated, then it ramps down.
    rig.run(25);
    assert!(rig.state(0).warnings.contains(WarningBits::STREAM_TIMEOUT));
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Stopping));
    rig.run(100);
    let s = rig.state(0);
    assert_eq!(s.motion(), Ok(MotionKind::Idle));
    assert_eq!(s.setpoint_velocity_rad_s, 0.0);
    assert!(s.faults.is_empty(), "{:?}", rig.engine.first_fault(0));
}

#[test]
fn jogging_into_a_soft_limit_stops_at_it_and_jogging_back_is_allowed() {
    let mut s = JointSettings::paper_wrist("j");
    s.limits.position_max_rad = 0.5;
    let mut rig = Rig::single(s, SimJointConfig::default(), Duration::from_millis(1)).unwrap();
    rig.run(3);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    let mut max_sp = f64::MIN;
    for k in 0..1500 {
        if k % 100 == 0 {
            // Renewals are refused once the joint is at the limit (further out is not allowed).
            let r = rig.command(0, jog(4.0, 200));
            assert!(
                r.is_ok() || rig.state(0).setpoint_position_rad >= 0.5 - 1e-9,
                "{r:?}"
            );
        }
        rig.step();
        max_sp = max_sp.max(rig.state(0).setpoint_position_rad);
    }
    let st = rig.state(0);
    assert!(max_sp <= 0.5 + 1e-12, "setpoint passed the limit: {max_sp}");
    assert!((st.setpoint_position_rad - 0.5).abs() < 0.01, "{st:?}");
    assert!(st.warnings.contains(WarningBits::AT_POSITION_LIMIT));
    assert!(st.faults.is_empty());
    // Further out is refused, back in is fine.
    assert!(matches!(
        rig.command(0, jog(1.0, 100)),
        Err(RejectReason::OutsideLimits { .. })
    ));
    rig.command(0, jog(-1.0, 100)).unwrap();
    rig.run(50);
    assert!(rig.state(0).setpoint_position_rad < 0.49);
}

#[test]
fn homing_is_restored_only_if_the_motor_angle_agrees() {
    // Joint at 0.1 rad (motor 8 rad: one turn and a bit). A record taken there restores with its offset.
    let probe = {
        let mut rig = rig_at(0.1);
        rig.command(0, Command::SetZero { position_rad: 0.7 }).unwrap();
        rig.engine.homing_record(0).unwrap()
    };
    let sim = SimJointConfig {
        initial_position_rad: 0.1,
        ..SimJointConfig::default()
    };
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        sim.clone(),
        Duration::from_millis(1),
    )
    .unwrap();
    assert!(
        rig.engine
            .restore_homing(0, probe, rtd::engine::multiturn::DEFAULT_RESTORE_TOLERANCE_COUNTS)
    );
    let report = rig.step();
    assert_eq!(report.homing_changed, 1);
    assert_eq!(rig.engine.restore_outcome(0), Some(RestoreOutcome::Restored));
    assert!(rig.state(0).homed());
    assert_eq!(rig.state(0).homing_restore(), Ok(HomingRestore::Restored));
    assert!((rig.state(0).position_rad - 0.7).abs() < 1e-3);

    // The same record, but the motor was turned by a quarter turn while the daemon was down: unhomed.
    let moved = HomingRecord {
        motor_angle_raw: probe.motor_angle_raw.wrapping_add(16384),
        ..probe
    };
    let mut rig = Rig::single(JointSettings::paper_wrist("j"), sim, Duration::from_millis(1)).unwrap();
    rig.engine
        .restore_homing(0, moved, rtd::engine::multiturn::DEFAULT_RESTORE_TOLERANCE_COUNTS);
    rig.run(2);
    assert_eq!(
        rig.engine.restore_outcome(0),
        Some(RestoreOutcome::Mismatch {
            difference_counts: 16384
        })
    );
    assert!(!rig.state(0).homed());
    // The reason reaches the state a tool reads (`jog status`), not only the log.
    assert_eq!(rig.state(0).homing_restore(), Ok(HomingRestore::AngleMismatch));
    rig.command(0, Command::Enable).unwrap();
    assert_eq!(rig.command(0, move_to(0.0)), Err(RejectReason::NotHomed));
}

#[test]
fn two_buses_three_joints_run_in_one_cycle() {
    use rtd::engine::EngineSettings;
    let mut joints = Vec::new();
    let mut sims = vec![Vec::new(), Vec::new()];
    for j in 0..3u8 {
        let bus = usize::from(j % 2);
        let index = u8::try_from(sims[bus].len()).unwrap();
        let sim = SimJointConfig::default().for_index(index).unwrap();
        let mut s = JointSettings::paper_wrist(&format!("j{j}"));
        s.bus = bus;
        s.resolver_node = sim.resolver_node;
        s.motor_node = sim.motor_node;
        joints.push(s);
        sims[bus].push(sim);
    }
    let settings = EngineSettings {
        period: Duration::from_millis(1),
        rx_window: Duration::from_micros(500),
        joints,
        overrun_budget: rtd::engine::OverrunBudget::DEFAULT,
    };
    let mut rig = Rig::new(&settings, sims).unwrap();
    rig.run(3);
    for j in 0..3 {
        rig.command(j, Command::Enable).unwrap();
        rig.command(j, Command::SetZero { position_rad: 0.0 }).unwrap();
        rig.command(j, move_to(0.5 * (j as f64 + 1.0))).unwrap();
    }
    let mut missed = 0;
    for _ in 0..1500 {
        missed += rig.step().missed_frames;
    }
    assert_eq!(missed, 0);
    for j in 0..3 {
        let s = rig.state(j);
        assert!(
            (s.position_rad - 0.5 * (j as f64 + 1.0)).abs() < 0.005,
            "joint {j}: {s:?}"
        );
        assert!(s.faults.is_empty());
        assert_eq!(s.seq, rig.state(0).seq);
    }
    assert_eq!(rig.engine.bus_count(), 2);
    assert!(rig.engine.bus_counters(1).unwrap().tx_frames > 1500);
}

#[test]
fn frames_after_the_receive_window_are_counted_late_and_still_used() {
    // Replies 0.7 ms after the SYNC miss the 0.5 ms window: each is missed in its cycle and drained, late, at
    // the start of the next one, where it still refreshes the feedback (well inside the 10 ms timeout).
    let sim = SimJointConfig {
        reply_latency_ns: 700_000,
        ..SimJointConfig::default()
    };
    let mut rig = Rig::single(JointSettings::paper_wrist("j"), sim, Duration::from_millis(1)).unwrap();
    rig.run(5);
    rig.command(0, Command::Enable).unwrap();
    rig.run(200);
    let c = rig.engine.joint_counters(0).unwrap();
    assert!(c.late >= 400, "{c:?}");
    assert!(c.missed >= 400, "{c:?}");
    let s = rig.state(0);
    assert!(s.faults.is_empty(), "{:?}", rig.engine.first_fault(0));
    assert_eq!(s.mode(), Ok(JointMode::Enabled));
    assert!(s.warnings.contains(WarningBits::FRAME_LATE));
}

#[test]
fn shutdown_commands_zero_current_and_disable() {
    let mut rig = enabled_homed();
    rig.command(0, move_to(2.0)).unwrap();
    rig.run(100);
    assert!(rig.buses[0].last_command(2).unwrap().enable);
    let now = rig.now();
    rig.engine.shutdown(now, &mut rig.buses);
    let cmd = rig.buses[0].last_command(2).unwrap();
    assert!(!cmd.enable);
    assert_eq!(cmd.iq_a, 0.0);
}

#[test]
fn the_homing_record_is_reported_again_when_the_joint_rests_on_another_turn() {
    let mut rig = rig_at(0.0);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    assert_eq!(rig.step().homing_changed, 1, "set-zero is reported");
    let first = rig.engine.homing_record(0).unwrap();
    // 1 rad at the joint is 80 rad (12.7 turns) at the motor.
    rig.command(0, move_to(1.0)).unwrap();
    let mut reports = Vec::new();
    for k in 0..1500 {
        if rig.step().homing_changed != 0 {
            reports.push(k);
        }
    }
    assert_eq!(reports.len(), 1, "once, when the move ended: {reports:?}");
    let now = rig.engine.homing_record(0).unwrap();
    assert_eq!(now.offset_rad, first.offset_rad);
    assert_eq!(
        now.turns,
        (1.0_f64 * 80.0 / core::f64::consts::TAU).floor() as i64
    );
}

#[test]
fn enable_and_set_zero_without_a_position_say_so_not_busy() {
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        SimJointConfig::default(),
        Duration::from_millis(1),
    )
    .unwrap();
    // No cycle has run: no resolver sample, no position.
    assert_eq!(rig.command(0, Command::Enable), Err(RejectReason::NoPosition));
    assert_eq!(
        rig.command(0, Command::SetZero { position_rad: 0.0 }),
        Err(RejectReason::NoPosition)
    );
}

/// Issue 14's soak: 24 of its 32 unattributed following-error faults came 2–10 cycles after the soak cleared a
/// fault and re-enabled a joint that was still coasting at full speed. Enable must catch a moving joint: the
/// reference starts at the measured position *and velocity* and brakes to rest at the acceleration limit, instead
/// of holding the position the joint passed at enable (which trips the following error within a few cycles), and
/// the disturbance observer starts at that velocity (started at rest, it kicked −4.9 A 0.2 s after the joint had
/// come to rest).
#[test]
fn enable_catches_a_coasting_joint_and_brakes_it_to_rest() {
    // The paper's wrist with its defaults, the disturbance observer on.
    let mut rig = enabled_homed();
    rig.command(0, jog(8.0, 2000)).unwrap();
    rig.run(300);
    assert!(rig.state(0).velocity_rad_s > 7.5, "{:?}", rig.state(0));
    rig.command(0, Command::Disable).unwrap();
    rig.run(5);
    let coasting = rig.state(0).velocity_rad_s;
    assert!(coasting > 6.0, "the joint coasts after disable: {coasting} rad/s");
    rig.command(0, Command::Enable).unwrap();
    let mut max_error = 0.0_f64;
    for _ in 0..600 {
        rig.step();
        let s = rig.state(0);
        assert!(
            s.faults.is_empty(),
            "enable at {coasting} rad/s latched {:?}: {s:?}",
            s.faults
        );
        max_error = max_error.max(s.following_error_rad.abs());
    }
    let s = rig.state(0);
    assert_eq!(s.mode(), Ok(JointMode::Enabled));
    assert_eq!(s.motion(), Ok(MotionKind::Idle), "{s:?}");
    assert!(s.velocity_rad_s.abs() < 0.05, "at rest: {s:?}");
    assert!(max_error < 0.05, "following error while braking: {max_error} rad");
}

/// Found by the `engine_commands` fuzz target (`fuzz/corpus/engine_commands/regress-enable-catch-beyond-velocity-
/// limit`): a joint enabled while it coasts faster than its velocity limit started its reference at that
/// velocity, beyond the limit. The reference now starts at the limit and the joint is pulled back to it at
/// once, then braked to rest.
#[test]
fn enable_on_a_joint_coasting_beyond_the_velocity_limit_keeps_the_reference_within_it() {
    let mut rig = enabled_homed();
    let limit = JointSettings::paper_wrist("j").limits.velocity_rad_s;
    rig.command(0, Command::Disable).unwrap();
    rig.run(5);
    // Driven from outside (a load on the disabled joint) past the limit.
    rig.sim(0).unwrap().joints_mut()[0].set_disturbance(rtd_model::DisturbanceTorques {
        load_nm: -2.0,
        ..rtd_model::DisturbanceTorques::default()
    });
    let mut cycles = 0;
    while rig.state(0).velocity_rad_s < 1.2 * limit {
        rig.step();
        cycles += 1;
        assert!(
            cycles < 5000,
            "the load did not spin the joint up: {:?}",
            rig.state(0)
        );
    }
    rig.sim(0).unwrap().joints_mut()[0].set_disturbance(rtd_model::DisturbanceTorques::default());
    let coasting = rig.state(0).velocity_rad_s;
    rig.command(0, Command::Enable).unwrap();
    for _ in 0..1500 {
        rig.step();
        let s = rig.state(0);
        assert!(
            s.setpoint_velocity_rad_s.abs() <= limit,
            "enabled at {coasting} rad/s: reference {} rad/s beyond the {limit} rad/s limit",
            s.setpoint_velocity_rad_s
        );
        assert!(
            s.faults.is_empty(),
            "enable at {coasting} rad/s latched {}: {s:?}",
            s.faults
        );
    }
    let s = rig.state(0);
    assert_eq!(s.motion(), Ok(MotionKind::Idle), "{s:?}");
    assert!(s.velocity_rad_s.abs() < 0.05, "at rest: {s:?}");
}
