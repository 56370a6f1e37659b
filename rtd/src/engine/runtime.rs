//! One joint inside the engine, [`JointRuntime`]: its settings and limits, the multi-turn position, the
//! reference generator, the loop, the drive state, the fault latch and counters, and the parts each with one
//! job: [`Feedback`] (what the boards reported), [`Detectors`] (fault detection's state), [`Output`] (the
//! command frame), [`StreamHold`] (the setpoint stream). The frame handlers and the state it publishes are here;
//! the control step is `super::cycle`, detection `super::detect`, commands `super::command`.

use rtd_can::CanFrame;
use rtd_can::protocol::{MotorHealth, MotorStatus, NodeId, ResolverSample};
use rtd_ipc_types::{
    FaultBits, HomingRestore, JointCanCounters, JointMode, JointSetpoint, JointState, MotionKind, WarningBits,
};
use rtd_time::Nanos;

use super::cia402::Cia402Link;
use super::cia402::wire::DriveFrame;
use super::detectors::{Detectors, FaultSet};
use super::feedback::Feedback;
use super::joint::JointLoop;
use super::motion::{Motion, MotionLimits, PositionBounds, Reference};
use super::multiturn::{PositionTracker, RestoreOutcome};
use super::output::Output;
use super::safety::{Fault, FaultLatch, FaultPolicy};
use super::settings::JointSettings;
use super::state_machine::DriveState;
use super::stream::{SampleHeader, StreamHold};
use super::timing::OverrunWindow;

/// One joint inside the engine.
#[derive(Debug)]
pub(super) struct JointRuntime {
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
    pub persisted_turns: Option<i64>,
    pub stream: StreamHold,
    pub feedback: Feedback,
    pub detectors: Detectors,
    pub output: Output,
    /// The warnings of the last cycle.
    pub warnings: WarningBits,
    /// This cycle's time and the loop's overruns within the window then (kept with a fault that latches).
    pub cycle_at: Nanos,
    pub overruns: OverrunWindow,
    /// The joint's CiA 402 drive (`None`: the paper's boards).
    pub cia402: Option<Cia402Link>,
}

impl JointRuntime {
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
        let stream = StreamHold::new(settings.command_timeout);
        let cia402 = settings.drive.cia402().map(|d| {
            Cia402Link::new(
                *d,
                settings.model.gear_ratio,
                settings.model.torque_constant_nm_per_a,
            )
        });
        Self {
            cia402,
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
            stream,
            feedback: Feedback::new(),
            detectors: Detectors::new(period_s),
            output: Output::new(),
            warnings: WarningBits::empty(),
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
        self.feedback.begin_cycle();
    }

    /// Expected frames of this cycle not yet received.
    pub(super) fn missing(&self) -> usize {
        self.feedback.missing()
    }

    fn count_rx(&mut self, late: bool, skipped: bool) {
        self.detectors.frame_errors.on_good();
        let c = &mut self.counters;
        c.rx_frames = c.rx_frames.wrapping_add(1);
        if late {
            c.late = c.late.wrapping_add(1);
        }
        if skipped {
            c.counter_errors = c.counter_errors.wrapping_add(1);
        }
    }

    pub(super) fn on_resolver(&mut self, now: Nanos, sample: ResolverSample, late: bool) {
        let skipped = self
            .feedback
            .on_resolver(now, &sample, late, self.settings.model.gear_ratio);
        self.count_rx(late, skipped);
        self.on_motor_angle(sample.angle_raw, None);
    }

    /// A new motor angle (16 bits per motor turn) for the multi-turn position, and the homing restore's outcome.
    /// A motor angle, and (a drive's) the exact move since the last one.
    fn on_motor_angle(&mut self, angle_raw: u16, step: Option<i64>) {
        if let Some(mut outcome) = self.tracker.update_by(angle_raw, step) {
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
    }

    /// A decoded frame of the joint's CiA 402 drive: TPDO1 is the position feedback (the resolver's place),
    /// TPDO2 the velocity and torque (the motor status's), EMCY and heartbeat the drive's supervision.
    pub(super) fn on_drive_frame(&mut self, now: Nanos, frame: DriveFrame, late: bool) {
        let Some(link) = self.cia402.as_mut() else {
            return;
        };
        link.on_frame(now, frame);
        let link = *link;
        match frame {
            DriveFrame::Tpdo1(t) => {
                self.feedback
                    .on_drive_position(now, late, link.current_a(t.torque));
                self.count_rx(late, false);
                self.on_motor_angle(link.tracker_angle(t.position), link.tracker_step);
            }
            DriveFrame::Tpdo2(t) => {
                self.feedback
                    .on_drive_velocity(now, late, link.joint_velocity_rad_s(t.velocity));
                self.count_rx(late, false);
            }
            DriveFrame::Emcy { .. } | DriveFrame::Heartbeat { .. } => {
                self.detectors.frame_errors.on_good();
                self.counters.rx_frames = self.counters.rx_frames.wrapping_add(1);
            }
        }
    }

    pub(super) fn on_motor_status(&mut self, now: Nanos, status: MotorStatus, late: bool) {
        let skipped = self.feedback.on_motor_status(now, &status, late);
        self.count_rx(late, skipped);
    }

    pub(super) fn on_motor_health(&mut self, health: MotorHealth) {
        self.detectors.frame_errors.on_good();
        self.counters.rx_frames = self.counters.rx_frames.wrapping_add(1);
        self.feedback.on_motor_health(&health);
    }

    /// One setpoint-service entry for this joint (see [`StreamHold::offer`]).
    pub(super) fn offer_setpoint(&mut self, now: Nanos, header: SampleHeader, setpoint: &JointSetpoint) {
        let configured = self.settings.command_timeout;
        self.stream
            .offer(now, header, setpoint, configured, &mut self.counters);
    }

    /// A frame with this joint's id failed its CRC.
    pub(super) fn on_crc_error(&mut self) {
        self.counters.crc_errors = self.counters.crc_errors.wrapping_add(1);
        self.detectors.frame_errors.on_error();
    }

    /// The command frame of this cycle (zero current and disabled unless closed loop).
    pub(super) fn command_frame(&mut self) -> Option<CanFrame> {
        let closed_loop = self.drive.is_closed_loop();
        if let Some(link) = self.cia402.as_mut() {
            let out = &mut self.output;
            out.commanded_enable = closed_loop;
            let clearing = out.board_clear_cycles > 0;
            out.board_clear_cycles = out.board_clear_cycles.saturating_sub(1);
            return link.rpdo(self.cycle_at, closed_loop, clearing, out.iq_a);
        }
        self.output
            .command_frame(self.motor_node, closed_loop, self.settings.watchdog_ms)
    }

    /// Account for the command frame's send; a joint whose commands cannot be sent for longer than the feedback
    /// timeout latches `TxFailed`.
    pub(super) fn after_send(&mut self, now: Nanos, sent: bool, policy: &FaultPolicy, new_faults: &mut u32) {
        if sent {
            self.counters.tx_frames = self.counters.tx_frames.wrapping_add(1);
        }
        if self.output.after_send(now, sent, self.settings.feedback_timeout) {
            *new_faults += self.react(&FaultSet::one(Fault::TxFailed), policy);
        }
    }

    /// Zero current and disable (shutdown, a disable stop); a fault stays a fault.
    pub(super) fn force_disable(&mut self) {
        if let Ok(d) = self.drive.disable() {
            self.drive = d;
        }
        self.output.iq_a = 0.0;
    }

    pub(super) fn fill_state(&self, seq: u64, now: Nanos, s: &mut JointState) {
        let position = self.tracker.position_rad().unwrap_or(f64::NAN);
        let r: Reference = self.motion.reference();
        let closed_loop = self.drive.is_closed_loop();
        s.seq = seq;
        s.t_ns = now.as_nanos();
        s.position_rad = position;
        s.velocity_rad_s = self.feedback.velocity_rad_s;
        s.setpoint_position_rad = r.position_rad;
        s.setpoint_velocity_rad_s = r.velocity_rad_s;
        s.iq_command_a = if closed_loop { self.output.iq_a } else { 0.0 };
        s.iq_measured_a = self.feedback.iq_measured_a;
        s.following_error_rad = r.position_rad - position;
        s.faults = self.latch.bits();
        s.warnings = self.warnings;
        s.set_mode(mode_of(self.drive));
        s.set_motion(if closed_loop {
            self.motion.kind()
        } else {
            MotionKind::Idle
        });
        s.set_homed(self.tracker.is_homed());
        s.set_homing_restore(match self.restore_outcome {
            None => HomingRestore::None,
            Some(RestoreOutcome::Restored) => HomingRestore::Restored,
            Some(RestoreOutcome::Mismatch { .. }) => HomingRestore::AngleMismatch,
            Some(RestoreOutcome::OutsideLimits { .. }) => HomingRestore::OutsideLimits,
        });
        // By reference: `Option<Cia402Link>` by value copied the whole link on every cycle of every joint.
        let emcy = self.cia402.as_ref().and_then(|l| l.latched_emcy);
        s.set_drive_emcy(emcy.filter(|_| self.latch.bits().contains(FaultBits::DRIVE_EMCY)));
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
