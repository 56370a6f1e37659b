//! Issue 14, defect 3: homing and relative moves cannot escape the limits. Every path of the command surface
//! (move, move --rel, jog, stream, set-zero, a restored homing record) is refused with its typed reason when
//! it would put a non-finite or out-of-range value into the reference, and what is accepted keeps the reference
//! finite and within the soft limits (homed) or the unhomed travel (before). Deterministic rig.

mod rig_support;

use core::f64::consts::PI;
use core::time::Duration;

use rtd::engine::motion::MAX_MOVE_DURATION_S;
use rtd::engine::{HomingRecord, JointSettings, RestoreOutcome};
use rtd::rig::Rig;
use rtd_ipc_types::{
    Command, CommandField, FaultBits, HomingRestore, JointMode, MotionKind, MoveTarget, RejectReason,
    WarningBits,
};
use rtd_joint_sim::SimJointConfig;

const MIN: f64 = -10.0;
const MAX: f64 = 10.0;

fn enabled_unhomed() -> Rig {
    let rig = rig_support::enabled_unhomed_with(JointSettings::paper_wrist("j"));
    assert!(!rig.state(0).homed());
    rig
}

fn enabled_homed() -> Rig {
    let mut rig = enabled_unhomed();
    rig.command(0, Command::SetZero { position_rad: 0.0 }).unwrap();
    rig.run(3);
    rig
}

fn move_to(target: MoveTarget) -> Command {
    Command::MoveTo {
        target,
        max_velocity_rad_s: None,
        max_acceleration_rad_s2: None,
    }
}

fn jog(v: f64) -> Command {
    Command::Jog {
        velocity_rad_s: v,
        max_acceleration_rad_s2: None,
        deadman_ms: 200,
    }
}

/// Run until the joint rests (at most `max` cycles).
fn settle(rig: &mut Rig, max: usize) {
    for _ in 0..max {
        rig.step();
        if rig.state(0).motion() == Ok(MotionKind::Idle) {
            return;
        }
    }
    panic!("still moving after {max} cycles: {:?}", rig.state(0));
}

#[test]
fn homing_that_puts_the_joint_outside_its_soft_limits_is_refused_with_the_position_and_the_limits() {
    // `jog home --at 50` with limits of ±10 rad, and `home --at 1e308`: refused, nothing changes.
    for at in [50.0, -10.5, 1e308] {
        let mut rig = enabled_unhomed();
        assert_eq!(
            rig.command(0, Command::SetZero { position_rad: at }),
            Err(RejectReason::HomingOutsideLimits {
                position: at,
                min: MIN,
                max: MAX
            }),
            "home --at {at}"
        );
        rig.run(2);
        assert!(!rig.state(0).homed(), "home --at {at} homed the joint");
        assert_eq!(rig.engine.homing_record(0), None);
        // So the next absolute move is refused instead of driving 50 rad (or forever).
        assert_eq!(
            rig.command(0, move_to(MoveTarget::Absolute(0.0))),
            Err(RejectReason::NotHomed)
        );
    }
    // Re-homing a homed joint outside its limits keeps the old homing.
    let mut rig = enabled_homed();
    let before = rig.engine.homing_record(0);
    assert!(matches!(
        rig.command(0, Command::SetZero { position_rad: 50.0 }),
        Err(RejectReason::HomingOutsideLimits { .. })
    ));
    assert_eq!(rig.engine.homing_record(0), before);
    assert!(rig.state(0).position_rad.abs() < 1e-3);
    // At the limit is inside.
    rig.command(0, Command::SetZero { position_rad: MAX }).unwrap();
    rig.run(1);
    assert!((rig.state(0).position_rad - MAX).abs() < 1e-3);
    let reason = RejectReason::HomingOutsideLimits {
        position: 50.0,
        min: MIN,
        max: MAX,
    };
    assert_eq!(
        reason.to_string(),
        "homing would put the joint at 50 rad, outside the soft limits [-10, 10] rad"
    );
}

#[test]
fn relative_moves_while_unhomed_stay_within_the_travel_around_the_start() {
    let mut rig = enabled_unhomed();
    let start = rig.state(0).position_rad;
    let travel = JointSettings::paper_wrist("j").limits.unhomed_travel_rad;
    assert_eq!(travel, PI, "the default");
    let (lo, hi) = (start - travel, start + travel);
    // `move 1e308 --rel`: refused, naming the travel.
    assert_eq!(
        rig.command(0, move_to(MoveTarget::Relative(1e308))),
        Err(RejectReason::OutsideTravel {
            value: start + 1e308,
            min: lo,
            max: hi
        })
    );
    assert_eq!(rig.state(0).motion(), Ok(MotionKind::Idle));
    // Within the travel is fine, and steps cannot add up past it.
    rig.command(0, move_to(MoveTarget::Relative(3.0))).unwrap();
    settle(&mut rig, 2000);
    assert!(matches!(
        rig.command(0, move_to(MoveTarget::Relative(1.0))),
        Err(RejectReason::OutsideTravel { .. })
    ));
    rig.command(0, move_to(MoveTarget::Relative(-6.0))).unwrap();
    settle(&mut rig, 3000);
    assert!((rig.state(0).position_rad - (start - 3.0)).abs() < 0.01);
    assert!(rig.state(0).faults.is_empty());
}

#[test]
fn an_unhomed_jog_brakes_to_rest_at_the_travel_and_only_comes_back() {
    let mut rig = enabled_unhomed();
    let start = rig.state(0).position_rad;
    let mut max_sp = f64::MIN;
    let mut warned = false;
    // Full speed, renewed, for 3 s: 24 rad if nothing stopped it.
    for k in 0..3000 {
        if k % 100 == 0 {
            let _ = rig.command(0, jog(8.0));
        }
        rig.step();
        let s = rig.state(0);
        max_sp = max_sp.max(s.setpoint_position_rad);
        warned |= s.warnings.contains(WarningBits::AT_POSITION_LIMIT);
    }
    let s = rig.state(0);
    assert!(
        max_sp <= start + PI + 1e-9,
        "setpoint passed the travel: {max_sp}"
    );
    assert!((s.setpoint_position_rad - (start + PI)).abs() < 0.01, "{s:?}");
    assert!(warned, "at the travel the at-position-limit warning shows");
    assert!(s.faults.is_empty());
    assert!(matches!(
        rig.command(0, jog(1.0)),
        Err(RejectReason::OutsideTravel { .. })
    ));
    rig.command(0, jog(-1.0)).unwrap();
    rig.run(50);
    assert!(rig.state(0).setpoint_position_rad < start + PI - 0.01);
}

#[test]
fn bounds_and_timeouts_a_direct_caller_passes_are_checked_like_the_wire_forms() {
    let mut rig = enabled_homed();
    let invalid = |field, value: f64| {
        move |r: Result<(), RejectReason>| {
            matches!(r, Err(RejectReason::InvalidArgument { field: f, value: v })
            if f == field && (v == value || (v.is_nan() && value.is_nan())))
        }
    };
    let acc = |a| Command::Jog {
        velocity_rad_s: 1.0,
        max_acceleration_rad_s2: Some(a),
        deadman_ms: 200,
    };
    for a in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
        assert!(
            invalid(CommandField::Acceleration, a)(rig.command(0, acc(a))),
            "acc {a}"
        );
    }
    for ms in [0, u32::MAX] {
        let r = rig.command(
            0,
            Command::Jog {
                velocity_rad_s: 1.0,
                max_acceleration_rad_s2: None,
                deadman_ms: ms,
            },
        );
        assert!(
            invalid(CommandField::Timeout, f64::from(ms))(r),
            "deadman {ms}: {r:?}"
        );
        let r = rig.command(
            0,
            Command::Stream {
                position_rad: 0.0,
                velocity_rad_s: 0.0,
                acceleration_rad_s2: 0.0,
                timeout_ms: Some(ms),
            },
        );
        assert!(
            invalid(CommandField::Timeout, f64::from(ms))(r),
            "stream timeout {ms}: {r:?}"
        );
    }
    let r = rig.command(
        0,
        Command::Stream {
            position_rad: f64::NAN,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
            timeout_ms: None,
        },
    );
    assert!(invalid(CommandField::Position, f64::NAN)(r), "{r:?}");
    let r = rig.command(
        0,
        Command::Stream {
            position_rad: 0.0,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: f64::INFINITY,
            timeout_ms: None,
        },
    );
    assert!(invalid(CommandField::Acceleration, f64::INFINITY)(r), "{r:?}");
    for v in [f64::NAN, -2.0] {
        let r = rig.command(
            0,
            Command::MoveTo {
                target: MoveTarget::Absolute(1.0),
                max_velocity_rad_s: Some(v),
                max_acceleration_rad_s2: None,
            },
        );
        assert!(invalid(CommandField::Velocity, v)(r), "{v}: {r:?}");
    }
    // A bound so small that the move would never end: refused, not "moving" forever.
    let r = rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Relative(1.0),
            max_velocity_rad_s: Some(1e-300),
            max_acceleration_rad_s2: None,
        },
    );
    assert!(
        matches!(r, Err(RejectReason::ProfileTooLong { duration_s, max_s })
            if duration_s > max_s && max_s == MAX_MOVE_DURATION_S),
        "{r:?}"
    );
    // Nothing of it reached the reference.
    rig.run(10);
    let s = rig.state(0);
    assert_eq!(s.motion(), Ok(MotionKind::Idle));
    assert_eq!(s.mode(), Ok(JointMode::Enabled));
    assert!(s.faults.is_empty(), "{}", s.faults);
}

#[test]
fn a_stored_homing_that_puts_the_joint_outside_its_limits_is_not_restored() {
    let probe = {
        let rig = enabled_homed();
        rig.engine.homing_record(0).unwrap()
    };
    // The same motor angle, but an offset that makes the joint read 50 rad (another joint's file, a planted one,
    // or limits narrowed since).
    let planted = HomingRecord {
        offset_rad: probe.offset_rad - 50.0,
        ..probe
    };
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        SimJointConfig::default(),
        Duration::from_millis(1),
    )
    .unwrap();
    assert!(rig.engine.restore_homing(0, planted, 91));
    rig.step();
    match rig.engine.restore_outcome(0) {
        Some(RestoreOutcome::OutsideLimits { position_rad }) => {
            assert!((position_rad - 50.0).abs() < 1e-3, "{position_rad}");
        }
        other => panic!("{other:?}"),
    }
    assert!(!rig.state(0).homed());
    // Tools see why (`jog status`): the state carries the reason.
    assert_eq!(rig.state(0).homing_restore(), Ok(HomingRestore::OutsideLimits));
    assert_eq!(rig.engine.homing_record(0), None);
    // The agreeing record still restores.
    let mut rig = Rig::single(
        JointSettings::paper_wrist("j"),
        SimJointConfig::default(),
        Duration::from_millis(1),
    )
    .unwrap();
    rig.engine.restore_homing(0, probe, 91);
    rig.step();
    assert_eq!(rig.engine.restore_outcome(0), Some(RestoreOutcome::Restored));
}

/// A small deterministic generator (no dependency): xorshift64*.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn pick(&mut self, values: &[f64]) -> f64 {
        values[(self.next() % values.len() as u64) as usize]
    }
}

#[test]
fn no_command_sequence_puts_a_non_finite_or_out_of_range_value_into_the_reference() {
    let extremes = [
        0.0,
        1.0,
        -3.0,
        9.99,
        50.0,
        -1e308,
        1e308,
        f64::MAX,
        f64::MIN_POSITIVE,
        1e-300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut rng = Lcg(0x1234_5678);
    let mut rig = enabled_unhomed();
    let start = rig.state(0).position_rad;
    let mut accepted = 0;
    let mut prev: Option<(bool, f64)> = None;
    for k in 0..3000 {
        let x = rng.pick(&extremes);
        let y = rng.pick(&extremes);
        let (b1, b2) = (rng.next().is_multiple_of(2), rng.next().is_multiple_of(2));
        let bound = |v: f64, pass: bool| pass.then_some(v);
        let command = match rng.next() % 8 {
            0 => move_to(MoveTarget::Absolute(x)),
            1 => Command::MoveTo {
                target: MoveTarget::Relative(x),
                max_velocity_rad_s: bound(y, b1),
                max_acceleration_rad_s2: bound(y.abs(), b2),
            },
            2 => Command::Jog {
                velocity_rad_s: x,
                max_acceleration_rad_s2: bound(y, b1),
                deadman_ms: (rng.next() % 400) as u32,
            },
            3 => Command::Stream {
                position_rad: rig.state(0).setpoint_position_rad + x * 1e-3,
                velocity_rad_s: y,
                acceleration_rad_s2: 0.0,
                timeout_ms: Some((rng.next() % 200) as u32),
            },
            4 => Command::SetZero { position_rad: x },
            5 => Command::QuickStop,
            6 => Command::Enable,
            _ => Command::ClearFaults,
        };
        let ok = rig.command(0, command).is_ok();
        accepted += usize::from(ok);
        // Homing changes the coordinates: compare setpoints only within one set of them.
        if ok && matches!(command, Command::SetZero { .. }) {
            prev = None;
        }
        for _ in 0..(1 + rng.next() % 20) {
            rig.step();
            let s = rig.state(0);
            assert!(
                s.setpoint_position_rad.is_finite() && s.setpoint_velocity_rad_s.is_finite(),
                "step {k}: {command:?} -> {s:?}"
            );
            assert!(!s.faults.contains(FaultBits::NON_FINITE), "step {k}: {command:?}");
            let (lo, hi) = if s.homed() {
                (MIN, MAX)
            } else {
                (start - PI, start + PI)
            };
            // The reference stays inside the bounds, or where it was if it was beyond one (a joint enabled
            // outside, after a position-limit fault's overshoot, may only come back).
            let sp = s.setpoint_position_rad;
            if let Some((homed, before)) = prev
                && homed == s.homed()
                && s.mode() == Ok(JointMode::Enabled)
            {
                assert!(
                    sp <= hi.max(before) + 1e-9 && sp >= lo.min(before) - 1e-9,
                    "step {k}: {command:?} -> setpoint {before} -> {sp}, bounds [{lo}, {hi}]"
                );
            }
            assert!(
                (lo - 0.5..=hi + 0.5).contains(&sp),
                "step {k}: {command:?} -> setpoint {sp} outside [{lo}, {hi}]"
            );
            prev = Some((s.homed(), sp));
        }
    }
    assert!(
        accepted > 300,
        "only {accepted} commands accepted: the sequence tests too little"
    );
}
