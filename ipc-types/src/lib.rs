//! rtd-ipc-types: the zero-copy vocabulary shared by the `rtd` daemon and its tools.
//!
//! Every message that crosses iceoryx2 shared memory is defined here, once: `#[repr(C)]`, `ZeroCopySend`,
//! a versioned stable type name (`"rtd.<Type>.v<N>"`) and a layout pinned by `const` assertions and by
//! `tests/layout.rs`. Service names and QoS figures live in [`service`]; capacities in [`MAX_JOINTS`] and
//! [`MAX_BUSES`]; the schema generation in [`SCHEMA_VERSION`].
//!
//! | Service            | Payload                         | Pattern                       |
//! |--------------------|---------------------------------|-------------------------------|
//! | [`service::STATE`]   | [`StateSample`] (every cycle)   | pub/sub, history 1, safe overflow |
//! | [`service::STATS`]   | [`DaemonStats`] (a few Hz)      | pub/sub, history 1            |
//! | [`service::INFO`]    | [`DaemonInfo`] (once at start)  | pub/sub, history 1            |
//! | [`service::COMMAND`] | [`CommandRequest`] → [`CommandReply`] | request-response        |
//! | [`service::SETPOINT`] | [`SetpointSample`] (planners, every cycle) | pub/sub, many publishers |
//! | [`service::STOP`]    | [`StopEvent`] in the event id   | event (no reply; always reachable) |
//!
//! # Robustness against the other process
//! A subscriber maps memory written by another process, possibly another build. Nothing here is a Rust
//! `enum` or `bool` in shared memory: enumerations are stored as `u8` with accessors returning
//! `Result<_, UnknownValue>` or a decoded fallback, so a bad byte is an error, never undefined behaviour.
//! There is no implicit padding either (explicit `_reserved` bytes, zeroed by the constructors), so
//! every byte of every message is initialised.
//!
//! # What this crate deliberately does not do
//! No I/O, no iceoryx2 ports, no allocation, no time source: it is the vocabulary only. Opening services
//! with these names and QoS is `rtd::ipc`'s job. Units are raw `f64`/`u64` fields with the unit in the
//! name (`_rad`, `_rad_s`, `_a`, `_ns`): joint side, CLOCK_MONOTONIC nanoseconds.
//!
//! # Example
//! ```
//! use rtd_ipc_types::{CommandRequest, JointCommand, Command, MoveTarget};
//! let req = CommandRequest::new(0, JointCommand::move_to(MoveTarget::Absolute(4.712), 0.0, f64::NAN));
//! assert!(matches!(req.command.validate(), Ok(Command::MoveTo { .. })));
//! ```
#![deny(missing_docs)]

// The `ZeroCopySend` derive expands to an `unsafe impl`; rustc attributes it to the macro, so the
// workspace `deny(unsafe_code)` holds here without an `allow`. No `unsafe` is written by hand.
mod bits;
mod command;
pub mod counters;
mod fixed_str;
mod homing;
mod info;
mod joint;
mod kind;
mod reply;
pub mod service;
mod setpoint;
mod state;
pub mod stats;
mod stop;

pub use bits::{FaultBits, WarningBits};
pub use command::{Command, CommandRequest, JointCommand, MAX_DEADMAN_MS, MAX_STREAM_TIMEOUT_MS, MoveTarget};
pub use counters::Counter;
pub use fixed_str::{FixedStr, FixedStrError};
pub use homing::HomingRestore;
pub use info::{BUS_NAME_LEN, DaemonInfo, JOINT_NAME_LEN, JointInfo};
pub use joint::{JointMode, JointState, MotionKind};
pub use kind::{CommandField, CommandKind};
pub use reply::{CommandReply, REPLY_BYTES, RejectReason};
pub use setpoint::{JointSetpoint, SetpointSample};
pub use state::StateSample;
pub use stats::{BusCounters, DaemonStats, HistogramField, JointCanCounters, LatencyHistogram};
pub use stop::{StopAction, StopEvent, StopTarget};

/// Schema generation of every message in this crate. Bump it (and the `.vN` suffix of the changed
/// type names) whenever any layout or meaning changes; `tests/layout.rs` pins the current one.
/// Carried in [`CommandRequest::schema_version`] and [`DaemonInfo::schema_version`].
pub const SCHEMA_VERSION: u32 = 4;

/// Most joints one daemon controls (array capacity of [`StateSample`], [`DaemonInfo`], [`DaemonStats`]).
pub const MAX_JOINTS: usize = 64;

/// Most CAN buses one daemon drives (array capacity of [`DaemonInfo`] and [`DaemonStats`]).
pub const MAX_BUSES: usize = 8;

/// A byte read from shared memory that is not a valid discriminant of the expected enumeration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct UnknownValue(pub u8);

impl core::fmt::Display for UnknownValue {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "unknown enumeration value {}", self.0)
    }
}

impl core::error::Error for UnknownValue {}
