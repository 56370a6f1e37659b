//! Issue 14, defect 5: a stalled control loop shows as the cause. Late wake-ups are injected with the
//! deterministic rig (`Rig::stall`: the cycle runs periods late and the overrun is reported as the daemon's
//! cycle timer reports it): one stall warns (`overrun`), more than the budget within the window latches the
//! `timing` fault with zero current in the detecting cycle, the clear is refused while the window still holds
//! too many, and a stall that ends in another fault (the board's watchdog, the following error) is named in
//! the fault record.

mod rig_support;

use core::time::Duration;

use rtd::engine::{JointSettings, OverrunBudget, safety::Fault};
use rtd::rig::Rig;
use rtd_ipc_types::{Command, FaultBits, JointMode, MoveTarget, RejectReason, WarningBits};
use rtd_joint_sim::SimJointConfig;

const MOTOR_NODE: u8 = 2;
const MS: u64 = 1_000_000;

fn rig_with(settings: JointSettings) -> Rig {
    rig_support::enabled_homed_with(settings, 0.0)
}

fn rig() -> Rig {
    rig_with(JointSettings::paper_wrist("j"))
}

fn start_move(rig: &mut Rig, to: f64) {
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Absolute(to),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .unwrap();
}

/// The cycle's state shows the fault's reaction: Fault mode, zero current, and the command frame of the same
/// cycle disables the board at zero current.
fn assert_reacted(rig: &Rig, bit: FaultBits) {
    let s = rig.state(0);
    assert!(s.faults.contains(bit), "{bit} not latched: {}", s.faults);
    assert_eq!(s.mode(), Ok(JointMode::Fault));
    assert_eq!(s.iq_command_a, 0.0, "current in the detecting cycle");
    let cmd = rig.buses[0].last_command(MOTOR_NODE).unwrap();
    assert!(!cmd.enable && cmd.iq_a == 0.0, "{cmd:?}");
}

#[test]
fn a_single_stall_warns_and_does_not_fault() {
    let mut rig = rig();
    start_move(&mut rig, 2.0);
    rig.run(100);
    assert!(!rig.state(0).warnings.contains(WarningBits::OVERRUN));
    rig.stall(3);
    rig.step();
    let s = rig.state(0);
    assert!(s.warnings.contains(WarningBits::OVERRUN), "{}", s.warnings);
    assert!(s.faults.is_empty(), "{}", s.faults);
    assert_eq!(s.mode(), Ok(JointMode::Enabled));
    let w = rig.engine.overruns(rig.now());
    assert_eq!((w.overruns, w.worst_late_ns, w.skipped_periods), (1, 3 * MS, 3));
    // The window forgets it after 100 ms, the warning shows for a second, then the joint is clean.
    rig.run(200);
    assert_eq!(rig.engine.overruns(rig.now()).overruns, 0);
    assert!(rig.state(0).warnings.contains(WarningBits::OVERRUN));
    rig.run(1000);
    assert!(!rig.state(0).warnings.contains(WarningBits::OVERRUN));
    assert!(rig.state(0).faults.is_empty());
}

#[test]
fn a_burst_over_the_budget_latches_timing_until_the_window_drains() {
    let budget = OverrunBudget::DEFAULT;
    let mut rig = rig();
    start_move(&mut rig, 4.712);
    rig.run(100);
    // The burst: overruns of 2–3 periods, a few cycles apart. Up to the budget: warnings only.
    for k in 0..budget.max_overruns {
        rig.stall(2 + k % 2);
        rig.run(3);
        let s = rig.state(0);
        assert!(s.faults.is_empty(), "overrun {k}: {}", s.faults);
        assert!(s.warnings.contains(WarningBits::OVERRUN));
    }
    // One more: the cycle after it latches `timing` and reacts in that very cycle.
    rig.stall(3);
    rig.step();
    assert_reacted(&rig, FaultBits::TIMING);
    assert_eq!(
        rig.engine.first_fault(0),
        Some(Fault::Timing {
            overruns: budget.max_overruns + 1,
            worst_late_ns: 3 * MS,
            stalled_ns: 18 * MS,
        }),
        "the record holds the count, the worst lateness and the stalled time (2+3+2+3+2+3+3 ms)"
    );
    assert_eq!(
        rig.state(0).faults,
        FaultBits::TIMING,
        "timing is the cause shown"
    );
    // Enable and clear are refused while the window holds too many.
    assert!(rig.engine.overruns(rig.now()).over_budget);
    assert!(matches!(
        rig.command(0, Command::Enable),
        Err(RejectReason::Faulted { .. })
    ));
    assert_eq!(
        rig.command(0, Command::ClearFaults),
        Err(RejectReason::Faulted {
            faults: FaultBits::TIMING
        })
    );
    // Latched after the window has drained; the clear works then and the joint can be enabled again.
    rig.run(usize::try_from(budget.window.as_millis()).unwrap());
    assert!(!rig.engine.overruns(rig.now()).over_budget);
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Fault));
    assert!(rig.state(0).faults.contains(FaultBits::TIMING), "still latched");
    rig.command(0, Command::ClearFaults).unwrap();
    rig.run(5);
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Disabled));
    assert!(rig.state(0).faults.is_empty());
    rig.command(0, Command::Enable).unwrap();
    rig.run(5);
    assert_eq!(rig.state(0).mode(), Ok(JointMode::Enabled));
}

#[test]
fn a_burst_on_a_disabled_joint_latches_nothing_but_blocks_enable() {
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        SimJointConfig::default(),
        Duration::from_millis(1),
    )
    .unwrap();
    rig.run(3);
    for _ in 0..=OverrunBudget::DEFAULT.max_overruns {
        rig.stall(2);
        rig.run(2);
    }
    let s = rig.state(0);
    assert!(
        s.faults.is_empty(),
        "no current, nothing to protect: {}",
        s.faults
    );
    assert!(s.warnings.contains(WarningBits::OVERRUN));
    assert_eq!(
        rig.command(0, Command::Enable),
        Err(RejectReason::Faulted {
            faults: FaultBits::TIMING
        })
    );
    rig.run(100);
    rig.command(0, Command::Enable).unwrap();
}

#[test]
fn a_stall_past_the_boards_watchdog_faults_watchdog_and_the_record_names_the_stall() {
    let mut rig = rig();
    start_move(&mut rig, 2.0);
    rig.run(100);
    // 25 ms without a command: the simulated board's 20 ms watchdog cuts the bridge, as a real one does.
    rig.stall(25);
    for _ in 0..5 {
        rig.step();
        if !rig.state(0).faults.is_empty() {
            break;
        }
    }
    assert_reacted(&rig, FaultBits::WATCHDOG);
    assert!(
        !rig.state(0).faults.contains(FaultBits::TIMING),
        "one stall is within budget"
    );
    assert!(rig.state(0).warnings.contains(WarningBits::OVERRUN));
    let w = rig
        .engine
        .first_fault_overruns(0)
        .expect("the stall before the fault");
    assert_eq!((w.overruns, w.worst_late_ns, w.skipped_periods), (1, 25 * MS, 25));
}

#[test]
fn a_following_error_after_a_stall_keeps_the_stall_in_its_record() {
    // A following-error threshold of 40 mrad: the move stays within 13 mrad, a 10 ms stall mid-move takes it to
    // ~90 mrad (measured on this rig).
    let mut s = JointSettings::paper_wrist("j");
    s.following_error.floor_rad = 0.04;
    s.following_error.per_speed_s = 0.0;
    let mut rig = rig_with(s.clone());
    start_move(&mut rig, 1.0);
    rig.run(100);
    rig.stall(10);
    for _ in 0..50 {
        rig.step();
        if !rig.state(0).faults.is_empty() {
            break;
        }
    }
    assert_reacted(&rig, FaultBits::FOLLOWING_ERROR);
    assert!(matches!(
        rig.engine.first_fault(0),
        Some(Fault::FollowingError { .. })
    ));
    let w = rig
        .engine
        .first_fault_overruns(0)
        .unwrap_or_else(|| panic!("no stall in the record of {:?}", rig.engine.first_fault(0)));
    assert_eq!((w.overruns, w.worst_late_ns), (1, 10 * MS));

    // Without a stall the same move does not fault, and a fault without overruns records none.
    let mut rig = rig_with(s);
    start_move(&mut rig, 1.0);
    rig.run(1000);
    assert!(rig.state(0).faults.is_empty(), "{:?}", rig.engine.first_fault(0));
    rig.sim(0).unwrap().joints_mut()[0].faults_mut().resolver_silent = true;
    rig.run(30);
    assert!(!rig.state(0).faults.is_empty());
    assert_eq!(rig.engine.first_fault_overruns(0), None);
}

/// Issue 14's soak left 7 following errors that no re-enable explains, each within 60 cycles after stalls of
/// 12–15 ms, shorter than the boards' 20 ms watchdog. One stall of that length alone does not do it: a 15 ms stall
/// anywhere in the soak's move (−1 → +1 rad at the limits, 85 phases 9 ms apart) leaves at most 0.22 rad of error
/// and no fault. So those faults need more than one stall (the soak's came in bursts: six stalls of 10–14 ms within
/// 0.1 s) and are not a defect of the loop's recovery from one.
#[test]
fn one_stall_under_the_watchdog_anywhere_in_a_move_trips_nothing() {
    for k in (0..760).step_by(9) {
        let mut rig = rig_support::enabled_homed_with(JointSettings::paper_wrist("j"), -1.0);
        start_move(&mut rig, 1.0);
        rig.run(k);
        rig.stall(15);
        for c in 0..300 {
            rig.step();
            let s = rig.state(0);
            assert!(
                s.faults.is_empty(),
                "stall at cycle {k} of the move: {:?} {c} cycles after",
                s.faults
            );
        }
    }
}

/// The soak's burst (issue 14): six stalls of 10–14 ms within 98 ms on a moving joint. Never more than six
/// overruns in any 50 ms, so the count's budget never trips; but from the third stall on, more than half of the
/// last 50 ms stood still. The stalled time latches `timing` first, with the stall in its record, instead of
/// the following error that named the wrong cause in the soak (before the stalled-time rule: no `timing` at
/// all).
#[test]
fn a_burst_of_long_stalls_latches_timing_by_its_stalled_time() {
    let mut rig = rig_support::enabled_homed_with(JointSettings::paper_wrist("j"), -1.0);
    start_move(&mut rig, 1.0);
    rig.run(200);
    let mut first = None;
    for (k, stall) in [10, 14, 12, 13, 10, 14].into_iter().enumerate() {
        rig.stall(stall);
        for _ in 0..5 {
            rig.step();
            if first.is_none() && !rig.state(0).faults.is_empty() {
                first = Some(k);
            }
        }
    }
    let s = rig.state(0);
    assert!(s.faults.contains(FaultBits::TIMING), "{}", s.faults);
    assert_eq!(first, Some(2), "the third stall takes the window past 25 ms");
    match rig.engine.first_fault(0) {
        Some(Fault::Timing {
            overruns,
            worst_late_ns,
            stalled_ns,
        }) => {
            assert!(overruns <= OverrunBudget::DEFAULT.max_overruns, "{overruns}");
            assert_eq!(worst_late_ns, 14 * MS);
            assert_eq!(stalled_ns, 36 * MS, "10 + 14 + 12 ms");
        }
        other => panic!("first fault {other:?}, not timing"),
    }
}
