//! The tether encoding ("rz" wire, version [`WIRE_VERSION`]): how rtd's messages travel as Zenoh payloads.
//!
//! # Why this encoding
//! A fixed little-endian binary with a 4-byte header (`b"rz"`, the version, the message kind; [`codec`]):
//! - **versioned on every message**: a peer of another version gets [`WireError::Version`] on the first
//!   sample and refuses it, rather than misreading numbers (the iceoryx2 type names' `.vN` do the same locally);
//! - **small**: only the live joints travel (the shared-memory payloads carry all 64 slots); one joint's state
//!   is 67 bytes, a 1-joint state message 63 + 67 bytes, so 1 kHz of state is about 1 Mbit/s, within a
//!   tether of a few Mbit/s (JSON of the same would be 4-5 times that);
//! - **readable anywhere**: Python's `struct.unpack("<...")` reads it (the e2e test's peer does, with its own
//!   code), as does any language, without a schema compiler;
//! - **checked**: every read is bounds-checked and a message must end where its layout ends, so garbage is
//!   an error ([`WireError`]), never a half-read value; enumerations are checked against their types.
//!
//! Not chosen: the iceoryx2 `#[repr(C)]` bytes (5.6 KiB per state, and reading them back needs `unsafe`);
//! JSON (size, float formatting per cycle); CDR (the ROS 2 encoding; the ROS 2 layer speaks it for ROS
//! messages, but it has no version field of its own).
//!
//! What it does not do: I/O or keys (that is [`crate::keys`]), or any decision about what is sent.

pub mod codec;
mod command;
mod info;
mod state;
mod stats;

pub use command::{
    RemoteCommand, RemoteReply, RemoteSetpoint, RemoteStop, decode_command, decode_reply, decode_setpoint,
    decode_stop, encode_command, encode_reply, encode_setpoint, encode_stop,
};
pub use info::{decode_info, encode_info};
pub use state::{TetherState, decode_state, encode_state};
pub use stats::{decode_stats, encode_stats};

/// Version of every message layout below; bump it when any layout or meaning changes.
pub const WIRE_VERSION: u8 = 1;

/// The message kinds (the header's fourth byte).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// A state sample ([`encode_state`]).
    State = 1,
    /// The daemon's statistics ([`encode_stats`]).
    Stats = 2,
    /// The daemon's info ([`encode_info`]).
    Info = 3,
    /// A command request ([`encode_command`]).
    Command = 4,
    /// A command reply ([`encode_reply`]).
    Reply = 5,
    /// A setpoint sample ([`encode_setpoint`]).
    Setpoint = 6,
    /// A stop event ([`encode_stop`]).
    Stop = 7,
    /// The bridge's own counters (`crate::counters`).
    BridgeStats = 8,
}

/// A payload that is not a valid message of the expected kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The message ends before its layout does.
    #[error("{kind:?} message truncated at byte {at}")]
    Truncated {
        /// The expected message.
        kind: Kind,
        /// Where it ended.
        at: usize,
    },
    /// Not an rtd tether message.
    #[error("not an rtd message (bad magic)")]
    Magic,
    /// Another layout version.
    #[error("wire version {got}, this build speaks {WIRE_VERSION}")]
    Version {
        /// The version in the header.
        got: u8,
    },
    /// Another message kind.
    #[error("expected a {expected:?} message, got kind {got}")]
    Kind {
        /// The expected message.
        expected: Kind,
        /// The kind byte found.
        got: u8,
    },
    /// Bytes after the end of the layout.
    #[error("{kind:?} message has {extra} bytes past its end")]
    Trailing {
        /// The message.
        kind: Kind,
        /// Bytes too many.
        extra: usize,
    },
    /// A field with a value its type does not have.
    #[error("field {field}: invalid value {value}")]
    Value {
        /// The field.
        field: &'static str,
        /// The value read.
        value: u64,
    },
}
