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
//! | stream       | enabled; homed; setpoint within the soft limits and the joint's velocity and acceleration, within the following-error floor of the reference; timeout 1..=`MAX_STREAM_TIMEOUT_MS` | follow, timeout → ramp to rest |
//!
//! The position bounds are the soft limits once the joint is homed and, before, the unhomed travel
//! (`unhomed_travel_rad` either way from where the joint started). Values reach the reference only through
//! the gate of [`super::motion::Motion`] (`start_move`, `jog`, `stream`), which checks them against these
//! bounds; this module decides what the joint's state allows. Non-finite arguments are rejected as
//! [`RejectReason::InvalidArgument`] (the wire form's validation rejects them first; a direct caller might not).

use core::time::Duration;

use rtd_ipc_types::{Command, CommandField, MAX_DEADMAN_MS, MAX_STREAM_TIMEOUT_MS, MoveTarget, RejectReason};
use rtd_time::Nanos;

use super::bus::BusCondition;
use super::motion::Reference;
use super::slot::{BOARD_CLEAR_CYCLES, JointSlot, mode_of};
use super::state_machine::{DriveState, TransitionError};
use super::timing::OverrunWindow;

impl JointSlot {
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

    /// Apply `command` at `now`. `started` is the engine's first cycle time (for the feedback-age checks);
    /// `bus` and `overruns` are the conditions of the joint's bus and of the loop's timing now.
    pub(super) fn apply(
        &mut self,
        now: Nanos,
        started: Nanos,
        command: &Command,
        bus: BusCondition,
        overruns: OverrunWindow,
    ) -> Result<(), RejectReason> {
        match *command {
            Command::Enable => {
                let next = self.drive.enable().map_err(|e| self.transition_error(e))?;
                if self.drive == DriveState::Disabled {
                    let present = self.present_faults(now, started, bus, overruns);
                    let Some(position) = self.tracker.position_rad() else {
                        return Err(RejectReason::Busy);
                    };
                    if !present.is_empty() {
                        return Err(RejectReason::Faulted { faults: present });
                    }
                    self.motion.reset_to(position);
                    self.control.reset();
                }
                self.drive = next;
                Ok(())
            }
            Command::Disable => {
                self.drive = self.drive.disable().map_err(|e| self.transition_error(e))?;
                Ok(())
            }
            Command::QuickStop => {
                self.drive = self.drive.quick_stop().map_err(|e| self.transition_error(e))?;
                self.motion.stop(self.limits.acceleration_rad_s2);
                Ok(())
            }
            Command::ClearFaults => {
                let present = self.present_faults(now, started, bus, overruns);
                if !present.is_empty() {
                    return Err(RejectReason::Faulted {
                        faults: present.union(self.latch.bits()),
                    });
                }
                if self.drive == DriveState::Fault || !self.latch.is_empty() {
                    self.latch.clear();
                    self.drive = self.drive.clear(true).map_err(|e| self.transition_error(e))?;
                    self.board_clear_cycles = BOARD_CLEAR_CYCLES;
                }
                Ok(())
            }
            Command::MoveTo {
                target,
                max_velocity_rad_s,
                max_acceleration_rad_s2,
            } => {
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
            Command::Jog {
                velocity_rad_s,
                max_acceleration_rad_s2,
                deadman_ms,
            } => {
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
            Command::SetZero { position_rad } => {
                Self::finite(CommandField::Position, position_rad)?;
                if self.drive == DriveState::Fault {
                    return Err(RejectReason::Faulted {
                        faults: self.latch.bits(),
                    });
                }
                if self.motion.is_moving() {
                    return Err(RejectReason::Busy);
                }
                let before = self.tracker.position_rad().ok_or(RejectReason::Busy)?;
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
                    .map_err(|_| RejectReason::Busy)?;
                let after = self.tracker.position_rad().ok_or(RejectReason::Busy)?;
                self.motion.shift(after - before);
                self.homing_changed = true;
                Ok(())
            }
            Command::Stream {
                position_rad,
                velocity_rad_s,
                acceleration_rad_s2,
                timeout_ms,
            } => {
                self.require_enabled()?;
                if !self.tracker.is_homed() {
                    return Err(RejectReason::NotHomed);
                }
                let timeout = match timeout_ms {
                    None => self.settings.command_timeout,
                    Some(ms) => Self::timeout(ms, MAX_STREAM_TIMEOUT_MS)?,
                };
                let setpoint = Reference {
                    position_rad,
                    velocity_rad_s,
                    acceleration_rad_s2,
                };
                // A setpoint further from the current reference than the following-error floor is a jump the
                // joint cannot follow: the planner must start where the joint is.
                self.motion.stream(
                    now,
                    setpoint,
                    now.saturating_add_duration(timeout),
                    self.settings.following_error.floor_rad,
                    &self.motion_limits(),
                )
            }
            // Stream ownership needs the requester's client id: being built (issue 12); refused until then.
            Command::StreamClaim { .. } | Command::StreamRelease => Err(RejectReason::UnknownCommand {
                kind: command.kind() as u8,
            }),
        }
    }
}
