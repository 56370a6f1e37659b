//! Command handling for one joint: every command that needs another state, homing or limits is rejected with
//! the typed [`RejectReason`]; an accepted one takes effect in the next cycle.
//!
//! | command      | needs                                                        | effect |
//! |--------------|--------------------------------------------------------------|--------|
//! | enable       | no latched fault; a position and fresh feedback               | bumpless: reference and controller start at the measured position |
//! | disable      | not faulted                                                  | zero current, motor board disabled |
//! | quick-stop   | enabled                                                      | ramp to rest at the acceleration limit, hold |
//! | clear-faults | the causes that can be seen now are gone (feedback, bus, resolver register) | latch cleared, Fault → Disabled, boards asked to clear |
//! | move-to      | enabled; absolute: homed and target within the soft limits; bounds ≤ the joint's | profiled move from the current reference |
//! | jog          | enabled; bounds ≤ the joint's; not further out past a limit   | velocity ramp, deadman |
//! | set-zero     | a position; not moving                                       | homing offset; reference shifted with it |
//! | stream       | enabled; homed; setpoint within limits and bounds, close to the current reference | follow, timeout → ramp to rest |

use rtd_can::time::Nanos;
use rtd_ipc_types::{Command, CommandField, MoveTarget, RejectReason};

use super::bus::BusCondition;
use super::motion::Reference;
use super::profile::MoveProfile;
use super::slot::{BOARD_CLEAR_CYCLES, JointSlot, mode_of};
use super::state_machine::{DriveState, TransitionError};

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

    /// A requested bound, or the joint's; above the joint's is rejected.
    fn bound(requested: Option<f64>, limit: f64, field: CommandField) -> Result<f64, RejectReason> {
        match requested {
            Some(v) if v > limit => Err(RejectReason::LimitExceeded {
                field,
                value: v,
                limit,
            }),
            Some(v) => Ok(v),
            None => Ok(limit),
        }
    }

    fn within_limits(&self, value: f64) -> Result<(), RejectReason> {
        let (min, max) = (self.limits.position_min_rad, self.limits.position_max_rad);
        if (min..=max).contains(&value) {
            Ok(())
        } else {
            Err(RejectReason::OutsideLimits { value, min, max })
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

    /// Apply `command` at `now`. `started` is the engine's first cycle time (for the feedback-age checks).
    pub(super) fn apply(
        &mut self,
        now: Nanos,
        started: Nanos,
        command: &Command,
        bus: BusCondition,
    ) -> Result<(), RejectReason> {
        match *command {
            Command::Enable => {
                let next = self.drive.enable().map_err(|e| self.transition_error(e))?;
                if self.drive == DriveState::Disabled {
                    let present = self.present_faults(now, started, bus);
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
                let present = self.present_faults(now, started, bus);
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
                let v = Self::bound(
                    max_velocity_rad_s,
                    self.limits.velocity_rad_s,
                    CommandField::Velocity,
                )?;
                let a = Self::bound(
                    max_acceleration_rad_s2,
                    self.limits.acceleration_rad_s2,
                    CommandField::Acceleration,
                )?;
                let r = self.motion.reference();
                let homed = self.tracker.is_homed();
                let goal = match target {
                    MoveTarget::Absolute(p) if homed => p,
                    MoveTarget::Absolute(_) => return Err(RejectReason::NotHomed),
                    MoveTarget::Relative(d) => r.position_rad + d,
                };
                if homed {
                    self.within_limits(goal)?;
                }
                let profile = MoveProfile::plan(
                    self.settings.profile,
                    r.position_rad,
                    r.velocity_rad_s,
                    goal,
                    v,
                    a,
                )
                .map_err(|_| RejectReason::InvalidArgument {
                    field: CommandField::Position,
                    value: goal,
                })?;
                self.motion.start_move(now, profile);
                Ok(())
            }
            Command::Jog {
                velocity_rad_s,
                max_acceleration_rad_s2,
                deadman_ms,
            } => {
                self.require_enabled()?;
                Self::finite(CommandField::Velocity, velocity_rad_s)?;
                let vmax = self.limits.velocity_rad_s;
                if velocity_rad_s.abs() > vmax {
                    return Err(RejectReason::LimitExceeded {
                        field: CommandField::Velocity,
                        value: velocity_rad_s,
                        limit: vmax,
                    });
                }
                let a = Self::bound(
                    max_acceleration_rad_s2,
                    self.limits.acceleration_rad_s2,
                    CommandField::Acceleration,
                )?;
                if !self
                    .motion
                    .jog_allowed(velocity_rad_s, &self.limits, self.tracker.is_homed())
                {
                    let r = self.motion.reference();
                    return Err(RejectReason::OutsideLimits {
                        value: r.position_rad,
                        min: self.limits.position_min_rad,
                        max: self.limits.position_max_rad,
                    });
                }
                let deadline =
                    now.saturating_add_duration(core::time::Duration::from_millis(u64::from(deadman_ms)));
                self.motion.jog(velocity_rad_s, a, deadline);
                Ok(())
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
                Self::finite(CommandField::Position, position_rad)?;
                Self::finite(CommandField::Velocity, velocity_rad_s)?;
                Self::finite(CommandField::Acceleration, acceleration_rad_s2)?;
                if !self.tracker.is_homed() {
                    return Err(RejectReason::NotHomed);
                }
                self.within_limits(position_rad)?;
                let l = &self.limits;
                if velocity_rad_s.abs() > l.velocity_rad_s {
                    return Err(RejectReason::LimitExceeded {
                        field: CommandField::Velocity,
                        value: velocity_rad_s,
                        limit: l.velocity_rad_s,
                    });
                }
                if acceleration_rad_s2.abs() > l.acceleration_rad_s2 {
                    return Err(RejectReason::LimitExceeded {
                        field: CommandField::Acceleration,
                        value: acceleration_rad_s2,
                        limit: l.acceleration_rad_s2,
                    });
                }
                // A setpoint further from the current reference than the following-error floor is a jump the
                // joint cannot follow: the planner must start where the joint is.
                let r = self.motion.reference();
                if (position_rad - r.position_rad).abs() > self.settings.following_error.floor_rad {
                    return Err(RejectReason::InvalidArgument {
                        field: CommandField::Position,
                        value: position_rad,
                    });
                }
                let timeout = timeout_ms.map_or(self.settings.command_timeout, |ms| {
                    core::time::Duration::from_millis(u64::from(ms))
                });
                let setpoint = Reference {
                    position_rad,
                    velocity_rad_s,
                    acceleration_rad_s2,
                };
                self.motion
                    .stream(now, setpoint, now.saturating_add_duration(timeout));
                Ok(())
            }
        }
    }
}
