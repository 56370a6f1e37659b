//! The code bytes of commands: which command ([`CommandKind`]) and which field a rejection is about
//! ([`CommandField`]). Wire values: append only, never reuse a code.

use crate::UnknownValue;

/// The command kinds (the `kind` byte of [`JointCommand`](crate::JointCommand)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CommandKind {
    /// Disabled → Enabled, or QuickStop → Enabled (bumpless: the setpoint starts at the measured position).
    Enable = 1,
    /// Any non-fault mode → Disabled (zero current, motor board disabled).
    Disable = 2,
    /// Enabled → QuickStop: decelerate at the joint's limit to rest and hold.
    QuickStop = 3,
    /// Fault → Disabled, if the faults' causes are gone.
    ClearFaults = 4,
    /// Profiled move to an absolute or relative position.
    MoveTo = 5,
    /// Move at a velocity until the deadman timeout expires unless renewed.
    Jog = 6,
    /// Homing: the current position becomes the given value (which must lie within the joint's soft limits).
    SetZero = 7,
    /// One streamed setpoint from a planner.
    Stream = 8,
    /// Hold the joint's setpoint stream for the request's `client_id` (the setpoint service's samples of other
    /// clients are then refused for this joint). Refused while another client holds it, unless the take-over flag
    /// is set (an explicit take-over). Needs a non-zero `client_id`.
    StreamClaim = 9,
    /// Give the joint's setpoint stream up (only its holder may); a stream in progress decelerates to rest.
    StreamRelease = 10,
}

impl TryFrom<u8> for CommandKind {
    type Error = UnknownValue;
    fn try_from(v: u8) -> Result<Self, UnknownValue> {
        Ok(match v {
            1 => Self::Enable,
            2 => Self::Disable,
            3 => Self::QuickStop,
            4 => Self::ClearFaults,
            5 => Self::MoveTo,
            6 => Self::Jog,
            7 => Self::SetZero,
            8 => Self::Stream,
            9 => Self::StreamClaim,
            10 => Self::StreamRelease,
            _ => return Err(UnknownValue(v)),
        })
    }
}

impl CommandKind {
    /// Short lower-case name, as tools print it.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Enable => "enable",
            Self::Disable => "disable",
            Self::QuickStop => "quick-stop",
            Self::ClearFaults => "clear-faults",
            Self::MoveTo => "move-to",
            Self::Jog => "jog",
            Self::SetZero => "set-zero",
            Self::Stream => "stream",
            Self::StreamClaim => "stream-claim",
            Self::StreamRelease => "stream-release",
        }
    }
}

impl core::fmt::Display for CommandKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which field of a request an [`RejectReason::InvalidArgument`](crate::RejectReason::InvalidArgument) is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CommandField {
    /// [`JointCommand::flags`](crate::JointCommand::flags).
    Flags = 1,
    /// A reserved byte that must be zero.
    Reserved = 2,
    /// [`JointCommand::position_rad`](crate::JointCommand::position_rad).
    Position = 3,
    /// [`JointCommand::velocity_rad_s`](crate::JointCommand::velocity_rad_s).
    Velocity = 4,
    /// [`JointCommand::acceleration_rad_s2`](crate::JointCommand::acceleration_rad_s2).
    Acceleration = 5,
    /// [`JointCommand::timeout_ms`](crate::JointCommand::timeout_ms).
    Timeout = 6,
    /// [`CommandRequest::client_id`](crate::CommandRequest::client_id) (0 where a stream claim needs an id).
    ClientId = 7,
}

impl TryFrom<u8> for CommandField {
    type Error = UnknownValue;
    fn try_from(v: u8) -> Result<Self, UnknownValue> {
        Ok(match v {
            1 => Self::Flags,
            2 => Self::Reserved,
            3 => Self::Position,
            4 => Self::Velocity,
            5 => Self::Acceleration,
            6 => Self::Timeout,
            7 => Self::ClientId,
            _ => return Err(UnknownValue(v)),
        })
    }
}

impl CommandField {
    /// The field's name in [`JointCommand`](crate::JointCommand).
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Flags => "flags",
            Self::Reserved => "reserved",
            Self::Position => "position_rad",
            Self::Velocity => "velocity_rad_s",
            Self::Acceleration => "acceleration_rad_s2",
            Self::Timeout => "timeout_ms",
            Self::ClientId => "client_id",
        }
    }
}

impl core::fmt::Display for CommandField {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}
