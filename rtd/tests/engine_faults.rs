//! Fault injection: every fault the engine detects is latched, zero current and a disable command go out in
//! the cycle that detects it, the fault survives until an explicit clear, and the clear works once the cause
//! is gone. Deterministic: SimBus + ManualClock through `rtd::rig::Rig`.

mod rig_support;

use core::time::Duration;

use rtd::engine::{JointSettings, safety::Fault};
use rtd::rig::Rig;
use rtd_can::bus::BusErrorEvent;
use rtd_can::protocol::{MotorFaults, ResolverFaults};
use rtd_ipc_types::{Command, FaultBits, JointMode, MoveTarget, RejectReason, WarningBits};
use rtd_joint_sim::SimJointConfig;
use rtd_model::DisturbanceTorques;

const MOTOR_NODE: u8 = 2;

fn rig_with(settings: JointSettings) -> Rig {
    let mut rig = Rig::single(settings, SimJointConfig::default(), Duration::from_millis(1)).unwrap();
    rig.run(3);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.run(3);
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Enabled));
    assert!(rig.state(0).faults.is_empty());
    rig
}

fn rig() -> Rig {
    rig_with(JointSettings::paper_wrist("j"))
}

/// Step until `bit` latches (at most `max` cycles); then check the reaction of that very cycle.
fn expect_fault(rig: &mut Rig, bit: FaultBits, max: usize) {
    for _ in 0..max {
        rig.step();
        let s = rig.state(0);
        if s.faults.contains(bit) {
            assert_eq!(s.mode(), Ok(JointMode::Fault), "{bit}: mode");
            assert_eq!(s.iq_command_a, 0.0, "{bit}: current in the detecting cycle");
            // The command frame of the same cycle (if the bus took one) disables the board at zero current.
            if let Some(cmd) = rig.buses[0].last_command(MOTOR_NODE)
                && !rig.buses[0].refuse_tx
                && !rig.buses[0].sim.is_bus_off()
            {
                assert!(!cmd.enable, "{bit}: command still enables the board");
                assert_eq!(cmd.iq_a, 0.0, "{bit}: commanded current");
            }
            // Latched: it stays over further cycles, and motion is refused.
            rig.run(20);
            assert!(rig.state(0).faults.contains(bit), "{bit}: not latched");
            assert_eq!(rig.state(0).mode(), Ok(JointMode::Fault));
            assert!(matches!(
                rig.command(0, Command::Enable),
                Err(RejectReason::Faulted { .. })
            ));
            return;
        }
    }
    panic!(
        "{bit} did not latch within {max} cycles; state {:?}",
        rig.state(0)
    );
}

/// Clear (after the cause is gone and the joint, which coasts with zero current, came to rest) and check
/// the joint is usable again.
fn expect_clear(rig: &mut Rig) {
    rig.run(5);
    for _ in 0..20_000 {
        if rig.state(0).velocity_rad_s.abs() < 0.05 {
            break;
        }
        rig.step();
    }
    rig.command(0, Command::ClearFaults).unwrap();
    rig.run(10);
    let s = rig.state(0);
    assert!(s.faults.is_empty(), "faults after clear: {}", s.faults);
    assert_eq!(s.mode(), Ok(JointMode::Disabled));
    rig.command(0, Command::Enable).unwrap();
    rig.run(10);
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Enabled));
    assert!(rig.state(0).faults.is_empty());
}

#[test]
fn resolver_frames_missing_past_the_timeout() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = true;
    // Not before the 10 ms timeout.
    rig.run(9);
    assert!(rig.state(0).faults.is_empty());
    expect_fault(&mut rig, FaultBits::RESOLVER_FEEDBACK_LOST, 5);
    // While the cause persists a clear is refused with the reason.
    assert!(
        matches!(rig.command(0, Command::ClearFaults), Err(RejectReason::Faulted { faults })
        if faults.contains(FaultBits::RESOLVER_FEEDBACK_LOST))
    );
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = false;
    expect_clear(&mut rig);
}

#[test]
fn motor_status_missing_past_the_timeout() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().motor_silent = true;
    expect_fault(&mut rig, FaultBits::MOTOR_STATUS_LOST, 15);
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().motor_silent = false;
    expect_clear(&mut rig);
}

#[test]
fn resolver_board_fault_register() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0]
        .faults_mut()
        .resolver_fault_bits = ResolverFaults::LOS.bits();
    expect_fault(&mut rig, FaultBits::RESOLVER_BOARD_FAULT, 2);
    assert_eq!(
        rig.engine.first_fault(0),
        Some(Fault::ResolverBoard {
            register: ResolverFaults::LOS.bits()
        })
    );
    rig.sim(0).unwrap().joints_mut()[0]
        .faults_mut()
        .resolver_fault_bits = 0;
    expect_clear(&mut rig);
}

#[test]
fn resolver_velocity_over_range_alone_does_not_latch() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0]
        .faults_mut()
        .resolver_fault_bits = ResolverFaults::VELOCITY_OVERRANGE.bits();
    rig.run(50);
    assert!(rig.state(0).faults.is_empty());
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Enabled));
}

#[test]
fn motor_board_fault_bits() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().motor_fault_bits = MotorFaults::OVER_TEMPERATURE.bits();
    expect_fault(&mut rig, FaultBits::MOTOR_BOARD_FAULT, 3);
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().motor_fault_bits = 0;
    expect_clear(&mut rig);
}

#[test]
fn following_error_above_the_threshold() {
    // K_r alone: the disturbance observer (on by default) holds this load (tests/engine_observer.rs).
    let mut s = JointSettings::paper_wrist("j");
    s.observer.enabled = false;
    let mut rig = rig_with(s);
    // A steady load of 0.1 N·m (0.76 A worth): K_r's gain between its slow pole and ~1 rad/s is small, so the
    // joint is dragged away from its setpoint (see docs/robustness.md).
    rig.sim(0).unwrap().joints_mut()[0].set_disturbance(DisturbanceTorques {
        load_nm: 0.1,
        ..DisturbanceTorques::default()
    });
    expect_fault(&mut rig, FaultBits::FOLLOWING_ERROR, 500);
    assert!(
        matches!(rig.engine.first_fault(0), Some(Fault::FollowingError { error_rad, threshold_rad })
        if error_rad.abs() > threshold_rad)
    );
    rig.sim(0).unwrap().joints_mut()[0].set_disturbance(DisturbanceTorques::default());
    expect_clear(&mut rig);
}

#[test]
fn soft_position_limit_crossed() {
    let mut s = JointSettings::paper_wrist("j");
    s.limits.position_min_rad = -0.2;
    s.limits.position_max_rad = 0.2;
    // K_r alone, so that the load below drags the joint (the observer, on by default, would hold it).
    s.observer.enabled = false;
    let mut rig = rig_with(s);
    // Hold near the lower limit, then drag the joint out with a load (it pulls toward negative positions).
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Absolute(-0.19),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
    rig.run(1000);
    assert!(
        (rig.state(0).position_rad + 0.19).abs() < 0.005,
        "{:?}",
        rig.state(0)
    );
    rig.sim(0).unwrap().joints_mut()[0].set_disturbance(DisturbanceTorques {
        load_nm: 0.1,
        ..DisturbanceTorques::default()
    });
    expect_fault(&mut rig, FaultBits::POSITION_LIMIT, 2000);
    assert!(
        matches!(rig.engine.first_fault(0), Some(Fault::PositionLimit { limit_rad, .. }) if limit_rad == -0.2)
    );
    rig.sim(0).unwrap().joints_mut()[0].set_disturbance(DisturbanceTorques::default());
    // Cleared outside the limits, the joint can be enabled and jogged back in; jogging further out is refused.
    expect_clear(&mut rig);
    let p = rig.state(0).position_rad;
    let dir = p.signum();
    assert!(p.abs() > 0.2, "{p}");
    assert!(matches!(
        rig.command(
            0,
            Command::Jog {
                velocity_rad_s: dir * 0.5,
                max_acceleration_rad_s2: None,
                deadman_ms: 100
            }
        ),
        Err(RejectReason::OutsideLimits { .. })
    ));
    // Jog back in, renewing the deadman as a jog client does.
    for k in 0..20_000 {
        if k % 100 == 0 {
            let jog = Command::Jog {
                velocity_rad_s: -dir * 2.0,
                max_acceleration_rad_s2: None,
                deadman_ms: 200,
            };
            rig.command(0, jog).unwrap();
        }
        rig.step();
        if rig.state(0).position_rad.abs() < 0.15 {
            break;
        }
    }
    assert!(rig.state(0).position_rad.abs() < 0.15, "{:?}", rig.state(0));
    assert!(rig.state(0).faults.is_empty());
}

#[test]
fn current_saturated_too_long() {
    // A 0.5 A limit cannot give the profile's 200 rad/s² (about 1.2 A): the move saturates the current.
    let mut s = JointSettings::paper_wrist("j");
    s.limits.current_a = 0.5;
    s.following_error.floor_rad = 100.0;
    s.saturation_timeout = Duration::from_millis(20);
    let mut rig = rig_with(s);
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Absolute(1.0),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
    expect_fault(&mut rig, FaultBits::CURRENT_SATURATION, 100);
    assert!(
        matches!(rig.engine.first_fault(0), Some(Fault::CurrentSaturation { saturated_ns }) if saturated_ns > 20_000_000)
    );
    expect_clear(&mut rig);
}

#[test]
fn non_finite_controller_output() {
    // A feedforward model that passes startup validation (a and b are finite and > 0, if subnormal) but whose
    // per-acceleration gain 1/b overflows to infinity: at rest (acc = 0) the feedforward is inf·0 = NaN.
    // (J = 1e308 makes b = 0, which the engine already refuses at startup.)
    let mut s = JointSettings::paper_wrist("j");
    s.model.inertia_kgm2 = 1e306;
    let mut rig = Rig::single(s, SimJointConfig::default(), Duration::from_millis(1)).unwrap();
    rig.run(3);
    rig.command(0, Command::Enable).unwrap();
    expect_fault(&mut rig, FaultBits::NON_FINITE, 3);
    assert!(matches!(rig.engine.first_fault(0), Some(Fault::NonFinite { .. })));
    // The model is still broken, but the fault is a latch: clear works, and the next enable trips it again.
    rig.command(0, Command::ClearFaults).unwrap();
    rig.run(2);
    assert!(rig.state(0).faults.is_empty());
    rig.command(0, Command::Enable).unwrap();
    expect_fault(&mut rig, FaultBits::NON_FINITE, 3);
}

#[test]
fn non_finite_arguments_are_rejected_before_they_reach_the_loop() {
    let mut rig = rig();
    for cmd in [
        Command::Jog {
            velocity_rad_s: f64::NAN,
            max_acceleration_rad_s2: None,
            deadman_ms: 100,
        },
        Command::MoveTo {
            target: MoveTarget::Relative(f64::INFINITY),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
        Command::SetZero {
            position_rad: f64::NAN,
        },
    ] {
        assert!(
            matches!(rig.command(0, cmd), Err(RejectReason::InvalidArgument { .. })),
            "{cmd:?}"
        );
    }
    rig.run(10);
    assert!(rig.state(0).faults.is_empty());
}

#[test]
fn bus_off() {
    let mut rig = rig();
    rig.sim(0).unwrap().set_bus_off(true);
    expect_fault(&mut rig, FaultBits::BUS_OFF, 2);
    assert!(matches!(
        rig.command(0, Command::ClearFaults),
        Err(RejectReason::Faulted { .. })
    ));
    rig.sim(0).unwrap().set_bus_off(false);
    expect_clear(&mut rig);
    assert_eq!(rig.engine.bus_counters(0).unwrap().bus_off_events, 1);
}

#[test]
fn error_passive() {
    let mut rig = rig();
    rig.sim(0).unwrap().inject_error(BusErrorEvent::ErrorPassive);
    expect_fault(&mut rig, FaultBits::ERROR_PASSIVE, 2);
    assert!(matches!(
        rig.command(0, Command::ClearFaults),
        Err(RejectReason::Faulted { .. })
    ));
    rig.sim(0).unwrap().inject_error(BusErrorEvent::ErrorActive);
    expect_clear(&mut rig);
}

#[test]
fn command_frames_refused_by_the_bus() {
    let mut rig = rig();
    rig.buses[0].refuse_tx = true;
    // Without commands the board's 20 ms watchdog would stop the joint too; the engine notices first.
    expect_fault(&mut rig, FaultBits::TX_FAILED, 30);
    rig.buses[0].refuse_tx = false;
    expect_clear(&mut rig);
}

#[test]
fn corrupted_and_dropped_frames_are_counted_not_trusted() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().corrupt_every_nth = 7;
    rig.run(200);
    let c = rig.engine.joint_counters(0).unwrap();
    assert!(c.crc_errors > 20, "{c:?}");
    assert!(
        c.missed > 0,
        "a corrupted resolver or status frame is a missed frame: {c:?}"
    );
    assert!(
        rig.state(0).faults.is_empty(),
        "isolated bad frames stay below the timeout"
    );
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().corrupt_every_nth = 0;
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().drop_every_nth = 5;
    rig.run(200);
    let d = rig.engine.joint_counters(0).unwrap();
    assert!(d.missed > c.missed + 50, "{d:?}");
    assert!(
        d.counter_errors > c.counter_errors,
        "a dropped frame skips the rolling counter: {d:?}"
    );
}

#[test]
fn a_high_crc_error_rate_latches_frame_errors() {
    let mut rig = rig();
    // One frame in three fails its CRC: above the 25 % the frame-error score tolerates.
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().corrupt_every_nth = 3;
    expect_fault(&mut rig, FaultBits::FRAME_ERRORS, 500);
    assert!(
        matches!(rig.engine.first_fault(0), Some(Fault::FrameErrors { score }) if score >= 48),
        "{:?}",
        rig.engine.first_fault(0)
    );
    // While the bus still corrupts frames the condition is present and a clear is refused.
    rig.run(5);
    assert!(matches!(
        rig.command(0, Command::ClearFaults),
        Err(RejectReason::Faulted { .. })
    ));
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().corrupt_every_nth = 0;
    // The score drains one per good frame (two or three a cycle), so the condition is gone within ~50 cycles.
    rig.run(60);
    expect_clear(&mut rig);
}

#[test]
fn sparse_crc_errors_warn_without_a_fault() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().corrupt_every_nth = 20;
    let mut warned = false;
    for _ in 0..2000 {
        rig.step();
        warned |= rig.state(0).warnings.contains(WarningBits::FRAME_ERRORS);
    }
    assert!(warned, "CRC errors never showed as a warning");
    assert!(rig.state(0).faults.is_empty(), "{}", rig.state(0).faults);
}

#[test]
fn the_motor_boards_watchdog_expiring_latches_watchdog() {
    // The board reports that its command watchdog expired (the daemon's commands stopped reaching it, e.g. a
    // receive-only fault on the board's side): the joint shows `watchdog`, not only `motor-board-fault`.
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().motor_fault_bits = MotorFaults::WATCHDOG_EXPIRED.bits();
    expect_fault(&mut rig, FaultBits::WATCHDOG, 3);
    assert!(rig.state(0).faults.contains(FaultBits::MOTOR_BOARD_FAULT));
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().motor_fault_bits = 0;
    expect_clear(&mut rig);
}

#[test]
fn a_motor_board_that_does_not_enable_latches_a_state_mismatch() {
    let mut rig = rig_support::wrist();
    rig.sim(0).unwrap().joints_mut()[0]
        .faults_mut()
        .motor_ignores_enable = true;
    rig.command(0, Command::Enable).unwrap();
    expect_fault(&mut rig, FaultBits::MOTOR_STATE_MISMATCH, 30);
    assert!(
        matches!(
            rig.engine.first_fault(0),
            Some(Fault::MotorStateMismatch {
                commanded_enable: true,
                reported_state: 0,
                for_ns,
            }) if for_ns > 10_000_000
        ),
        "{:?}",
        rig.engine.first_fault(0)
    );
    rig.sim(0).unwrap().joints_mut()[0]
        .faults_mut()
        .motor_ignores_enable = false;
    expect_clear(&mut rig);
}

#[test]
fn a_motor_board_that_stays_enabled_after_disable_latches_a_state_mismatch() {
    let mut rig = rig();
    rig.sim(0).unwrap().joints_mut()[0]
        .faults_mut()
        .motor_ignores_disable = true;
    rig.command(0, Command::Disable).unwrap();
    expect_fault(&mut rig, FaultBits::MOTOR_STATE_MISMATCH, 30);
    assert!(matches!(
        rig.engine.first_fault(0),
        Some(Fault::MotorStateMismatch {
            commanded_enable: false,
            reported_state: 1,
            ..
        })
    ));
    rig.sim(0).unwrap().joints_mut()[0]
        .faults_mut()
        .motor_ignores_disable = false;
    expect_clear(&mut rig);
}

#[test]
fn a_bus_voltage_outside_its_range_warns_without_a_fault() {
    let sim = SimJointConfig {
        vbus_v: 30.0,
        ..SimJointConfig::default()
    };
    let mut rig = Rig::single(JointSettings::paper_wrist("j"), sim, Duration::from_millis(1)).unwrap();
    // A health frame comes every 8th cycle.
    rig.run(20);
    let s = rig.state(0);
    assert!(s.warnings.contains(WarningBits::BUS_VOLTAGE), "{}", s.warnings);
    assert!(s.faults.is_empty());
    // The nominal 48 V does not warn.
    let mut ok = rig_with(JointSettings::paper_wrist("j"));
    ok.run(20);
    assert!(!ok.state(0).warnings.contains(WarningBits::BUS_VOLTAGE));
}

/// Two engines on one bus: every frame engine B sends (its SYNC and its commands to the same motor node) is
/// delivered to engine A's bus, as a shared CAN bus would. A latches `foreign-master` with zero current in the
/// detecting cycle; the clear is refused while B keeps sending and accepted once B has been quiet for the hold.
#[test]
fn a_second_master_on_the_bus_latches_foreign_master_until_it_is_gone() {
    use rtd_can::CanFrame;
    use rtd_can::bus::{BusError, BusEvent, CanBus};

    /// B's bus: keeps what B sends, receives nothing.
    #[derive(Default)]
    struct Capture(Vec<CanFrame>);
    impl CanBus for Capture {
        fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
            self.0.push(*frame);
            Ok(())
        }
        fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
            Ok(None)
        }
        fn wait_rx(&mut self, _: Duration) -> Result<bool, BusError> {
            Ok(false)
        }
        fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
            None
        }
        fn name(&self) -> &str {
            "capture"
        }
    }

    let mut a = rig();
    // A alone: its own frames never come back, nothing foreign after many cycles.
    a.run(200);
    assert!(a.state(0).faults.is_empty(), "{}", a.state(0).faults);
    let b_settings = rtd::engine::EngineSettings {
        joints: vec![JointSettings::paper_wrist("j")],
        ..rtd::engine::EngineSettings::paper_sim()
    };
    let mut b = rtd::engine::Engine::new(&b_settings.validate().unwrap());
    let mut b_bus = [Capture::default()];
    let mut b_states = [rtd_ipc_types::JointState::ZERO];
    let mut b_cycle = |a: &mut Rig| {
        b.cycle(a.now(), &mut b_bus, &mut b_states);
        a.buses[0].inject_rx.extend(b_bus[0].0.drain(..));
    };
    b_cycle(&mut a);
    assert!(
        a.buses[0].inject_rx.iter().any(|f| f.id() == 0x080),
        "B sends SYNC"
    );
    expect_fault(&mut a, FaultBits::FOREIGN_MASTER, 2);
    assert!(matches!(
        a.engine.first_fault(0),
        Some(Fault::ForeignMaster { id: 0x080 })
    ));
    // B keeps running: the clear is refused with the reason.
    for _ in 0..50 {
        b_cycle(&mut a);
        a.step();
    }
    assert!(matches!(
        a.command(0, Command::ClearFaults),
        Err(RejectReason::Faulted { faults }) if faults.contains(FaultBits::FOREIGN_MASTER)
    ));
    // Only B's command to A's motor node, no SYNC: the fault latches again, named by the command's id.
    a.run(300);
    a.command(0, Command::ClearFaults).unwrap();
    a.run(3);
    assert!(a.state(0).faults.is_empty());
    b_cycle(&mut a);
    a.buses[0].inject_rx.retain(|f| f.id() != 0x080);
    assert!(!a.buses[0].inject_rx.is_empty(), "B commands its motor board");
    a.step();
    assert!(a.state(0).faults.contains(FaultBits::FOREIGN_MASTER));
    assert_eq!(a.state(0).iq_command_a, 0.0);
    assert!(matches!(
        a.engine.first_fault(0),
        Some(Fault::ForeignMaster { id }) if id == 0x200 + u16::from(MOTOR_NODE)
    ));
    // B stops: after the hold the clear is accepted and the joint is usable again.
    let hold_cycles = (rtd::engine::FOREIGN_MASTER_HOLD.0 / 1_000_000) as usize;
    a.run(hold_cycles + 2);
    expect_clear(&mut a);
}
