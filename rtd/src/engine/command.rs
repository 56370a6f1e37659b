//! Command handling for one joint: every command that needs another state, homing or limits is rejected with
//! the typed [`RejectReason`]; an accepted one takes effect in the next cycle. This table is the one statement
//! of which command needs what (`Engine::handle_command` points here):
//!
//! | command      | needs                                                        | effect |
//! |--------------|--------------------------------------------------------------|--------|
//! | enable       | no latched fault; no fault cause present now (as for clear-faults); a position | bumpless: reference and controller start at the measured position |
//! | disable      | not faulted                                                  | zero current, motor board disabled |
//! | quick-stop   | enabled                                                      | ramp to rest at the acceleration limit, hold |
//! | clear-faults | the causes that can be seen now are gone (feedback, bus, resolver register, CRC errors, the loop's overruns within budget) | latch cleared, Fault → Disabled, boards asked to clear |
//! | move-to      | enabled; absolute: homed; the target within the position bounds; bounds finite, > 0, ≤ the joint's; the move ends within `MAX_MOVE_DURATION_S` | profiled move from the current reference |
//! | jog          | enabled; velocity and bound ≤ the joint's; deadman 1..=`MAX_DEADMAN_MS`; not further out past a position bound | velocity ramp, deadman |
//! | set-zero     | a position; not moving; not faulted; the position it sets within the soft limits | homing offset; reference shifted with it |
//! | stream       | no other client holds the stream; enabled; homed; setpoint within the soft limits and the joint's velocity and acceleration, within the following-error floor of the reference; timeout 1..=`MAX_STREAM_TIMEOUT_MS` | follow, timeout → ramp to rest |
//! | stream-claim | a client id; nobody else holds the stream, or take-over | the client holds the joint's stream |
//! | stream-release | the client holds the stream                                | nobody holds it |
//!
//! Setpoint samples (the setpoint service) pass the stream's gate as the stream command does, at the control step
//! ([`JointRuntime::apply_setpoint`]); stop events ([`JointRuntime::stop`]) are never refused. The ownership rules are
//! [`super::stream`]'s.
//!
//! The position bounds are the soft limits once the joint is homed and, before, the unhomed travel
//! (`unhomed_travel_rad` either way from where the joint started). Values reach the reference only through
//! the gate of [`super::motion::Motion`] (`start_move`, `jog`, `stream`), which checks them against these
//! bounds; this module decides what the joint's state allows. Non-finite arguments are rejected as
//! [`RejectReason::InvalidArgument`] (the wire form's validation rejects them first; a direct caller might not).

use core::time::Duration;

use rtd_ipc_types::{
    Command, CommandField, MAX_DEADMAN_MS, MAX_STREAM_TIMEOUT_MS, MoveTarget, RejectReason, StopAction,
};
use rtd_time::Nanos;

use super::bus::BusCondition;
use super::motion::Reference;
use super::output::BOARD_CLEAR_CYCLES;
use super::runtime::{JointRuntime, mode_of};
use super::state_machine::{DriveState, TransitionError};
use super::stream::{PendingSetpoint, or_zero};
use super::timing::OverrunWindow;

/// Who sends a command and the joint's conditions when it arrives.
#[derive(Clone, Copy, Debug)]
pub(super) struct CommandContext {
    /// When it arrived.
    pub now: Nanos,
    /// The engine's first cycle time (for the feedback-age checks).
    pub started: Nanos,
    /// The requesting client's id (0 = anonymous).
    pub client: u64,
    /// The joint's bus now.
    pub bus: BusCondition,
    /// The loop's overruns within the window now.
    pub overruns: OverrunWindow,
}

impl JointRuntime {
    fn wrong_mode(&self) -> RejectReason {
        RejectReason::WrongMode {
            mode: mode_of(self.drive),
        }
    }

    fn transition_error(&self, e: TransitionError) -> RejectReason {
        match e {
            TransitionError::Faulted | TransitionError::FaultPersists => RejectReason::Faulted {
                faults: self.latch.bits(),
            },
            TransitionError::WrongState(_) => self.wrong_mode(),
        }
    }

    /// Motion commands run only in Enabled (QuickStop holds until re-enabled, Fault until cleared).
    fn require_enabled(&self) -> Result<(), RejectReason> {
        match self.drive {
            DriveState::Enabled => Ok(()),
            DriveState::Fault => Err(RejectReason::Faulted {
                faults: self.latch.bits(),
            }),
            DriveState::Disabled | DriveState::QuickStop => Err(self.wrong_mode()),
        }
    }

    /// NaN or infinity in an argument (the wire form's validation rejects them; a direct caller might not).
    fn finite(field: CommandField, value: f64) -> Result<f64, RejectReason> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(RejectReason::InvalidArgument { field, value })
        }
    }

    /// A deadman or stream timeout, ms, in `1..=max` (the wire form's rule, for direct callers too).
    fn timeout(ms: u32, max: u32) -> Result<Duration, RejectReason> {
        if (1..=max).contains(&ms) {
            Ok(Duration::from_millis(u64::from(ms)))
        } else {
            Err(RejectReason::InvalidArgument {
                field: CommandField::Timeout,
                value: f64::from(ms),
            })
        }
    }

    /// Apply `command` in `ctx` (one function per command below; the module's table says what each needs).
    pub(super) fn apply(&mut self, ctx: CommandContext, command: &Command) -> Result<(), RejectReason> {
        match *command {
            Command::Enable => self.enable(ctx),
            Command::Disable => self.disable(),
            Command::QuickStop => self.quick_stop(),
            Command::ClearFaults => self.clear_faults(ctx),
            Command::MoveTo {
                target,
                max_velocity_rad_s,
                max_acceleration_rad_s2,
            } => self.move_to(ctx.now, target, max_velocity_rad_s, max_acceleration_rad_s2),
            Command::Jog {
                velocity_rad_s,
                max_acceleration_rad_s2,
                deadman_ms,
            } => self.jog(ctx.now, velocity_rad_s, max_acceleration_rad_s2, deadman_ms),
            Command::SetZero { position_rad } => self.set_zero(position_rad),
            Command::Stream {
                position_rad,
                velocity_rad_s,
                acceleration_rad_s2,
                timeout_ms,
            } => {
                let setpoint = Reference {
                    position_rad,
                    velocity_rad_s,
                    acceleration_rad_s2,
                };
                self.stream_command(ctx, setpoint, timeout_ms)
            }
            Command::StreamClaim { take_over } => self.claim_stream(ctx, take_over),
            Command::StreamRelease => self.stream.release(ctx.client, &mut self.counters),
        }
    }

    /// Bumpless: the reference and the controller start at the measured position.
    fn enable(&mut self, ctx: CommandContext) -> Result<(), RejectReason> {
        let next = self.drive.enable().map_err(|e| self.transition_error(e))?;
        if self.drive == DriveState::Disabled {
            let present = self.present_faults(ctx.now, ctx.started, ctx.bus, ctx.overruns);
            let Some(position) = self.tracker.position_rad() else {
                return Err(RejectReason::NoPosition);
            };
            if !present.is_empty() {
                return Err(RejectReason::Faulted { faults: present });
            }
            // A joint still coasting (re-enabled right after a fault) is caught at its velocity and braked. The
            // reference never starts beyond the velocity limit (a joint that coasts faster, after an overshoot
            // or driven from outside, is pulled back to it at once: found by the engine_commands fuzz target);
            // the observer starts at the velocity the joint really has.
            let velocity = self.feedback.velocity_rad_s;
            let limit = self.limits.velocity_rad_s;
            self.motion.catch(
                position,
                velocity.clamp(-limit, limit),
                self.limits.acceleration_rad_s2,
            );
            self.control.reset_moving(velocity);
        }
        self.drive = next;
        Ok(())
    }

    fn disable(&mut self) -> Result<(), RejectReason> {
        self.drive = self.drive.disable().map_err(|e| self.transition_error(e))?;
        Ok(())
    }

    fn quick_stop(&mut self) -> Result<(), RejectReason> {
        self.drive = self.drive.quick_stop().map_err(|e| self.transition_error(e))?;
        self.motion.stop(self.limits.acceleration_rad_s2);
        Ok(())
    }

    /// Refused while a cause can be seen; else the latch clears, Fault → Disabled, the boards are asked to clear.
    fn clear_faults(&mut self, ctx: CommandContext) -> Result<(), RejectReason> {
        let present = self.present_faults(ctx.now, ctx.started, ctx.bus, ctx.overruns);
        if !present.is_empty() {
            return Err(RejectReason::Faulted {
                faults: present.union(self.latch.bits()),
            });
        }
        if self.drive == DriveState::Fault || !self.latch.is_empty() {
            self.latch.clear();
            if let Some(link) = self.cia402.as_mut() {
                link.latched_emcy = None;
            }
            self.drive = self.drive.clear(true).map_err(|e| self.transition_error(e))?;
            self.output.board_clear_cycles = BOARD_CLEAR_CYCLES;
        }
        Ok(())
    }

    fn move_to(
        &mut self,
        now: Nanos,
        target: MoveTarget,
        max_velocity_rad_s: Option<f64>,
        max_acceleration_rad_s2: Option<f64>,
    ) -> Result<(), RejectReason> {
        self.require_enabled()?;
        let (MoveTarget::Absolute(p) | MoveTarget::Relative(p)) = target;
        Self::finite(CommandField::Position, p)?;
        let limits = self.motion_limits();
        let goal = match target {
            MoveTarget::Absolute(p) if self.tracker.is_homed() => p,
            MoveTarget::Absolute(_) => return Err(RejectReason::NotHomed),
            MoveTarget::Relative(d) => self.motion.reference().position_rad + d,
        };
        self.motion.start_move(
            now,
            self.settings.profile,
            goal,
            max_velocity_rad_s.unwrap_or(limits.velocity_rad_s),
            max_acceleration_rad_s2.unwrap_or(limits.acceleration_rad_s2),
            &limits,
        )
    }

    fn jog(
        &mut self,
        now: Nanos,
        velocity_rad_s: f64,
        max_acceleration_rad_s2: Option<f64>,
        deadman_ms: u32,
    ) -> Result<(), RejectReason> {
        self.require_enabled()?;
        let deadman = Self::timeout(deadman_ms, MAX_DEADMAN_MS)?;
        let limits = self.motion_limits();
        self.motion.jog(
            velocity_rad_s,
            max_acceleration_rad_s2.unwrap_or(limits.acceleration_rad_s2),
            now.saturating_add_duration(deadman),
            &limits,
        )
    }

    fn set_zero(&mut self, position_rad: f64) -> Result<(), RejectReason> {
        Self::finite(CommandField::Position, position_rad)?;
        if self.drive == DriveState::Fault {
            return Err(RejectReason::Faulted {
                faults: self.latch.bits(),
            });
        }
        if self.motion.is_moving() {
            return Err(RejectReason::Busy);
        }
        let before = self.tracker.position_rad().ok_or(RejectReason::NoPosition)?;
        // The joint is where it is: homing that calls it a place outside its soft limits is wrong, and the
        // next absolute move would drive the whole difference at full speed. The reference (held a
        // following error away) shifts with it and must stay inside too.
        let (min, max) = (self.limits.position_min_rad, self.limits.position_max_rad);
        let reference = self.motion.reference().position_rad + (position_rad - before);
        if let Some(position) = [position_rad, reference]
            .into_iter()
            .find(|p| !(min..=max).contains(p))
        {
            return Err(RejectReason::HomingOutsideLimits { position, min, max });
        }
        self.tracker
            .set_zero(position_rad)
            .map_err(|_| RejectReason::NoPosition)?;
        let after = self.tracker.position_rad().ok_or(RejectReason::NoPosition)?;
        self.motion.shift(after - before);
        self.homing_changed = true;
        Ok(())
    }

    /// The request-response stream: needs the claim while another client holds it.
    fn stream_command(
        &mut self,
        ctx: CommandContext,
        setpoint: Reference,
        timeout_ms: Option<u32>,
    ) -> Result<(), RejectReason> {
        self.stream.admit_command(ctx.client)?;
        self.stream_allowed()?;
        let timeout = match timeout_ms {
            None => self.settings.command_timeout,
            Some(ms) => Self::timeout(ms, MAX_STREAM_TIMEOUT_MS)?,
        };
        self.stream_gate(ctx.now, setpoint, timeout)?;
        self.stream.on_command(ctx.now, ctx.client, timeout);
        Ok(())
    }

    fn claim_stream(&mut self, ctx: CommandContext, take_over: bool) -> Result<(), RejectReason> {
        if ctx.client == 0 {
            return Err(RejectReason::InvalidArgument {
                field: CommandField::ClientId,
                value: 0.0,
            });
        }
        let configured = self.settings.command_timeout;
        self.stream
            .claim(ctx.now, ctx.client, take_over, configured, &mut self.counters)
    }

    /// A streamed setpoint needs an enabled, homed joint.
    fn stream_allowed(&self) -> Result<(), RejectReason> {
        self.require_enabled()?;
        if self.tracker.is_homed() {
            Ok(())
        } else {
            Err(RejectReason::NotHomed)
        }
    }

    /// The one gate of a streamed setpoint (stream command and setpoint service), after [`Self::stream_allowed`]:
    /// [`super::motion::Motion::stream`]'s checks; counted applied when taken.
    fn stream_gate(
        &mut self,
        now: Nanos,
        setpoint: Reference,
        timeout: Duration,
    ) -> Result<(), RejectReason> {
        // A setpoint further from the current reference than the following-error floor is a jump the
        // joint cannot follow: the planner must start where the joint is.
        self.motion.stream(
            now,
            setpoint,
            now.saturating_add_duration(timeout),
            self.settings.following_error.floor_rad,
            &self.motion_limits(),
        )?;
        self.counters.setpoints_applied = self.counters.setpoints_applied.wrapping_add(1);
        Ok(())
    }

    /// The setpoint service's pending setpoint at the control step of cycle `seq`: through the stream's gate
    /// (applied, and late past the cycle after the state it answers) or refused; all counted.
    pub(super) fn apply_setpoint(&mut self, now: Nanos, seq: u64, pending: PendingSetpoint) {
        let sp = pending.setpoint;
        let setpoint = Reference {
            position_rad: sp.position_rad,
            velocity_rad_s: sp.velocity_rad_s,
            acceleration_rad_s2: or_zero(sp.acceleration_rad_s2),
        };
        let gate = self
            .stream_allowed()
            .and_then(|()| self.stream_gate(now, setpoint, pending.timeout));
        if gate.is_err() {
            self.counters.setpoints_refused = self.counters.setpoints_refused.wrapping_add(1);
            return;
        }
        if seq > pending.answers_seq.saturating_add(1) {
            self.counters.setpoints_late = self.counters.setpoints_late.wrapping_add(1);
        }
        self.stream.torque_current_a = self.torque_current_a(or_zero(sp.torque_ff_nm));
    }

    /// A joint torque as motor current (τ / (k_t · N)), within the current limit; 0 if the motor constant is not
    /// usable.
    fn torque_current_a(&self, torque_nm: f64) -> f64 {
        let per_amp_nm = self.settings.model.torque_constant_nm_per_a * self.settings.model.gear_ratio;
        let limit = self.settings.limits.current_a;
        if per_amp_nm.is_finite() && per_amp_nm > 0.0 {
            (torque_nm / per_amp_nm).clamp(-limit, limit)
        } else {
            0.0
        }
    }

    /// A stop event: quick-stop (an enabled joint ramps to rest and holds; any other state is left alone) or
    /// disable (zero current now; a fault stays a fault). Never refused.
    pub(super) fn stop(&mut self, action: StopAction) {
        match action {
            StopAction::QuickStop => {
                if let Ok(next) = self.drive.quick_stop() {
                    self.drive = next;
                    self.motion.stop(self.limits.acceleration_rad_s2);
                }
            }
            StopAction::Disable => self.force_disable(),
        }
    }
}
