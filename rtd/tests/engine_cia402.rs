//! The engine's CiA 402 joint against a simulated drive (`cia402_support`): the power state machine walked by
//! enable, the paper's 3π/2 move in CST meeting the paper's goal, CSP, and each drive fault injected: it latches,
//! the RPDO of the detecting cycle carries zero torque and `disable voltage`, and so does every RPDO until the clear.

mod cia402_support;

use core::time::Duration;

use cia402_support::{DriveBus, TestDrive};
use rtd::engine::safety::Fault;
use rtd::engine::{Cia402Mode, Cia402Settings, DriveSettings, Engine, EngineSettings, JointSettings};
use rtd::rig::{self, PAPER_MOVE_RAD};
use rtd_canopen::cia402::{Command as Cw, State as PowerState};
use rtd_ipc_types::{Command, FaultBits, JointMode, JointState, MoveTarget, RejectReason};
use rtd_time::Nanos;

const PERIOD: Duration = Duration::from_millis(1);
const NODE: u8 = 5;

struct DriveRig {
    engine: Engine,
    buses: Vec<DriveBus>,
    states: Vec<JointState>,
    now: Nanos,
}

impl DriveRig {
    fn new(drive: Cia402Settings) -> Self {
        let mut joint = JointSettings::paper_wrist("drive");
        joint.resolver_node = drive.node;
        joint.motor_node = drive.node;
        joint.drive = DriveSettings::Cia402(drive);
        let settings = EngineSettings {
            joints: vec![joint],
            ..EngineSettings::paper_sim()
        };
        let now = Nanos::from_secs(1);
        Self {
            engine: Engine::new(&settings.validate().unwrap()),
            buses: vec![DriveBus {
                drive: TestDrive::new(drive),
                now,
            }],
            states: vec![JointState::ZERO],
            now,
        }
    }

    fn drive(&mut self) -> &mut TestDrive {
        &mut self.buses[0].drive
    }

    fn step(&mut self) {
        self.buses[0].now = self.now;
        self.engine.cycle(self.now, &mut self.buses, &mut self.states);
        self.now = self.now.saturating_add_duration(PERIOD);
    }

    fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }

    fn command(&mut self, c: Command) -> Result<(), RejectReason> {
        self.engine.handle_command(self.now, 0, &c)
    }

    fn state(&self) -> JointState {
        self.states[0]
    }

    /// The last RPDO's controlword and target.
    fn last_rpdo(&mut self) -> (u16, i32) {
        *self.drive().rpdos.last().unwrap()
    }

    /// Booted, enabled (the drive in operation enabled), homed at 0.
    fn enabled(drive: Cia402Settings) -> Self {
        let mut r = Self::new(drive);
        r.run(5);
        r.command(Command::Enable).unwrap();
        r.command(Command::SetZero { position_rad: 0.0 }).unwrap();
        r.run(10);
        assert_eq!(r.drive().state(), PowerState::OperationEnabled);
        r
    }
}

#[test]
fn enable_walks_shutdown_switch_on_enable_operation_and_disable_disables_voltage() {
    let mut r = DriveRig::new(Cia402Settings::cst(NODE));
    r.run(5);
    assert_eq!(r.drive().state(), PowerState::SwitchOnDisabled, "disabled");
    let off = Cw::DisableVoltage.word();
    assert!(r.drive().rpdos.iter().all(|&(cw, t)| cw == off && t == 0));
    r.command(Command::Enable).unwrap();
    let before = r.drive().rpdos.len();
    r.run(4);
    let words: Vec<u16> = r.drive().rpdos[before..].iter().map(|&(cw, _)| cw).collect();
    let [shutdown, switch_on, enable] = [Cw::Shutdown, Cw::SwitchOn, Cw::EnableOperation].map(Cw::word);
    assert_eq!(words, [shutdown, switch_on, enable, enable]);
    assert_eq!(r.drive().state(), PowerState::OperationEnabled);
    assert_eq!(r.state().mode(), Ok(JointMode::Enabled));
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
    r.command(Command::Disable).unwrap();
    r.step();
    assert_eq!(r.last_rpdo(), (off, 0));
    r.step();
    assert_eq!(r.drive().state(), PowerState::SwitchOnDisabled);
}

/// A drive that takes 6 cycles per transition after the first needs 13 ms from enable to operation enabled: within the enable
/// timeout (100 ms). With the feedback timeout (10 ms) as the bound, as before, it latched `drive-state`: the
/// daemon test's joint at 500 Hz did (a synchronous RPDO takes two cycles per transition).
#[test]
fn a_slow_drive_is_given_the_enable_timeout_to_reach_operation_enabled() {
    let mut r = DriveRig::new(Cia402Settings::cst(NODE));
    r.drive().transition_lag = 5;
    r.run(20);
    r.command(Command::Enable).unwrap();
    let mut cycles = 0;
    while r.drive().state() != PowerState::OperationEnabled {
        r.step();
        cycles += 1;
        assert!(
            r.state().faults.is_empty(),
            "after {cycles} cycles: {}",
            r.state().faults
        );
        assert!(cycles < 50, "not enabled");
    }
    assert!(cycles >= 13, "{cycles}");
    r.run(20);
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
    // A drive that never gets there latches once the timeout has passed.
    let mut r = DriveRig::new(Cia402Settings::cst(NODE));
    r.drive().transition_lag = 1000;
    r.run(20);
    r.command(Command::Enable).unwrap();
    r.run(99);
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
    r.run(3);
    assert!(
        r.state().faults.contains(FaultBits::DRIVE_STATE),
        "{}",
        r.state().faults
    );
}

/// The paper's experiment through the drive: enable, home at 0, move 3π/2, 3 s.
fn paper_move(mode: Cia402Mode) -> (f64, Option<f64>, FaultBits, f64) {
    let mut r = DriveRig::enabled(Cia402Settings {
        mode,
        ..Cia402Settings::cst(NODE)
    });
    let start = r.state().position_rad;
    r.command(Command::MoveTo {
        target: MoveTarget::Absolute(PAPER_MOVE_RAD),
        max_velocity_rad_s: None,
        max_acceleration_rad_s2: None,
    })
    .unwrap();
    let t0 = r.now;
    let mut samples = Vec::new();
    let mut faults = FaultBits::empty();
    let mut max_torque = 0_i32;
    for _ in 0..3000 {
        let t = r.now.saturating_sub(t0).as_secs_f64();
        r.step();
        samples.push((t, r.state().position_rad));
        faults.insert(r.state().faults);
        max_torque = max_torque.max(r.last_rpdo().1.abs());
    }
    let (overshoot, settling) = rig::analyse(&samples, start, PAPER_MOVE_RAD);
    (overshoot, settling, faults, f64::from(max_torque))
}

#[test]
fn the_papers_move_through_a_cst_drive_meets_the_papers_goal() {
    let (overshoot_pct, settling_s, faults, max_permille) = paper_move(Cia402Mode::Cst);
    println!(
        "CST: overshoot {overshoot_pct:.3} %, settling {settling_s:?} s, peak target torque {max_permille} per mille"
    );
    assert!(faults.is_empty(), "{faults}");
    assert!(overshoot_pct <= 0.5, "overshoot {overshoot_pct:.3} %");
    assert!(settling_s.is_some_and(|t| t <= 0.76), "settling {settling_s:?}");
    // The loop's current reached the drive as torque (10 A limit = 2640 per mille of 0.5 N·m).
    assert!(max_permille > 100.0 && max_permille <= 2640.0, "{max_permille}");
}

#[test]
fn the_papers_move_through_a_csp_drive_follows_the_reference() {
    let (overshoot_pct, settling_s, faults, _) = paper_move(Cia402Mode::Csp);
    println!("CSP: overshoot {overshoot_pct:.3} %, settling {settling_s:?} s");
    assert!(faults.is_empty(), "{faults}");
    assert!(overshoot_pct <= 0.5, "overshoot {overshoot_pct:.3} %");
    assert!(settling_s.is_some_and(|t| t <= 0.76), "settling {settling_s:?}");
}

/// `inject` once on an enabled joint moving at constant torque; the fault `bit` latches in the cycle that sees it,
/// with zero torque and shutdown in that cycle's RPDO and every one after until the clear; enable is refused;
/// once `heal` has removed the cause, clear and enable bring the drive back to operation enabled.
fn latches_with_zero_torque(
    bit: FaultBits,
    inject: impl FnOnce(&mut DriveRig),
    heal: impl FnOnce(&mut DriveRig),
) -> Fault {
    let mut r = DriveRig::enabled(Cia402Settings::cst(NODE));
    r.command(Command::MoveTo {
        target: MoveTarget::Relative(1.0),
        max_velocity_rad_s: None,
        max_acceleration_rad_s2: None,
    })
    .unwrap();
    r.run(50);
    assert_ne!(r.last_rpdo().1, 0, "moving: torque commanded");
    inject(&mut r);
    let mut cycles = 0;
    while !r.state().faults.contains(bit) {
        assert!(cycles < 100, "{bit} did not latch: {}", r.state().faults);
        assert!(
            r.state().faults.is_empty(),
            "another fault first: {}",
            r.state().faults
        );
        r.step();
        cycles += 1;
    }
    assert_eq!(r.state().mode(), Ok(JointMode::Fault));
    assert_eq!(
        r.last_rpdo(),
        (Cw::DisableVoltage.word(), 0),
        "the detecting cycle's RPDO"
    );
    assert_eq!(r.state().iq_command_a, 0.0);
    let fault = r.engine.first_fault(0).unwrap();
    for _ in 0..20 {
        r.step();
        assert_eq!(r.last_rpdo().1, 0, "held at zero torque");
        assert!(r.state().faults.contains(bit));
    }
    assert!(matches!(
        r.command(Command::Enable),
        Err(RejectReason::Faulted { .. })
    ));
    heal(&mut r);
    // The joint coasts on without torque (as it would on the boards): enable it again once it has come to rest.
    for _ in 0..10_000 {
        if r.drive().plant.state().velocity_rad_s.abs() < 0.01 {
            break;
        }
        r.step();
    }
    r.run(2);
    r.command(Command::ClearFaults).unwrap();
    r.run(10);
    assert!(
        r.state().faults.is_empty(),
        "after the clear: {}",
        r.state().faults
    );
    assert_eq!(r.state().drive_emcy(), None, "the EMCY goes with the clear");
    r.command(Command::Enable).unwrap();
    r.run(10);
    let (mode, faults) = (r.state().mode(), r.state().faults);
    let d = r.drive();
    let recent = &d.rpdos[d.rpdos.len() - 12..];
    assert_eq!(
        d.state(),
        PowerState::OperationEnabled,
        "re-enabled: {mode:?} {faults} {recent:?}"
    );
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
    fault
}

#[test]
fn a_lost_heartbeat_latches_and_clears_once_it_is_back() {
    let fault = latches_with_zero_torque(
        FaultBits::DRIVE_HEARTBEAT_LOST,
        |r| r.drive().heartbeat_silent = true,
        |r| {
            // While it is silent the clear is refused.
            assert!(
                matches!(r.command(Command::ClearFaults), Err(RejectReason::Faulted { faults }) if faults.contains(FaultBits::DRIVE_HEARTBEAT_LOST))
            );
            r.drive().heartbeat_silent = false;
            r.run(20);
        },
    );
    assert!(
        matches!(fault, Fault::DriveHeartbeatLost { silent_ns } if silent_ns > 50_000_000),
        "{fault:?}"
    );
}

#[test]
fn an_emcy_latches_a_typed_fault_with_the_drives_code_and_register() {
    let fault = latches_with_zero_torque(
        FaultBits::DRIVE_EMCY,
        |r| r.drive().fault(0x2310, 0x03),
        // Published with the state (jog status shows it) while latched; gone after the clear.
        |r| assert_eq!(r.state().drive_emcy(), Some((0x2310, 0x03))),
    );
    assert_eq!(
        fault,
        Fault::DriveEmcy {
            code: 0x2310,
            register: 0x03
        }
    );
}

#[test]
fn a_drive_dropping_out_of_operation_enabled_latches() {
    let fault = latches_with_zero_torque(FaultBits::DRIVE_STATE, |r| r.drive().drop_out(), |_| {});
    assert!(
        matches!(fault, Fault::DriveState { statusword: 0x0240 }),
        "{fault:?}"
    );
}

#[test]
fn a_tpdo_missing_in_a_cycle_latches() {
    let fault = latches_with_zero_torque(FaultBits::PDO_MISSING, |r| r.drive().drop_tpdos = 1, |_| {});
    assert_eq!(fault, Fault::PdoMissing { tpdo: 1, cycles: 1 });
}

#[test]
fn an_emcy_error_reset_alone_is_no_fault() {
    let mut r = DriveRig::enabled(Cia402Settings::cst(NODE));
    r.drive().emcy(0x0000, 0);
    r.run(10);
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
}

/// A drive whose fault reset takes 6 RPDOs to act (a slow drive, or python-canopen's, whose TPDO reports the new
/// state a cycle late): the clear gives it the enable timeout to leave fault. With the boards' three clearing
/// cycles as the bound, as before, `drive-state` latched again from the fault it was still reporting (the python
/// drive's daemon test, once in four runs).
#[test]
fn a_slow_drive_is_given_the_enable_timeout_to_leave_fault_after_a_clear() {
    let mut r = DriveRig::enabled(Cia402Settings::cst(NODE));
    r.drive().transition_lag = 5;
    r.drive().fault(0x2310, 0x03);
    r.run(5);
    assert!(
        r.state().faults.contains(FaultBits::DRIVE_EMCY),
        "{}",
        r.state().faults
    );
    r.command(Command::ClearFaults).unwrap();
    let mut cycles = 0;
    while r.drive().state() != PowerState::SwitchOnDisabled {
        r.step();
        cycles += 1;
        assert!(
            r.state().faults.is_empty(),
            "after {cycles} cycles: {}",
            r.state().faults
        );
        assert!(cycles < 50, "still in fault");
    }
    assert!(cycles >= 6, "{cycles}");
    r.run(5);
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
    // A drive that stays in fault latches again once the timeout has passed.
    let mut r = DriveRig::enabled(Cia402Settings::cst(NODE));
    r.drive().transition_lag = 1000;
    r.drive().fault(0x2310, 0x03);
    r.run(5);
    r.command(Command::ClearFaults).unwrap();
    r.run(99);
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
    r.run(3);
    assert!(
        r.state().faults.contains(FaultBits::DRIVE_STATE),
        "{}",
        r.state().faults
    );
}

/// A drive that falls silent (no TPDO for longer than the feedback timeout) latches the drive's own
/// `drive-feedback-lost`, naming the TPDO, not the boards' `resolver-feedback-lost|motor-status-lost`.
#[test]
fn a_silent_drive_latches_drive_feedback_lost_not_the_boards_names() {
    let mut r = DriveRig::new(Cia402Settings::cst(NODE));
    r.run(20);
    assert!(r.state().faults.is_empty(), "{}", r.state().faults);
    r.drive().drop_tpdos = u32::MAX;
    r.run(30);
    let faults = r.state().faults;
    assert!(faults.contains(FaultBits::DRIVE_FEEDBACK_LOST), "{faults}");
    assert!(
        !faults.intersects(FaultBits::RESOLVER_FEEDBACK_LOST | FaultBits::MOTOR_STATUS_LOST),
        "the boards' names on a drive: {faults}"
    );
    assert_eq!(faults.to_string(), "drive-feedback-lost");
    assert!(
        matches!(r.engine.first_fault(0), Some(Fault::DriveFeedbackLost { tpdo: 1, silent_ns }) if silent_ns > 10_000_000),
        "{:?}",
        r.engine.first_fault(0)
    );
    // While it stays silent the clear is refused, naming the drive's bit.
    assert!(
        matches!(r.command(Command::ClearFaults), Err(RejectReason::Faulted { faults }) if faults == FaultBits::DRIVE_FEEDBACK_LOST)
    );
}

/// A stalled cycle while the motor turns on: the drive's next TPDO1 is 2.75 motor turns on. Its 32-bit position
/// actual gives the move whole, so the joint's position follows it exactly (the boards' short-way-round unwrap of
/// a 16-bit angle would have put it a quarter turn back, 3 turns off).
#[test]
fn a_drives_position_follows_a_move_of_several_turns_between_two_tpdos() {
    use core::f64::consts::TAU;
    use rtd_model::plant::PlantState;
    let mut r = DriveRig::new(Cia402Settings::cst(NODE));
    r.run(10);
    let before = r.state().position_rad;
    let s = r.drive().plant.state();
    let turns = 2.75;
    let gear = 80.0;
    r.drive().plant.set_state(PlantState {
        position_rad: s.position_rad + turns * TAU / gear,
        velocity_rad_s: s.velocity_rad_s,
    });
    r.run(2);
    let moved = r.state().position_rad - before;
    assert!(
        (moved - turns * TAU / gear).abs() < 1e-3,
        "moved {moved} rad, the drive {} rad",
        turns * TAU / gear
    );
}
