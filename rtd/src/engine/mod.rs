//! The control engine: sans-I/O, per-cycle control of N joints on M CAN buses.
//!
//! The shell (`rtd::run`) builds an [`Engine`] from validated [`EngineSettings`] at startup, then drives one
//! cycle per period (`begin` → `handle_frame` per received event → `poll_deadline` → `finish`, every time an
//! argument) and feeds it commands; the shell owns the waiting (`rtd::run::wait`). The engine does no I/O of its
//! own beyond non-blocking sends and receives on the buses it is handed, never reads a clock, never sleeps or
//! waits, and does not allocate, lock, log or format inside a cycle. It does not parse configuration, own
//! threads or talk IPC, and it holds
//! no control math or physics of its own (those are `rtd-control`'s and `rtd-model`'s).
//!
//! Modules, from the bottom up:
//! - [`settings`]: the plain settings the shell builds from its configuration.
//! - [`valid`]: every rule on them, checked once (each asked of its owner), every violation with its field path.
//! - [`state_machine`]: the CiA 402-style drive state of a joint.
//! - [`unwrap`]: multi-turn position from the 16-bit motor angle, homing and its persisted record.
//! - [`safety`]: typed faults, the latch, the reaction policy, the detectors' small helpers.
//! - [`profile`], [`motion`]: the reference generator (moves, jog, streams, stop ramps, soft limits).
//! - [`timing`]: the overruns the shell reports, counted in a window against the budget (the `timing` fault).
//! - [`joint`]: the position loop of one joint (K_r, feedforward, saturation, anti-windup, bumpless reset).
//! - `slot`, `bus`, `dispatch`, `command`, `admit` (private): one joint's and one bus's run-time state, a
//!   received frame routed to its joint, command handling, the checks commanded values pass on their way into
//!   the reference.
//! - [`Engine`] itself: N joints on M buses, one cycle.
//!
//! The deterministic rig that drives it against simulated joints is `rtd::rig`, outside the engine.

mod admit;
mod bus;
mod command;
mod dispatch;
#[allow(clippy::module_inception)]
mod engine;
mod foreign;
pub mod joint;
pub mod motion;
pub mod profile;
pub mod safety;
pub mod settings;
mod slot;
pub mod state_machine;
pub mod timing;
pub mod unwrap;
pub mod valid;

pub use bus::BusCondition;
pub use engine::{CycleReport, Engine};
pub use foreign::FOREIGN_MASTER_HOLD;
pub use settings::{
    EngineSettings, FollowingErrorSettings, JointLimits, JointSettings, ObserverSettings, OverrunBudget,
    ProfileShape,
};
pub use state_machine::DriveState;
pub use unwrap::{HomingRecord, PositionTracker, RestoreOutcome};
pub use valid::{FieldPath, JointField, Problem, SettingsError, SettingsViolation, ValidSettings};
