//! Commands to one joint: the wire form ([`JointCommand`], [`CommandRequest`]) and the validated form
//! ([`Command`]).
//!
//! The wire form is a `#[repr(C)]` tagged layout: a `kind` byte, a `flags` byte and fixed argument fields
//! whose meaning depends on the kind (table on [`JointCommand`]). It is what a client writes into shared
//! memory and what the daemon receives, so it can hold anything; [`JointCommand::validate`] is the only
//! way to a [`Command`], and it checks everything that does not need the joint's live state (finite
//! numbers, signs, ranges, unknown kinds and flags). The daemon's engine then checks mode, homing and
//! limits and answers with [`crate::CommandReply`].

use iceoryx2::prelude::ZeroCopySend;

use crate::{CommandField, CommandKind, RejectReason, SCHEMA_VERSION};

/// Longest jog deadman accepted, ms. A deadman is a safety timeout: a longer one is not a deadman.
pub const MAX_DEADMAN_MS: u32 = 10_000;

/// Longest stream timeout accepted, ms.
pub const MAX_STREAM_TIMEOUT_MS: u32 = 10_000;

/// Target of a move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MoveTarget {
    /// Absolute joint position, rad (needs a homed joint).
    Absolute(f64),
    /// Offset from the current position setpoint, rad (allowed unhomed, within the joint's unhomed travel).
    Relative(f64),
}

/// A validated command. Limits given as `None` mean "the joint's configured limit"; given limits are
/// finite and positive, and the engine rejects ones above the joint's limit ([`RejectReason::LimitExceeded`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// See [`CommandKind::Enable`].
    Enable,
    /// See [`CommandKind::Disable`].
    Disable,
    /// See [`CommandKind::QuickStop`].
    QuickStop,
    /// See [`CommandKind::ClearFaults`].
    ClearFaults,
    /// See [`CommandKind::MoveTo`].
    MoveTo {
        /// Where to go.
        target: MoveTarget,
        /// Profile velocity limit, rad/s, `> 0`; `None` = the joint's limit.
        max_velocity_rad_s: Option<f64>,
        /// Profile acceleration limit, rad/s², `> 0`; `None` = the joint's limit.
        max_acceleration_rad_s2: Option<f64>,
    },
    /// See [`CommandKind::Jog`]. Renew by sending the same command again before the deadman expires.
    Jog {
        /// Commanded joint velocity, rad/s (any sign; 0 stops).
        velocity_rad_s: f64,
        /// Acceleration limit to reach the velocity and to stop, rad/s², `> 0`; `None` = the joint's limit.
        max_acceleration_rad_s2: Option<f64>,
        /// Deadman timeout, ms, `1..=MAX_DEADMAN_MS`.
        deadman_ms: u32,
    },
    /// See [`CommandKind::SetZero`].
    SetZero {
        /// The value, rad, that the current measured position becomes.
        position_rad: f64,
    },
    /// See [`CommandKind::Stream`].
    Stream {
        /// Position setpoint, rad.
        position_rad: f64,
        /// Velocity setpoint (feedforward), rad/s.
        velocity_rad_s: f64,
        /// Acceleration setpoint (feedforward), rad/s²; 0 if the planner gave none.
        acceleration_rad_s2: f64,
        /// Stream timeout, ms, `1..=MAX_STREAM_TIMEOUT_MS`; `None` = the joint's configured timeout.
        timeout_ms: Option<u32>,
    },
    /// See [`CommandKind::StreamClaim`].
    StreamClaim {
        /// Take the stream over from the client that holds it (an explicit take-over).
        take_over: bool,
    },
    /// See [`CommandKind::StreamRelease`].
    StreamRelease,
}

impl Command {
    /// The kind of this command.
    pub const fn kind(&self) -> CommandKind {
        match self {
            Self::Enable => CommandKind::Enable,
            Self::Disable => CommandKind::Disable,
            Self::QuickStop => CommandKind::QuickStop,
            Self::ClearFaults => CommandKind::ClearFaults,
            Self::MoveTo { .. } => CommandKind::MoveTo,
            Self::Jog { .. } => CommandKind::Jog,
            Self::SetZero { .. } => CommandKind::SetZero,
            Self::Stream { .. } => CommandKind::Stream,
            Self::StreamClaim { .. } => CommandKind::StreamClaim,
            Self::StreamRelease => CommandKind::StreamRelease,
        }
    }
}

/// One command to one joint, wire form (32 bytes). Build it with the constructors or `From<Command>`;
/// read it only through [`JointCommand::validate`].
///
/// | kind          | `position_rad`        | `velocity_rad_s`          | `acceleration_rad_s2`     | `timeout_ms`            | `flags`      |
/// |---------------|-----------------------|---------------------------|---------------------------|-------------------------|--------------|
/// | enable, disable, quick-stop, clear-faults | ignored | ignored          | ignored                   | ignored                 | 0            |
/// | move-to       | target or offset      | limit; 0 or NaN = joint's | limit; 0 or NaN = joint's | ignored                 | [`JointCommand::FLAG_RELATIVE`] |
/// | jog           | ignored               | velocity (finite)         | limit; 0 or NaN = joint's | deadman, 1..=10000 ms   | 0            |
/// | set-zero      | new value of the current position | ignored       | ignored                   | ignored                 | 0            |
/// | stream        | setpoint              | setpoint (finite)         | setpoint; NaN = none (0)  | 0 = joint's, else 1..=10000 ms | 0     |
/// | stream-claim  | ignored               | ignored                   | ignored                   | ignored                 | [`JointCommand::FLAG_TAKE_OVER`] |
/// | stream-release | ignored              | ignored                   | ignored                   | ignored                 | 0            |
///
/// "Ignored" fields should be zero; they are not checked so that a client may reuse a buffer.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.JointCommand.v1")]
#[repr(C)]
pub struct JointCommand {
    /// [`CommandKind`] as `u8`.
    pub kind: u8,
    /// Kind-specific flags ([`JointCommand::FLAG_RELATIVE`]); unknown bits are rejected.
    pub flags: u8,
    /// Must be zero.
    pub reserved: [u8; 2],
    /// Jog deadman or stream timeout, ms (see the table).
    pub timeout_ms: u32,
    /// Position argument, rad (see the table).
    pub position_rad: f64,
    /// Velocity argument, rad/s (see the table).
    pub velocity_rad_s: f64,
    /// Acceleration argument, rad/s² (see the table).
    pub acceleration_rad_s2: f64,
}

const _: () = assert!(core::mem::size_of::<JointCommand>() == 32);
const _: () = assert!(core::mem::align_of::<JointCommand>() == 8);

impl JointCommand {
    /// Move-to flag: `position_rad` is an offset from the current position setpoint.
    pub const FLAG_RELATIVE: u8 = 1 << 0;
    /// Stream-claim flag: take the stream over from the client that holds it.
    pub const FLAG_TAKE_OVER: u8 = 1 << 0;

    const fn bare(kind: CommandKind) -> Self {
        Self {
            kind: kind as u8,
            flags: 0,
            reserved: [0; 2],
            timeout_ms: 0,
            position_rad: 0.0,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
        }
    }

    /// Enable the joint.
    pub const fn enable() -> Self {
        Self::bare(CommandKind::Enable)
    }
    /// Disable the joint.
    pub const fn disable() -> Self {
        Self::bare(CommandKind::Disable)
    }
    /// Quick-stop the joint.
    pub const fn quick_stop() -> Self {
        Self::bare(CommandKind::QuickStop)
    }
    /// Clear latched faults.
    pub const fn clear_faults() -> Self {
        Self::bare(CommandKind::ClearFaults)
    }
    /// Move to `target`; limits in rad/s and rad/s², 0 or NaN = the joint's limit.
    pub const fn move_to(target: MoveTarget, max_velocity_rad_s: f64, max_acceleration_rad_s2: f64) -> Self {
        let (flags, position_rad) = match target {
            MoveTarget::Absolute(p) => (0, p),
            MoveTarget::Relative(p) => (Self::FLAG_RELATIVE, p),
        };
        Self {
            flags,
            position_rad,
            velocity_rad_s: max_velocity_rad_s,
            acceleration_rad_s2: max_acceleration_rad_s2,
            ..Self::bare(CommandKind::MoveTo)
        }
    }
    /// Jog at `velocity_rad_s` for at most `deadman_ms` unless renewed; acceleration 0 or NaN = the joint's limit.
    pub const fn jog(velocity_rad_s: f64, max_acceleration_rad_s2: f64, deadman_ms: u32) -> Self {
        Self {
            timeout_ms: deadman_ms,
            velocity_rad_s,
            acceleration_rad_s2: max_acceleration_rad_s2,
            ..Self::bare(CommandKind::Jog)
        }
    }
    /// Homing: the current position becomes `position_rad`.
    pub const fn set_zero(position_rad: f64) -> Self {
        Self {
            position_rad,
            ..Self::bare(CommandKind::SetZero)
        }
    }
    /// One streamed setpoint; acceleration NaN = none; `timeout_ms` 0 = the joint's configured timeout.
    pub const fn stream(
        position_rad: f64,
        velocity_rad_s: f64,
        acceleration_rad_s2: f64,
        timeout_ms: u32,
    ) -> Self {
        Self {
            timeout_ms,
            position_rad,
            velocity_rad_s,
            acceleration_rad_s2,
            ..Self::bare(CommandKind::Stream)
        }
    }

    /// Hold the joint's setpoint stream (for the request's `client_id`); `take_over` takes it from its holder.
    pub const fn stream_claim(take_over: bool) -> Self {
        Self {
            flags: if take_over { Self::FLAG_TAKE_OVER } else { 0 },
            ..Self::bare(CommandKind::StreamClaim)
        }
    }
    /// Give the joint's setpoint stream up.
    pub const fn stream_release() -> Self {
        Self::bare(CommandKind::StreamRelease)
    }

    /// Check the wire form and turn it into a [`Command`]. Pure: no joint state is consulted.
    ///
    /// # Errors
    /// [`RejectReason::UnknownCommand`] for an unknown kind; [`RejectReason::InvalidArgument`] naming the
    /// field for unknown flags, non-zero reserved bytes, non-finite or negative values, out-of-range timeouts.
    pub fn validate(&self) -> Result<Command, RejectReason> {
        let kind =
            CommandKind::try_from(self.kind).map_err(|e| RejectReason::UnknownCommand { kind: e.0 })?;
        if self.reserved != [0; 2] {
            return Err(invalid(
                CommandField::Reserved,
                f64::from(self.reserved[0] | self.reserved[1]),
            ));
        }
        let allowed_flags = match kind {
            CommandKind::MoveTo => Self::FLAG_RELATIVE,
            CommandKind::StreamClaim => Self::FLAG_TAKE_OVER,
            _ => 0,
        };
        if self.flags & !allowed_flags != 0 {
            return Err(invalid(CommandField::Flags, f64::from(self.flags)));
        }
        Ok(match kind {
            CommandKind::Enable => Command::Enable,
            CommandKind::Disable => Command::Disable,
            CommandKind::QuickStop => Command::QuickStop,
            CommandKind::ClearFaults => Command::ClearFaults,
            CommandKind::MoveTo => {
                let p = finite(CommandField::Position, self.position_rad)?;
                Command::MoveTo {
                    target: if self.flags & Self::FLAG_RELATIVE != 0 {
                        MoveTarget::Relative(p)
                    } else {
                        MoveTarget::Absolute(p)
                    },
                    max_velocity_rad_s: optional_limit(CommandField::Velocity, self.velocity_rad_s)?,
                    max_acceleration_rad_s2: optional_limit(
                        CommandField::Acceleration,
                        self.acceleration_rad_s2,
                    )?,
                }
            }
            CommandKind::Jog => Command::Jog {
                velocity_rad_s: finite(CommandField::Velocity, self.velocity_rad_s)?,
                max_acceleration_rad_s2: optional_limit(
                    CommandField::Acceleration,
                    self.acceleration_rad_s2,
                )?,
                deadman_ms: timeout(self.timeout_ms, MAX_DEADMAN_MS)?,
            },
            CommandKind::SetZero => Command::SetZero {
                position_rad: finite(CommandField::Position, self.position_rad)?,
            },
            CommandKind::Stream => Command::Stream {
                position_rad: finite(CommandField::Position, self.position_rad)?,
                velocity_rad_s: finite(CommandField::Velocity, self.velocity_rad_s)?,
                acceleration_rad_s2: if self.acceleration_rad_s2.is_nan() {
                    0.0
                } else {
                    finite(CommandField::Acceleration, self.acceleration_rad_s2)?
                },
                timeout_ms: match self.timeout_ms {
                    0 => None,
                    t => Some(timeout(t, MAX_STREAM_TIMEOUT_MS)?),
                },
            },
            CommandKind::StreamClaim => Command::StreamClaim {
                take_over: self.flags & Self::FLAG_TAKE_OVER != 0,
            },
            CommandKind::StreamRelease => Command::StreamRelease,
        })
    }
}

impl From<Command> for JointCommand {
    fn from(c: Command) -> Self {
        match c {
            Command::Enable => Self::enable(),
            Command::Disable => Self::disable(),
            Command::QuickStop => Self::quick_stop(),
            Command::ClearFaults => Self::clear_faults(),
            Command::MoveTo {
                target,
                max_velocity_rad_s,
                max_acceleration_rad_s2,
            } => Self::move_to(
                target,
                max_velocity_rad_s.unwrap_or(0.0),
                max_acceleration_rad_s2.unwrap_or(0.0),
            ),
            Command::Jog {
                velocity_rad_s,
                max_acceleration_rad_s2,
                deadman_ms,
            } => Self::jog(velocity_rad_s, max_acceleration_rad_s2.unwrap_or(0.0), deadman_ms),
            Command::SetZero { position_rad } => Self::set_zero(position_rad),
            Command::Stream {
                position_rad,
                velocity_rad_s,
                acceleration_rad_s2,
                timeout_ms,
            } => Self::stream(
                position_rad,
                velocity_rad_s,
                acceleration_rad_s2,
                timeout_ms.unwrap_or(0),
            ),
            Command::StreamClaim { take_over } => Self::stream_claim(take_over),
            Command::StreamRelease => Self::stream_release(),
        }
    }
}

fn invalid(field: CommandField, value: f64) -> RejectReason {
    RejectReason::InvalidArgument { field, value }
}

fn finite(field: CommandField, v: f64) -> Result<f64, RejectReason> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(field, v))
    }
}

/// 0 or NaN → `None` (the joint's limit); finite and positive → `Some`; anything else is invalid.
fn optional_limit(field: CommandField, v: f64) -> Result<Option<f64>, RejectReason> {
    if v.is_nan() || v == 0.0 {
        Ok(None)
    } else if v.is_finite() && v > 0.0 {
        Ok(Some(v))
    } else {
        Err(invalid(field, v))
    }
}

fn timeout(ms: u32, max: u32) -> Result<u32, RejectReason> {
    if (1..=max).contains(&ms) {
        Ok(ms)
    } else {
        Err(invalid(CommandField::Timeout, f64::from(ms)))
    }
}

/// Request payload of [`crate::service::COMMAND`]: a command for one joint (48 bytes).
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.CommandRequest.v2")]
#[repr(C)]
pub struct CommandRequest {
    /// The client's [`SCHEMA_VERSION`]; the daemon rejects others with [`RejectReason::SchemaMismatch`].
    pub schema_version: u32,
    /// Joint index, `0..joint_count` (order of the daemon's configuration and of [`crate::DaemonInfo::joints`]).
    pub joint: u16,
    /// Must be zero.
    pub reserved: [u8; 2],
    /// The sending client's id, random per connection (`rtd_ipc::Client` draws it); 0 = anonymous. A stream claim
    /// is held by it, and the setpoint service's samples carry it ([`crate::SetpointSample::client_id`]).
    pub client_id: u64,
    /// The command.
    pub command: JointCommand,
}

const _: () = assert!(core::mem::size_of::<CommandRequest>() == 48);

impl CommandRequest {
    /// A request for joint index `joint` with this crate's schema version, from an anonymous client (id 0).
    pub const fn new(joint: u16, command: JointCommand) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            joint,
            reserved: [0; 2],
            client_id: 0,
            command,
        }
    }

    /// The same request from client `client_id`.
    pub const fn from_client(self, client_id: u64) -> Self {
        Self { client_id, ..self }
    }

    /// Everything that can be checked without the joint's live state: schema, joint index against
    /// `joint_count`, reserved bytes, then [`JointCommand::validate`]. Returns the joint index and the command.
    ///
    /// # Errors
    /// [`RejectReason::SchemaMismatch`], [`RejectReason::UnknownJoint`], or those of [`JointCommand::validate`].
    pub fn validate(&self, joint_count: u16) -> Result<(u16, Command), RejectReason> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(RejectReason::SchemaMismatch {
                expected: SCHEMA_VERSION,
                got: self.schema_version,
            });
        }
        if self.joint >= joint_count {
            return Err(RejectReason::UnknownJoint {
                joint: self.joint,
                joint_count,
            });
        }
        if self.reserved != [0; 2] {
            return Err(invalid(
                CommandField::Reserved,
                f64::from(self.reserved[0] | self.reserved[1]),
            ));
        }
        let command = self.command.validate()?;
        if matches!(command, Command::StreamClaim { .. } | Command::StreamRelease) && self.client_id == 0 {
            return Err(invalid(CommandField::ClientId, 0.0));
        }
        Ok((self.joint, command))
    }
}

#[cfg(test)]
mod tests;
