//! One joint's run-time state inside the engine: the latest feedback, the drive state, the reference
//! generator, the loop, the fault latch and the counters, and the per-cycle control step.
//!
//! The order inside [`JointSlot::control`] is the safety contract: feedback and bus checks first, then the loop,
//! then the loop's own checks, and any fault latched on the way zeroes the current of *this* cycle's command.

use rtd_can::CanFrame;
use rtd_can::protocol::{
    MotorCommand, MotorFaults, MotorHealth, MotorState, MotorStatus, NodeId, ResolverFaults, ResolverSample,
};
use rtd_ipc_types::{JointCanCounters, JointMode, JointState, MotionKind, WarningBits};
use rtd_time::Nanos;

use super::bus::BusCondition;
use super::joint::JointLoop;
use super::motion::{Motion, MotionLimits, PositionBounds, Reference};
use super::safety::{
    self, Fault, FaultLatch, FaultPolicy, FrameErrorScore, HoldTimer, LimitCrossing, NonFiniteSource,
    Reaction, SpeedEnvelope,
};
use super::settings::JointSettings;
use super::state_machine::DriveState;
use super::timing::OverrunWindow;
use super::unwrap::{PositionTracker, RestoreOutcome};

/// Command frames that carry `clear_faults` after a clear, during which the board's (not yet cleared) fault
/// bits are not re-latched: the command of the next cycle asks, the status of the one after shows the result.
pub(super) const BOARD_CLEAR_CYCLES: u8 = 3;

/// AD2S1210 fault-register bits that latch a resolver-board fault: every bit after which the angle cannot be
/// trusted (rtd-can's `ResolverFaults::ANGLE_INVALID`) and a configuration parity error. A velocity over-range
/// alone does not: it invalidates only the velocity word, which the position loop does not use (the joint may
/// briefly pass the 16-bit mode's 125 rev/s tracking rate on a plant that accelerates faster than the nominal
/// one; if tracking is really lost, the converter raises LOT, which does latch).
const RESOLVER_FAULTS: ResolverFaults =
    ResolverFaults::from_bits(ResolverFaults::ANGLE_INVALID.bits() | ResolverFaults::PARITY.bits());

/// Motor-board temperature above which the state carries a warning, °C.
const TEMPERATURE_WARNING_C: f32 = 80.0;

/// What [`JointSlot::control`] reports to the engine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct ControlOutcome {
    /// Faults newly latched.
    pub new_faults: u32,
    /// Expected frames missing this cycle (0..=2).
    pub missed: u32,
    /// The homing changed (restore decided, set-zero).
    pub homing_changed: bool,
}

/// One joint inside the engine.
#[derive(Debug)]
pub(super) struct JointSlot {
    pub settings: JointSettings,
    /// The soft limits (the position bounds once homed).
    pub limits: MotionLimits,
    pub motor_node: NodeId,
    pub tracker: PositionTracker,
    pub motion: Motion,
    pub control: JointLoop,
    pub drive: DriveState,
    pub latch: FaultLatch,
    pub counters: JointCanCounters,
    pub restore_outcome: Option<RestoreOutcome>,
    pub homing_changed: bool,
    /// Turn count of the last record reported for persisting.
    persisted_turns: Option<i64>,
    /// Cycles left during which commands carry `clear_faults` (see [`BOARD_CLEAR_CYCLES`]).
    pub board_clear_cycles: u8,
    // Feedback.
    resolver_fresh: bool,
    motor_fresh: bool,
    pub last_resolver_at: Option<Nanos>,
    pub last_motor_at: Option<Nanos>,
    last_resolver_counter: Option<u8>,
    last_motor_counter: Option<u8>,
    pub resolver_faults: ResolverFaults,
    motor_faults: MotorFaults,
    motor_state: MotorState,
    velocity_rad_s: f64,
    iq_measured_a: f64,
    temperature_c: f32,
    /// DC bus voltage of the last health frame, V (`None` before the first).
    vbus_v: Option<f32>,
    // Output.
    iq_a: f64,
    command_counter: u8,
    last_tx_ok: Option<Nanos>,
    warnings: WarningBits,
    saturation: HoldTimer,
    frame_errors: FrameErrorScore,
    /// Whether the last command frame asked the motor board to enable.
    commanded_enable: bool,
    state_mismatch: HoldTimer,
    limit_crossing: LimitCrossing,
    speed: SpeedEnvelope,
    /// This cycle's time and the loop's overruns within the window then (kept with a fault that latches).
    cycle_at: Nanos,
    overruns: OverrunWindow,
}

impl JointSlot {
    pub(super) fn new(
        settings: JointSettings,
        motor_node: NodeId,
        control: JointLoop,
        period_s: f64,
    ) -> Self {
        let l = &settings.limits;
        let limits = MotionLimits {
            position_min_rad: l.position_min_rad,
            position_max_rad: l.position_max_rad,
            bounds: PositionBounds::SoftLimits,
            velocity_rad_s: l.velocity_rad_s,
            acceleration_rad_s2: l.acceleration_rad_s2,
        };
        let tracker = PositionTracker::new(settings.model.gear_ratio, settings.resolver_offset_rad);
        Self {
            settings,
            limits,
            motor_node,
            tracker,
            motion: Motion::new(0.0),
            control,
            drive: DriveState::Disabled,
            latch: FaultLatch::default(),
            counters: JointCanCounters::ZERO,
            restore_outcome: None,
            homing_changed: false,
            persisted_turns: None,
            board_clear_cycles: 0,
            resolver_fresh: false,
            motor_fresh: false,
            last_resolver_at: None,
            last_motor_at: None,
            last_resolver_counter: None,
            last_motor_counter: None,
            resolver_faults: ResolverFaults::empty(),
            motor_faults: MotorFaults::empty(),
            motor_state: MotorState::Disabled,
            velocity_rad_s: 0.0,
            iq_measured_a: 0.0,
            temperature_c: 0.0,
            vbus_v: None,
            iq_a: 0.0,
            command_counter: 0,
            last_tx_ok: None,
            warnings: WarningBits::empty(),
            saturation: HoldTimer::default(),
            frame_errors: FrameErrorScore::default(),
            commanded_enable: false,
            state_mismatch: HoldTimer::default(),
            limit_crossing: LimitCrossing::default(),
            speed: SpeedEnvelope::new(period_s),
            cycle_at: Nanos::ZERO,
            overruns: OverrunWindow::default(),
        }
    }

    /// The limits the reference keeps to now: the soft limits once homed; before, the unhomed travel either
    /// way from the position the joint started at (the soft limits are in homed coordinates).
    pub(super) fn motion_limits(&self) -> MotionLimits {
        if self.tracker.is_homed() {
            return self.limits;
        }
        let origin = self.tracker.unhomed_origin_rad().unwrap_or(0.0);
        let travel = self.settings.limits.unhomed_travel_rad;
        MotionLimits {
            position_min_rad: origin - travel,
            position_max_rad: origin + travel,
            bounds: PositionBounds::UnhomedTravel,
            ..self.limits
        }
    }

    /// A new cycle: nothing of it has arrived yet.
    pub(super) fn begin_cycle(&mut self) {
        self.resolver_fresh = false;
        self.motor_fresh = false;
    }

    /// Expected frames of this cycle not yet received.
    pub(super) fn missing(&self) -> usize {
        usize::from(!self.resolver_fresh) + usize::from(!self.motor_fresh)
    }

    fn count_rx(&mut self, late: bool, counter: u8, last: Option<u8>) {
        self.frame_errors.on_good();
        let c = &mut self.counters;
        c.rx_frames = c.rx_frames.wrapping_add(1);
        if late {
            c.late = c.late.wrapping_add(1);
        }
        if last.is_some_and(|prev| counter != prev.wrapping_add(1)) {
            c.counter_errors = c.counter_errors.wrapping_add(1);
        }
    }

    pub(super) fn on_resolver(&mut self, now: Nanos, sample: ResolverSample, late: bool) {
        self.count_rx(late, sample.counter, self.last_resolver_counter);
        self.last_resolver_counter = Some(sample.counter);
        self.resolver_fresh |= !late;
        self.last_resolver_at = Some(now);
        self.resolver_faults = sample.faults;
        if let Some(mut outcome) = self.tracker.update(sample.angle_raw) {
            // A record that puts the joint outside its soft limits (another joint's, a planted or stale file, changed
            // limits) is refused like one whose motor angle disagrees.
            let (min, max) = (self.limits.position_min_rad, self.limits.position_max_rad);
            if let (RestoreOutcome::Restored, Some(position_rad)) = (outcome, self.tracker.position_rad())
                && !(min..=max).contains(&position_rad)
            {
                self.tracker.forget_homing();
                outcome = RestoreOutcome::OutsideLimits { position_rad };
            }
            self.restore_outcome = Some(outcome);
            self.homing_changed = true;
        }
        self.velocity_rad_s = sample.velocity_rad_s() / self.settings.model.gear_ratio;
    }

    pub(super) fn on_motor_status(&mut self, now: Nanos, status: MotorStatus, late: bool) {
        self.count_rx(late, status.counter, self.last_motor_counter);
        self.last_motor_counter = Some(status.counter);
        self.motor_fresh |= !late;
        self.last_motor_at = Some(now);
        self.motor_faults = status.faults;
        self.motor_state = status.state;
        self.iq_measured_a = f64::from(status.iq_a);
    }

    pub(super) fn on_motor_health(&mut self, health: MotorHealth) {
        self.frame_errors.on_good();
        self.counters.rx_frames = self.counters.rx_frames.wrapping_add(1);
        self.temperature_c = health.temperature_c;
        self.vbus_v = Some(health.vbus_v);
    }

    /// A frame with this joint's id failed its CRC.
    pub(super) fn on_crc_error(&mut self) {
        self.counters.crc_errors = self.counters.crc_errors.wrapping_add(1);
        self.frame_errors.on_error();
    }

    /// Latch `fault` and apply the policy's reaction; returns 1 if it was new, for counting.
    fn raise(&mut self, fault: Fault, policy: &FaultPolicy) -> u32 {
        let new = self.latch.latch(fault, self.cycle_at, self.overruns);
        match policy.decide(&fault) {
            Reaction::Disable => {
                self.drive = self.drive.fault();
                self.iq_a = 0.0;
            }
        }
        u32::from(new)
    }

    /// Time since `at` (or since `started` if nothing arrived yet) exceeds the feedback timeout.
    pub(super) fn silent_ns(&self, now: Nanos, at: Option<Nanos>, started: Nanos) -> Option<u64> {
        let silent = now.saturating_sub(at.unwrap_or(started));
        (silent.as_duration() > self.settings.feedback_timeout).then_some(silent.as_nanos())
    }

    /// Faults whose cause can be seen right now without running the loop (for clear-faults).
    pub(super) fn present_faults(
        &self,
        now: Nanos,
        started: Nanos,
        bus: BusCondition,
        overruns: OverrunWindow,
    ) -> rtd_ipc_types::FaultBits {
        let mut bits = rtd_ipc_types::FaultBits::empty();
        if overruns.over_budget {
            bits.insert(rtd_ipc_types::FaultBits::TIMING);
        }
        if self.silent_ns(now, self.last_resolver_at, started).is_some() {
            bits.insert(rtd_ipc_types::FaultBits::RESOLVER_FEEDBACK_LOST);
        }
        if self.silent_ns(now, self.last_motor_at, started).is_some() {
            bits.insert(rtd_ipc_types::FaultBits::MOTOR_STATUS_LOST);
        }
        if self.resolver_faults.intersects(RESOLVER_FAULTS) {
            bits.insert(rtd_ipc_types::FaultBits::RESOLVER_BOARD_FAULT);
        }
        if bus.bus_off {
            bits.insert(rtd_ipc_types::FaultBits::BUS_OFF);
        }
        if bus.error_passive {
            bits.insert(rtd_ipc_types::FaultBits::ERROR_PASSIVE);
        }
        if bus.foreign_master.is_some() {
            bits.insert(rtd_ipc_types::FaultBits::FOREIGN_MASTER);
        }
        if self.frame_errors.tripped() {
            bits.insert(rtd_ipc_types::FaultBits::FRAME_ERRORS);
        }
        bits
    }

    /// Steps 4 of the cycle for this joint: missed frames, fault detection, the loop, the reaction. `overruns`
    /// is the loop's overrun window as of this cycle.
    pub(super) fn control(
        &mut self,
        now: Nanos,
        started: Nanos,
        bus: BusCondition,
        overruns: OverrunWindow,
        policy: &FaultPolicy,
    ) -> ControlOutcome {
        let mut out = ControlOutcome::default();
        let mut warnings = WarningBits::empty();
        // Timing first: when a stall also starves the feedback or the following error, the fault record names
        // the stall (and any fault latched while overruns are in the window keeps them, `FaultLatch::latch`).
        (self.cycle_at, self.overruns) = (now, overruns);
        if overruns.recent {
            warnings.insert(WarningBits::OVERRUN);
        }
        // A disabled joint has no current to protect: it only refuses enable while over budget (present_faults).
        if overruns.over_budget && self.drive != DriveState::Disabled {
            out.new_faults += self.raise(Fault::timing(overruns), policy);
        }
        if !self.resolver_fresh {
            self.counters.missed = self.counters.missed.wrapping_add(1);
            out.missed += 1;
        }
        if !self.motor_fresh {
            self.counters.missed = self.counters.missed.wrapping_add(1);
            out.missed += 1;
        }
        if out.missed > 0 {
            warnings.insert(WarningBits::FRAME_LATE);
        }
        if bus.warning {
            warnings.insert(WarningBits::BUS_ERROR_WARNING);
        }
        if self.temperature_c > TEMPERATURE_WARNING_C {
            warnings.insert(WarningBits::MOTOR_TEMPERATURE_HIGH);
        }
        let (vmin, vmax) = self.settings.bus_voltage_range_v;
        if self
            .vbus_v
            .is_some_and(|v| !(vmin..=vmax).contains(&f64::from(v)))
        {
            warnings.insert(WarningBits::BUS_VOLTAGE);
        }

        // Feedback, boards and bus.
        if let Some(silent_ns) = self.silent_ns(now, self.last_resolver_at, started) {
            out.new_faults += self.raise(Fault::ResolverFeedbackLost { silent_ns }, policy);
        }
        if let Some(silent_ns) = self.silent_ns(now, self.last_motor_at, started) {
            out.new_faults += self.raise(Fault::MotorStatusLost { silent_ns }, policy);
        }
        if self.resolver_fresh && self.resolver_faults.intersects(RESOLVER_FAULTS) {
            out.new_faults += self.raise(
                Fault::ResolverBoard {
                    register: self.resolver_faults.bits(),
                },
                policy,
            );
        }
        if self.board_clear_cycles == 0
            && self.motor_fresh
            && (!self.motor_faults.is_empty() || self.motor_state == MotorState::Fault)
        {
            out.new_faults += self.raise(
                Fault::MotorBoard {
                    bits: self.motor_faults.bits(),
                },
                policy,
            );
        }
        if self.board_clear_cycles == 0
            && self.motor_fresh
            && self.motor_faults.contains(MotorFaults::WATCHDOG_EXPIRED)
        {
            out.new_faults += self.raise(Fault::Watchdog, policy);
        }
        if let Some(fault) = self.state_mismatch() {
            out.new_faults += self.raise(fault, policy);
        }
        if self.frame_errors.tripped() {
            out.new_faults += self.raise(
                Fault::FrameErrors {
                    score: self.frame_errors.score(),
                },
                policy,
            );
        } else if self.frame_errors.score() > 0 {
            warnings.insert(WarningBits::FRAME_ERRORS);
        }
        if bus.bus_off {
            out.new_faults += self.raise(Fault::BusOff, policy);
        }
        if bus.error_passive {
            out.new_faults += self.raise(Fault::ErrorPassive, policy);
        }
        if let Some(id) = bus.foreign_master {
            out.new_faults += self.raise(Fault::ForeignMaster { id }, policy);
        }

        // The loop.
        let homed = self.tracker.is_homed();
        let position = self.tracker.position_rad();
        match (self.drive.is_closed_loop(), position) {
            (true, Some(position)) => {
                let (reference, w) = self.motion.update(now, &self.motion_limits());
                warnings.insert(w);
                let fb = self.control.step(&reference, position);
                self.iq_a = fb.iq_a;
                if !reference.is_finite() {
                    out.new_faults += self.raise(
                        Fault::NonFinite {
                            source: NonFiniteSource::Setpoint,
                        },
                        policy,
                    );
                } else if fb.non_finite {
                    out.new_faults += self.raise(
                        Fault::NonFinite {
                            source: NonFiniteSource::ControllerOutput,
                        },
                        policy,
                    );
                }
                let error = reference.position_rad - position;
                let fe = self.settings.following_error;
                let threshold = safety::following_error_threshold(
                    fe.floor_rad,
                    fe.per_speed_s,
                    self.speed.update(reference.velocity_rad_s),
                );
                if error.abs() > threshold {
                    out.new_faults += self.raise(
                        Fault::FollowingError {
                            error_rad: error,
                            threshold_rad: threshold,
                        },
                        policy,
                    );
                } else if error.abs() > 0.5 * threshold {
                    warnings.insert(WarningBits::FOLLOWING_ERROR_HIGH);
                }
                if fb.saturated {
                    warnings.insert(WarningBits::CURRENT_SATURATED);
                }
                if let Some(ns) = self.saturation.update(now, fb.saturated)
                    && ns > u64::try_from(self.settings.saturation_timeout.as_nanos()).unwrap_or(u64::MAX)
                {
                    out.new_faults += self.raise(Fault::CurrentSaturation { saturated_ns: ns }, policy);
                }
                if homed {
                    let l = self.limits;
                    if let Some(f) = self.limit_crossing.update(
                        position,
                        l.position_min_rad,
                        l.position_max_rad,
                        safety::limit_allowance(fe.floor_rad),
                    ) {
                        out.new_faults += self.raise(f, policy);
                    }
                }
            }
            (true, None) => {
                // Enabled without a position cannot happen (enable needs one); treat it as lost feedback.
                let silent_ns = now.saturating_sub(started).as_nanos();
                out.new_faults += self.raise(Fault::ResolverFeedbackLost { silent_ns }, policy);
            }
            (false, _) => {}
        }
        if !self.drive.is_closed_loop() {
            // Disabled or faulted: no current, the reference follows the measurement (bumpless re-enable),
            // saturation and limit history restart.
            self.iq_a = 0.0;
            self.motion.reset_to(position.unwrap_or(0.0));
            self.saturation.update(now, false);
            self.limit_crossing.reset();
            self.speed.reset();
        }
        if !homed {
            warnings.insert(WarningBits::NOT_HOMED);
        }
        self.warnings = warnings;
        // The persisted record holds the turn count: report it again whenever the joint comes to rest on another
        // turn, so a restart finds the current count (a crash in the middle of a move leaves the count of the
        // last rest; the restore check then sees a different motor angle and starts unhomed).
        if let Some(record) = self.tracker.record()
            && self.persisted_turns != Some(record.turns)
            && (self.homing_changed || !self.motion.is_moving())
        {
            self.persisted_turns = Some(record.turns);
            self.homing_changed = true;
        }
        out.homing_changed = core::mem::take(&mut self.homing_changed);
        out
    }

    /// The motor board reports enabled while commanded disabled or the reverse, for longer than the feedback
    /// timeout (a board in its fault state is the motor-board fault's business, not a mismatch). Judged on fresh
    /// status frames only; the status of a cycle answers the previous cycle's command, so a change of command
    /// shows after a cycle or two, well inside the timeout.
    fn state_mismatch(&mut self) -> Option<Fault> {
        if !self.motor_fresh {
            return None;
        }
        let reported_enabled = match self.motor_state {
            MotorState::Enabled => true,
            MotorState::Disabled => false,
            MotorState::Fault => {
                self.state_mismatch.update(Nanos(0), false);
                return None;
            }
        };
        let now = self.last_motor_at?;
        let for_ns = self
            .state_mismatch
            .update(now, reported_enabled != self.commanded_enable)?;
        let timeout = u64::try_from(self.settings.feedback_timeout.as_nanos()).unwrap_or(u64::MAX);
        (for_ns > timeout).then_some(Fault::MotorStateMismatch {
            commanded_enable: self.commanded_enable,
            reported_state: self.motor_state.raw(),
            for_ns,
        })
    }

    /// The command frame of this cycle (zero current and disabled unless closed loop).
    pub(super) fn command_frame(&mut self) -> Option<CanFrame> {
        let enable = self.drive.is_closed_loop();
        self.commanded_enable = enable;
        let iq = if enable { self.iq_a } else { 0.0 };
        let clear = self.board_clear_cycles > 0;
        self.board_clear_cycles = self.board_clear_cycles.saturating_sub(1);
        #[allow(clippy::cast_possible_truncation)] // the wire carries f32 at 1 mA resolution
        let cmd = MotorCommand {
            iq_a: iq as f32,
            enable,
            clear_faults: clear,
            watchdog_ms: self.settings.watchdog_ms,
            counter: self.command_counter,
        };
        self.command_counter = self.command_counter.wrapping_add(1);
        cmd.encode(self.motor_node).ok()
    }

    /// Account for the command frame's send; a joint whose commands cannot be sent for longer than the feedback
    /// timeout latches `TxFailed`.
    pub(super) fn after_send(&mut self, now: Nanos, sent: bool, policy: &FaultPolicy, new_faults: &mut u32) {
        if sent {
            self.counters.tx_frames = self.counters.tx_frames.wrapping_add(1);
            self.last_tx_ok = Some(now);
        } else {
            let since = now.saturating_sub(*self.last_tx_ok.get_or_insert(now));
            if since.as_duration() > self.settings.feedback_timeout {
                *new_faults += self.raise(Fault::TxFailed, policy);
            }
        }
    }

    /// Zero current and disable (shutdown); a fault stays a fault.
    pub(super) fn force_disable(&mut self) {
        if let Ok(d) = self.drive.disable() {
            self.drive = d;
        }
        self.iq_a = 0.0;
    }

    pub(super) fn fill_state(&self, seq: u64, now: Nanos, s: &mut JointState) {
        let position = self.tracker.position_rad().unwrap_or(f64::NAN);
        let r: Reference = self.motion.reference();
        s.seq = seq;
        s.t_ns = now.as_nanos();
        s.position_rad = position;
        s.velocity_rad_s = self.velocity_rad_s;
        s.setpoint_position_rad = r.position_rad;
        s.setpoint_velocity_rad_s = r.velocity_rad_s;
        s.iq_command_a = if self.drive.is_closed_loop() {
            self.iq_a
        } else {
            0.0
        };
        s.iq_measured_a = self.iq_measured_a;
        s.following_error_rad = r.position_rad - position;
        s.faults = self.latch.bits();
        s.warnings = self.warnings;
        s.set_mode(mode_of(self.drive));
        s.set_motion(if self.drive.is_closed_loop() {
            self.motion.kind()
        } else {
            MotionKind::Idle
        });
        s.set_homed(self.tracker.is_homed());
    }
}

/// The IPC mode of a drive state.
pub(super) fn mode_of(state: DriveState) -> JointMode {
    match state {
        DriveState::Disabled => JointMode::Disabled,
        DriveState::Enabled => JointMode::Enabled,
        DriveState::QuickStop => JointMode::QuickStop,
        DriveState::Fault => JointMode::Fault,
    }
}
