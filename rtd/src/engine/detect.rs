//! One joint's fault detection, the checks themselves (their state and the set they fill are
//! `super::detectors`'), in two groups: the *conditions* (the loop's timing, feedback silence, board faults, the motor
//! board's state, frame errors, the bus) before the loop, and the *loop checks* (non-finite values, following
//! error, current saturation, soft limits) after it. Detection only fills a [`FaultSet`] and the cycle's
//! warnings; what happens then is one policy decision and one action (`super::cycle`).

use rtd_can::protocol::{MotorFaults, MotorState, ResolverFaults};
use rtd_ipc_types::{FaultBits, WarningBits};
use rtd_time::Nanos;

use super::bus::BusCondition;
use super::detectors::FaultSet;
use super::joint::LoopOutput;
use super::motion::Reference;
use super::runtime::JointRuntime;
use super::safety::{self, Fault, NonFiniteSource};
use super::state_machine::DriveState;
use super::timing::OverrunWindow;

/// AD2S1210 fault-register bits that latch a resolver-board fault: every bit after which the angle cannot be
/// trusted (rtd-can's `ResolverFaults::ANGLE_INVALID`) and a configuration parity error. A velocity over-range
/// alone does not: it invalidates only the velocity word, which the position loop does not use (the joint may
/// briefly pass the 16-bit mode's 125 rev/s tracking rate on a plant that accelerates faster than the nominal
/// one; if tracking is really lost, the converter raises LOT, which does latch).
const RESOLVER_FAULTS: ResolverFaults =
    ResolverFaults::from_bits(ResolverFaults::ANGLE_INVALID.bits() | ResolverFaults::PARITY.bits());

/// Motor-board temperature above which the state carries a warning, °C.
const TEMPERATURE_WARNING_C: f32 = 80.0;

impl JointRuntime {
    /// Time since `at` (or since `started` if nothing arrived yet) exceeds the feedback timeout.
    pub(super) fn silent_ns(&self, now: Nanos, at: Option<Nanos>, started: Nanos) -> Option<u64> {
        let silent = now.saturating_sub(at.unwrap_or(started));
        (silent.as_duration() > self.settings.feedback_timeout).then_some(silent.as_nanos())
    }

    /// The fault of a position feedback silent for `silent_ns`: the resolver board's, or a drive's TPDO1.
    pub(super) fn position_lost(&self, silent_ns: u64) -> Fault {
        match self.cia402 {
            Some(_) => Fault::DriveFeedbackLost { tpdo: 1, silent_ns },
            None => Fault::ResolverFeedbackLost { silent_ns },
        }
    }

    /// The bits of a silent position feedback and a silent status: the boards' two, or a drive's one.
    fn feedback_lost_bits(&self) -> [FaultBits; 2] {
        match self.cia402 {
            Some(_) => [FaultBits::DRIVE_FEEDBACK_LOST; 2],
            None => [FaultBits::RESOLVER_FEEDBACK_LOST, FaultBits::MOTOR_STATUS_LOST],
        }
    }

    /// Faults whose cause can be seen right now without running the loop (for enable and clear-faults).
    pub(super) fn present_faults(
        &self,
        now: Nanos,
        started: Nanos,
        bus: BusCondition,
        overruns: OverrunWindow,
    ) -> FaultBits {
        let fb = &self.feedback;
        let mut bits = FaultBits::empty();
        fault_if(&mut bits, FaultBits::TIMING, overruns.over_budget);
        let [position_lost, status_lost] = self.feedback_lost_bits();
        fault_if(
            &mut bits,
            position_lost,
            self.silent_ns(now, fb.last_resolver_at, started).is_some(),
        );
        fault_if(
            &mut bits,
            status_lost,
            self.silent_ns(now, fb.last_motor_at, started).is_some(),
        );
        fault_if(
            &mut bits,
            FaultBits::RESOLVER_BOARD_FAULT,
            fb.resolver_faults.intersects(RESOLVER_FAULTS),
        );
        fault_if(&mut bits, FaultBits::BUS_OFF, bus.bus_off);
        fault_if(&mut bits, FaultBits::ERROR_PASSIVE, bus.error_passive);
        fault_if(&mut bits, FaultBits::FOREIGN_MASTER, bus.foreign_master.is_some());
        fault_if(
            &mut bits,
            FaultBits::FRAME_ERRORS,
            self.detectors.frame_errors.tripped(),
        );
        fault_if(
            &mut bits,
            FaultBits::DRIVE_HEARTBEAT_LOST,
            self.drive_heartbeat_silent_ns(now, started).is_some(),
        );
        bits
    }

    /// The conditions of this cycle, before the loop: the loop's timing, missed frames (counted; returned),
    /// feedback silence, the boards' faults and state, frame errors and the bus. Timing first: when a stall also
    /// starves the feedback or the following error, the fault record names the stall.
    pub(super) fn detect_conditions(
        &mut self,
        now: Nanos,
        started: Nanos,
        bus: BusCondition,
        faults: &mut FaultSet,
        warnings: &mut WarningBits,
    ) -> u32 {
        let overruns = self.overruns;
        warn_if(warnings, WarningBits::OVERRUN, overruns.recent);
        // A disabled joint has no current to protect: it only refuses enable while over budget (present_faults).
        if overruns.over_budget && self.drive != DriveState::Disabled {
            faults.push(Fault::timing(overruns));
        }
        let missed = u32::try_from(self.feedback.missing()).unwrap_or(0);
        self.counters.missed = self.counters.missed.wrapping_add(u64::from(missed));
        warn_if(warnings, WarningBits::FRAME_LATE, missed > 0);
        warn_if(warnings, WarningBits::BUS_ERROR_WARNING, bus.warning);
        let fb = self.feedback;
        warn_if(
            warnings,
            WarningBits::MOTOR_TEMPERATURE_HIGH,
            fb.temperature_c > TEMPERATURE_WARNING_C,
        );
        let (vmin, vmax) = self.settings.bus_voltage_range_v;
        warn_if(
            warnings,
            WarningBits::BUS_VOLTAGE,
            fb.vbus_v.is_some_and(|v| !(vmin..=vmax).contains(&f64::from(v))),
        );

        if let Some(silent_ns) = self.silent_ns(now, fb.last_resolver_at, started) {
            faults.push(self.position_lost(silent_ns));
        }
        if let Some(silent_ns) = self.silent_ns(now, fb.last_motor_at, started) {
            faults.push(match self.cia402 {
                Some(_) => Fault::DriveFeedbackLost { tpdo: 2, silent_ns },
                None => Fault::MotorStatusLost { silent_ns },
            });
        }
        if fb.resolver_fresh && fb.resolver_faults.intersects(RESOLVER_FAULTS) {
            faults.push(Fault::ResolverBoard {
                register: fb.resolver_faults.bits(),
            });
        }
        // The board's own fault bits count once the clear request's cycles are over.
        let board_judged = self.output.board_clear_cycles == 0 && fb.motor_fresh;
        if board_judged && (!fb.motor_faults.is_empty() || fb.motor_state == MotorState::Fault) {
            faults.push(Fault::MotorBoard {
                bits: fb.motor_faults.bits(),
            });
        }
        if board_judged && fb.motor_faults.contains(MotorFaults::WATCHDOG_EXPIRED) {
            faults.push(Fault::Watchdog);
        }
        if let Some(fault) = self.state_mismatch() {
            faults.push(fault);
        }
        let frame_errors = self.detectors.frame_errors;
        if frame_errors.tripped() {
            faults.push(Fault::FrameErrors {
                score: frame_errors.score(),
            });
        } else if frame_errors.score() > 0 {
            warnings.insert(WarningBits::FRAME_ERRORS);
        }
        if bus.bus_off {
            faults.push(Fault::BusOff);
        }
        if bus.error_passive {
            faults.push(Fault::ErrorPassive);
        }
        if let Some(id) = bus.foreign_master {
            faults.push(Fault::ForeignMaster { id });
        }
        self.detect_drive(now, started, faults);
        missed
    }

    /// The motor board reports enabled while commanded disabled or the reverse, for longer than the feedback
    /// timeout (a board in its fault state is the motor-board fault's business, not a mismatch). Judged on fresh
    /// status frames only; the status of a cycle answers the previous cycle's command, so a change of command
    /// shows after a cycle or two, well inside the timeout.
    fn state_mismatch(&mut self) -> Option<Fault> {
        let fb = self.feedback;
        // A CiA 402 drive's power state is `detect_drive`'s (the `drive-state` fault).
        if !fb.motor_fresh || self.cia402.is_some() {
            return None;
        }
        let reported_enabled = match fb.motor_state {
            MotorState::Enabled => true,
            MotorState::Disabled => false,
            MotorState::Fault => {
                self.detectors.state_mismatch.update(Nanos(0), false);
                return None;
            }
        };
        let now = fb.last_motor_at?;
        let commanded_enable = self.output.commanded_enable;
        let for_ns = self
            .detectors
            .state_mismatch
            .update(now, reported_enabled != commanded_enable)?;
        let timeout = u64::try_from(self.settings.feedback_timeout.as_nanos()).unwrap_or(u64::MAX);
        (for_ns > timeout).then_some(Fault::MotorStateMismatch {
            commanded_enable,
            reported_state: fb.motor_state.raw(),
            for_ns,
        })
    }

    /// The loop's checks on this cycle's `reference`, `position_rad` and loop output `out`: non-finite values,
    /// the following error, how long the current has been saturated, and (homed) the soft limits.
    pub(super) fn detect_loop(
        &mut self,
        now: Nanos,
        reference: &Reference,
        position_rad: f64,
        out: &LoopOutput,
        faults: &mut FaultSet,
        warnings: &mut WarningBits,
    ) {
        if !reference.is_finite() {
            faults.push(Fault::NonFinite {
                source: NonFiniteSource::Setpoint,
            });
        } else if out.non_finite {
            faults.push(Fault::NonFinite {
                source: NonFiniteSource::ControllerOutput,
            });
        }
        let error = reference.position_rad - position_rad;
        let fe = self.settings.following_error;
        let threshold = safety::following_error_threshold(
            fe.floor_rad,
            fe.per_speed_s,
            self.detectors.speed.update(reference.velocity_rad_s),
        );
        if error.abs() > threshold {
            faults.push(Fault::FollowingError {
                error_rad: error,
                threshold_rad: threshold,
            });
        } else if error.abs() > 0.5 * threshold {
            warnings.insert(WarningBits::FOLLOWING_ERROR_HIGH);
        }
        warn_if(warnings, WarningBits::CURRENT_SATURATED, out.saturated);
        let limit_ns = u64::try_from(self.settings.saturation_timeout.as_nanos()).unwrap_or(u64::MAX);
        if let Some(ns) = self.detectors.saturation.update(now, out.saturated)
            && ns > limit_ns
        {
            faults.push(Fault::CurrentSaturation { saturated_ns: ns });
        }
        if self.tracker.is_homed() {
            let l = self.limits;
            if let Some(f) = self.detectors.limit_crossing.update(
                position_rad,
                l.position_min_rad,
                l.position_max_rad,
                safety::limit_allowance(fe.floor_rad),
            ) {
                faults.push(f);
            }
        }
    }
}

fn fault_if(bits: &mut FaultBits, bit: FaultBits, present: bool) {
    if present {
        bits.insert(bit);
    }
}

fn warn_if(warnings: &mut WarningBits, bit: WarningBits, present: bool) {
    if present {
        warnings.insert(bit);
    }
}
