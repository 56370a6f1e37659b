//! Replies to commands: the typed [`RejectReason`] and its wire form [`CommandReply`].
//!
//! The reason is encoded as a code byte plus fixed detail slots (`u8`, `u32` and `f64` values, never
//! strings), so the daemon builds a reply without allocating and a tool prints it with `Display`.
//! Decoding never fails: bytes that do not form a known reason decode to [`RejectReason::Malformed`].

use iceoryx2::prelude::ZeroCopySend;

use crate::{CommandField, FaultBits, JointMode};

/// Why a command was not accepted.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum RejectReason {
    /// The joint index is not configured.
    UnknownJoint {
        /// The requested index.
        joint: u16,
        /// Joints configured.
        joint_count: u16,
    },
    /// The command needs another mode (e.g. a move while disabled).
    WrongMode {
        /// The joint's mode when the command arrived.
        mode: JointMode,
    },
    /// Absolute moves need a homed joint.
    NotHomed,
    /// A target outside the joint's soft position limits.
    OutsideLimits {
        /// The requested (absolute) target, rad.
        value: f64,
        /// Lower soft limit, rad.
        min: f64,
        /// Upper soft limit, rad.
        max: f64,
    },
    /// Homing (set-zero, `jog home --at`) would put the joint's current position outside its soft limits.
    HomingOutsideLimits {
        /// The position the joint (or its held setpoint) would have after homing, rad.
        position: f64,
        /// Lower soft limit, rad.
        min: f64,
        /// Upper soft limit, rad.
        max: f64,
    },
    /// A target of an unhomed joint beyond its unhomed travel (`[joint.limits]` `unhomed_travel_rad` around the
    /// position it started at): an unhomed joint does not know where its limits are.
    OutsideTravel {
        /// The requested target (in the unhomed coordinates), rad.
        value: f64,
        /// Lower end of the travel, rad.
        min: f64,
        /// Upper end of the travel, rad.
        max: f64,
    },
    /// The planned move would not finish in time (bounds far below the joint's limits, or not finite).
    ProfileTooLong {
        /// The planned duration, s (may be infinite or NaN).
        duration_s: f64,
        /// The longest move the daemon plans, s.
        max_s: f64,
    },
    /// A requested velocity or acceleration limit above the joint's configured one.
    LimitExceeded {
        /// Which argument.
        field: CommandField,
        /// The requested value.
        value: f64,
        /// The joint's limit.
        limit: f64,
    },
    /// A malformed argument (non-finite, negative, out of range, unknown flag, reserved byte set).
    InvalidArgument {
        /// Which field.
        field: CommandField,
        /// The offending value (flags and bytes as numbers).
        value: f64,
    },
    /// The `kind` byte is not a command.
    UnknownCommand {
        /// The received byte.
        kind: u8,
    },
    /// Faults are latched (clear them first), or clear-faults found their causes still present.
    Faulted {
        /// The latched faults.
        faults: FaultBits,
    },
    /// The joint cannot take this command now (e.g. set-zero while moving).
    Busy,
    /// The joint has no position yet (no resolver sample since start, or its multi-turn count was lost): enable
    /// and set-zero need one.
    NoPosition,
    /// The client was built against another [`crate::SCHEMA_VERSION`].
    SchemaMismatch {
        /// The daemon's schema version.
        expected: u32,
        /// The request's schema version.
        got: u32,
    },
    /// The daemon's command queue to the RT thread was full.
    QueueFull,
    /// The RT thread did not answer within the daemon's command timeout.
    Timeout,
    /// The daemon is shutting down.
    ShuttingDown,
    /// Another client holds the joint's setpoint stream (claim with the take-over flag to take it).
    StreamHeld {
        /// The holder's [`crate::CommandRequest::client_id`].
        holder: u64,
    },
    /// A stream release, or a streamed setpoint, from a client that does not hold the joint's stream.
    NotStreamHolder {
        /// The holder's client id, 0 if nobody holds it.
        holder: u64,
    },
    /// The reply's bytes do not form a known reason (a newer daemon, or corruption).
    Malformed {
        /// The reply's status byte.
        status: u8,
        /// The reply's reason byte.
        code: u8,
    },
}

impl core::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::UnknownJoint { joint, joint_count } => {
                write!(
                    f,
                    "unknown joint index {joint} (the daemon has {joint_count} joints)"
                )
            }
            Self::WrongMode { mode } => write!(f, "not allowed in mode {mode}"),
            Self::NotHomed => f.write_str("joint is not homed (absolute moves need set-zero first)"),
            Self::OutsideLimits { value, min, max } => {
                write!(
                    f,
                    "target {value} rad is outside the soft limits [{min}, {max}] rad"
                )
            }
            Self::HomingOutsideLimits { position, min, max } => write!(
                f,
                "homing would put the joint at {position} rad, outside the soft limits [{min}, {max}] rad"
            ),
            Self::OutsideTravel { value, min, max } => write!(
                f,
                "target {value} rad is beyond the unhomed travel [{min}, {max}] rad (home the joint first)"
            ),
            Self::ProfileTooLong { duration_s, max_s } => write!(
                f,
                "the move would take {duration_s} s, more than {max_s} s: raise its velocity or acceleration bound"
            ),
            Self::LimitExceeded { field, value, limit } => {
                write!(f, "{field} {value} exceeds the joint's limit {limit}")
            }
            Self::InvalidArgument { field, value } => write!(f, "invalid {field}: {value}"),
            Self::UnknownCommand { kind } => write!(f, "unknown command kind {kind}"),
            Self::Faulted { faults } => write!(f, "faults latched: {faults}"),
            Self::Busy => f.write_str("joint busy"),
            Self::NoPosition => f.write_str("joint has no position yet (no resolver sample received)"),
            Self::SchemaMismatch { expected, got } => {
                write!(f, "schema version {got} does not match the daemon's {expected}")
            }
            Self::QueueFull => f.write_str("daemon command queue full"),
            Self::Timeout => f.write_str("the control thread did not answer in time"),
            Self::ShuttingDown => f.write_str("daemon shutting down"),
            Self::StreamHeld { holder } => write!(
                f,
                "client {holder:#x} holds the joint's setpoint stream (claim with take-over to take it)"
            ),
            Self::NotStreamHolder { holder: 0 } => {
                f.write_str("nobody holds the joint's setpoint stream (claim it first)")
            }
            Self::NotStreamHolder { holder } => {
                write!(
                    f,
                    "client {holder:#x} holds the joint's setpoint stream, not this client"
                )
            }
            Self::Malformed { status, code } => write!(f, "malformed reply (status {status}, reason {code})"),
        }
    }
}

impl core::error::Error for RejectReason {}

/// Response payload of [`crate::service::COMMAND`] (40 bytes). Build with [`CommandReply::accepted`]
/// or [`CommandReply::rejected`]; read with [`CommandReply::outcome`].
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.CommandReply.v1")]
#[repr(C)]
pub struct CommandReply {
    status: u8,
    reason: u8,
    arg_u8: u8,
    _reserved: u8,
    joint: u16,
    arg_u16: u16,
    arg_u32: [u32; 2],
    arg_f64: [f64; 3],
}

const _: () = assert!(core::mem::size_of::<CommandReply>() == 40);
const _: () = assert!(core::mem::align_of::<CommandReply>() == 8);

const STATUS_ACCEPTED: u8 = 0;
const STATUS_REJECTED: u8 = 1;

// Reason codes on the wire. Append only; never reuse a code.
const R_UNKNOWN_JOINT: u8 = 1;
const R_WRONG_MODE: u8 = 2;
const R_NOT_HOMED: u8 = 3;
const R_OUTSIDE_LIMITS: u8 = 4;
const R_LIMIT_EXCEEDED: u8 = 5;
const R_INVALID_ARGUMENT: u8 = 6;
const R_UNKNOWN_COMMAND: u8 = 7;
const R_FAULTED: u8 = 8;
const R_BUSY: u8 = 9;
const R_SCHEMA_MISMATCH: u8 = 10;
const R_QUEUE_FULL: u8 = 11;
const R_TIMEOUT: u8 = 12;
const R_SHUTTING_DOWN: u8 = 13;
const R_HOMING_OUTSIDE_LIMITS: u8 = 14;
const R_OUTSIDE_TRAVEL: u8 = 15;
const R_PROFILE_TOO_LONG: u8 = 16;
const R_STREAM_HELD: u8 = 17;
const R_NOT_STREAM_HOLDER: u8 = 18;
const R_NO_POSITION: u8 = 19;

impl CommandReply {
    const EMPTY: Self = Self {
        status: 0,
        reason: 0,
        arg_u8: 0,
        _reserved: 0,
        joint: 0,
        arg_u16: 0,
        arg_u32: [0; 2],
        arg_f64: [0.0; 3],
    };

    /// The command for joint index `joint` was accepted.
    pub const fn accepted(joint: u16) -> Self {
        Self {
            status: STATUS_ACCEPTED,
            joint,
            ..Self::EMPTY
        }
    }

    /// The command for joint index `joint` was rejected for `reason`.
    pub fn rejected(joint: u16, reason: RejectReason) -> Self {
        let mut r = Self {
            status: STATUS_REJECTED,
            joint,
            ..Self::EMPTY
        };
        match reason {
            RejectReason::UnknownJoint {
                joint: j,
                joint_count,
            } => {
                r.reason = R_UNKNOWN_JOINT;
                r.joint = j;
                r.arg_u16 = joint_count;
            }
            RejectReason::WrongMode { mode } => {
                r.reason = R_WRONG_MODE;
                r.arg_u8 = mode as u8;
            }
            RejectReason::NotHomed => r.reason = R_NOT_HOMED,
            RejectReason::OutsideLimits { value, min, max } => {
                r.reason = R_OUTSIDE_LIMITS;
                r.arg_f64 = [value, min, max];
            }
            RejectReason::HomingOutsideLimits { position, min, max } => {
                r.reason = R_HOMING_OUTSIDE_LIMITS;
                r.arg_f64 = [position, min, max];
            }
            RejectReason::OutsideTravel { value, min, max } => {
                r.reason = R_OUTSIDE_TRAVEL;
                r.arg_f64 = [value, min, max];
            }
            RejectReason::ProfileTooLong { duration_s, max_s } => {
                r.reason = R_PROFILE_TOO_LONG;
                r.arg_f64 = [duration_s, max_s, 0.0];
            }
            RejectReason::LimitExceeded { field, value, limit } => {
                r.reason = R_LIMIT_EXCEEDED;
                r.arg_u8 = field as u8;
                r.arg_f64 = [value, limit, 0.0];
            }
            RejectReason::InvalidArgument { field, value } => {
                r.reason = R_INVALID_ARGUMENT;
                r.arg_u8 = field as u8;
                r.arg_f64[0] = value;
            }
            RejectReason::UnknownCommand { kind } => {
                r.reason = R_UNKNOWN_COMMAND;
                r.arg_u8 = kind;
            }
            RejectReason::Faulted { faults } => {
                r.reason = R_FAULTED;
                r.arg_u32[0] = faults.bits();
            }
            RejectReason::Busy => r.reason = R_BUSY,
            RejectReason::NoPosition => r.reason = R_NO_POSITION,
            RejectReason::SchemaMismatch { expected, got } => {
                r.reason = R_SCHEMA_MISMATCH;
                r.arg_u32 = [expected, got];
            }
            RejectReason::QueueFull => r.reason = R_QUEUE_FULL,
            RejectReason::Timeout => r.reason = R_TIMEOUT,
            RejectReason::ShuttingDown => r.reason = R_SHUTTING_DOWN,
            RejectReason::StreamHeld { holder } => {
                r.reason = R_STREAM_HELD;
                r.arg_u32 = split(holder);
            }
            RejectReason::NotStreamHolder { holder } => {
                r.reason = R_NOT_STREAM_HOLDER;
                r.arg_u32 = split(holder);
            }
            RejectReason::Malformed { status, code } => {
                // Passing a decoded Malformed on keeps its bytes; it decodes to itself again.
                r.status = status;
                r.reason = code;
            }
        }
        r
    }

    /// The joint index the reply is about.
    pub const fn joint(&self) -> u16 {
        self.joint
    }

    /// True if the command was accepted.
    pub const fn is_accepted(&self) -> bool {
        self.status == STATUS_ACCEPTED && self.reason == 0
    }

    /// `Ok(())` if accepted, else the decoded reason.
    ///
    /// # Errors
    /// The [`RejectReason`]; [`RejectReason::Malformed`] if the bytes form no known reason.
    pub fn outcome(&self) -> Result<(), RejectReason> {
        if self.is_accepted() {
            return Ok(());
        }
        let malformed = RejectReason::Malformed {
            status: self.status,
            code: self.reason,
        };
        if self.status != STATUS_REJECTED {
            return Err(malformed);
        }
        let [f0, f1, f2] = self.arg_f64;
        let field = CommandField::try_from(self.arg_u8);
        Err(match self.reason {
            R_UNKNOWN_JOINT => RejectReason::UnknownJoint {
                joint: self.joint,
                joint_count: self.arg_u16,
            },
            R_WRONG_MODE => match JointMode::try_from(self.arg_u8) {
                Ok(mode) => RejectReason::WrongMode { mode },
                Err(_) => malformed,
            },
            R_NOT_HOMED => RejectReason::NotHomed,
            R_OUTSIDE_LIMITS => RejectReason::OutsideLimits {
                value: f0,
                min: f1,
                max: f2,
            },
            R_HOMING_OUTSIDE_LIMITS => RejectReason::HomingOutsideLimits {
                position: f0,
                min: f1,
                max: f2,
            },
            R_OUTSIDE_TRAVEL => RejectReason::OutsideTravel {
                value: f0,
                min: f1,
                max: f2,
            },
            R_PROFILE_TOO_LONG => RejectReason::ProfileTooLong {
                duration_s: f0,
                max_s: f1,
            },
            R_LIMIT_EXCEEDED => match field {
                Ok(field) => RejectReason::LimitExceeded {
                    field,
                    value: f0,
                    limit: f1,
                },
                Err(_) => malformed,
            },
            R_INVALID_ARGUMENT => match field {
                Ok(field) => RejectReason::InvalidArgument { field, value: f0 },
                Err(_) => malformed,
            },
            R_UNKNOWN_COMMAND => RejectReason::UnknownCommand { kind: self.arg_u8 },
            R_FAULTED => RejectReason::Faulted {
                faults: FaultBits::from_bits_retain(self.arg_u32[0]),
            },
            R_BUSY => RejectReason::Busy,
            R_NO_POSITION => RejectReason::NoPosition,
            R_SCHEMA_MISMATCH => RejectReason::SchemaMismatch {
                expected: self.arg_u32[0],
                got: self.arg_u32[1],
            },
            R_QUEUE_FULL => RejectReason::QueueFull,
            R_TIMEOUT => RejectReason::Timeout,
            R_SHUTTING_DOWN => RejectReason::ShuttingDown,
            R_STREAM_HELD => RejectReason::StreamHeld {
                holder: join(self.arg_u32),
            },
            R_NOT_STREAM_HOLDER => RejectReason::NotStreamHolder {
                holder: join(self.arg_u32),
            },
            _ => malformed,
        })
    }
}

/// Length of [`CommandReply::to_le_bytes`].
pub const REPLY_BYTES: usize = 40;

impl CommandReply {
    /// The reply's fields as little-endian bytes in their layout order, for a transport that carries replies
    /// beyond shared memory (rtd-bridge's tether): the reason codes stay defined here only.
    pub fn to_le_bytes(&self) -> [u8; REPLY_BYTES] {
        let mut b = [0u8; REPLY_BYTES];
        b[0] = self.status;
        b[1] = self.reason;
        b[2] = self.arg_u8;
        b[4..6].copy_from_slice(&self.joint.to_le_bytes());
        b[6..8].copy_from_slice(&self.arg_u16.to_le_bytes());
        for (i, w) in self.arg_u32.iter().enumerate() {
            b[8 + 4 * i..12 + 4 * i].copy_from_slice(&w.to_le_bytes());
        }
        for (i, v) in self.arg_f64.iter().enumerate() {
            b[16 + 8 * i..24 + 8 * i].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// The reply [`CommandReply::to_le_bytes`] wrote. Never fails: bytes that form no known reason read as
    /// [`RejectReason::Malformed`] through [`CommandReply::outcome`], as in shared memory.
    pub fn from_le_bytes(b: &[u8; REPLY_BYTES]) -> Self {
        let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let f64_at = |i: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&b[i..i + 8]);
            f64::from_le_bytes(w)
        };
        Self {
            status: b[0],
            reason: b[1],
            arg_u8: b[2],
            _reserved: 0,
            joint: u16::from_le_bytes([b[4], b[5]]),
            arg_u16: u16::from_le_bytes([b[6], b[7]]),
            arg_u32: [u32_at(8), u32_at(12)],
            arg_f64: [f64_at(16), f64_at(24), f64_at(32)],
        }
    }
}

/// A client id in the two `u32` slots, low word first.
const fn split(id: u64) -> [u32; 2] {
    [id as u32, (id >> 32) as u32]
}

const fn join(words: [u32; 2]) -> u64 {
    words[0] as u64 | (words[1] as u64) << 32
}

/// `joint N: accepted` or `joint N: rejected: <reason>`.
impl core::fmt::Display for CommandReply {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.outcome() {
            Ok(()) => write!(f, "joint {}: accepted", self.joint),
            Err(e) => write!(f, "joint {}: rejected: {e}", self.joint),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn private_field_offsets_are_pinned() {
        use core::mem::offset_of;
        assert_eq!(offset_of!(CommandReply, status), 0);
        assert_eq!(offset_of!(CommandReply, reason), 1);
        assert_eq!(offset_of!(CommandReply, arg_u8), 2);
        assert_eq!(offset_of!(CommandReply, joint), 4);
        assert_eq!(offset_of!(CommandReply, arg_u16), 6);
        assert_eq!(offset_of!(CommandReply, arg_u32), 8);
        assert_eq!(offset_of!(CommandReply, arg_f64), 16);
        // Reason codes are wire values: append only.
        assert_eq!([R_UNKNOWN_JOINT, R_WRONG_MODE, R_SHUTTING_DOWN], [1, 2, 13]);
        assert_eq!(
            [R_HOMING_OUTSIDE_LIMITS, R_OUTSIDE_TRAVEL, R_PROFILE_TOO_LONG],
            [14, 15, 16]
        );
        assert_eq!([R_STREAM_HELD, R_NOT_STREAM_HOLDER, R_NO_POSITION], [17, 18, 19]);
    }

    #[test]
    fn the_byte_form_round_trips() {
        for r in [
            CommandReply::accepted(3),
            CommandReply::rejected(
                1,
                RejectReason::StreamHeld {
                    holder: 0x1234_5678_9abc_def0,
                },
            ),
            CommandReply::rejected(
                0,
                RejectReason::OutsideLimits {
                    value: 9.0,
                    min: -1.0,
                    max: 7.0,
                },
            ),
        ] {
            assert_eq!(CommandReply::from_le_bytes(&r.to_le_bytes()), r);
        }
    }

    #[test]
    fn every_reason_round_trips() {
        let reasons = [
            RejectReason::UnknownJoint {
                joint: 9,
                joint_count: 6,
            },
            RejectReason::WrongMode {
                mode: JointMode::Fault,
            },
            RejectReason::NotHomed,
            RejectReason::OutsideLimits {
                value: 7.0,
                min: -3.0,
                max: 3.0,
            },
            RejectReason::LimitExceeded {
                field: CommandField::Velocity,
                value: 9.0,
                limit: 4.0,
            },
            RejectReason::InvalidArgument {
                field: CommandField::Timeout,
                value: 0.0,
            },
            RejectReason::UnknownCommand { kind: 200 },
            RejectReason::Faulted {
                faults: FaultBits::BUS_OFF | FaultBits::WATCHDOG,
            },
            RejectReason::Busy,
            RejectReason::NoPosition,
            RejectReason::SchemaMismatch { expected: 1, got: 7 },
            RejectReason::QueueFull,
            RejectReason::Timeout,
            RejectReason::ShuttingDown,
            RejectReason::StreamHeld {
                holder: 0xDEAD_BEEF_0000_0001,
            },
            RejectReason::NotStreamHolder { holder: 0 },
            RejectReason::HomingOutsideLimits {
                position: 50.0,
                min: -10.0,
                max: 10.0,
            },
            RejectReason::OutsideTravel {
                value: 4.0,
                min: -3.0,
                max: 3.0,
            },
            RejectReason::ProfileTooLong {
                duration_s: 1e9,
                max_s: 3600.0,
            },
            RejectReason::Malformed { status: 1, code: 250 },
        ];
        for r in reasons {
            let reply = CommandReply::rejected(9, r);
            assert!(!reply.is_accepted());
            assert_eq!(reply.outcome(), Err(r), "{r:?}");
        }
        assert_eq!(CommandReply::accepted(3).outcome(), Ok(()));
        assert_eq!(CommandReply::accepted(3).joint(), 3);
    }

    #[test]
    fn garbage_decodes_to_malformed() {
        let mut r = CommandReply::rejected(
            0,
            RejectReason::WrongMode {
                mode: JointMode::Enabled,
            },
        );
        r.arg_u8 = 17;
        assert_eq!(
            r.outcome(),
            Err(RejectReason::Malformed {
                status: 1,
                code: R_WRONG_MODE
            })
        );
        let mut r = CommandReply::accepted(0);
        r.status = 5;
        assert_eq!(r.outcome(), Err(RejectReason::Malformed { status: 5, code: 0 }));
        let mut r = CommandReply::accepted(0);
        r.reason = 3; // status accepted but a reason set: not accepted, not decodable
        assert!(!r.is_accepted());
        assert_eq!(r.outcome(), Err(RejectReason::Malformed { status: 0, code: 3 }));
    }

    #[test]
    fn display_is_readable() {
        let r = CommandReply::rejected(
            2,
            RejectReason::WrongMode {
                mode: JointMode::Disabled,
            },
        );
        assert_eq!(r.to_string(), "joint 2: rejected: not allowed in mode disabled");
        assert_eq!(CommandReply::accepted(1).to_string(), "joint 1: accepted");
    }
}
