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
//! - [`multiturn`]: multi-turn position from the 16-bit motor angle, homing and its persisted record.
//! - [`safety`]: typed faults, the latch, the reaction policy, the detectors' small helpers.
//! - [`profile`], [`motion`]: the reference generator (moves, jog, streams, stop ramps, soft limits).
//! - [`timing`]: the overruns the shell reports, counted in a window against the budget (the `timing` fault).
//! - [`joint`]: the position loop of one joint (K_r, feedforward, saturation, anti-windup, bumpless reset).
//! - One joint inside the engine (private): `runtime` (`JointRuntime`: the joint's state, its frame handlers and
//!   published state) made of `feedback` (what the boards reported), `detectors` (the detectors' state and the
//!   fixed set of a cycle's faults), `output` (the command frame) and `stream` (who holds the setpoint stream,
//!   this cycle's setpoint); `cycle`, its control step top to bottom (detect, stream setpoint, loop, one
//!   decision and one action, rest) with `detect`, the checks; `command` (one function per command), `admit`
//!   (the checks commanded values pass on their way into the reference), `reference` (the reference's and the
//!   limits' plain types).
//! - `bus`, `dispatch` (private): one bus's run-time state, a received frame routed to its joint.
//! - [`Engine`] itself: N joints on M buses, one cycle; `requests` (private): what reaches it between cycles
//!   (command requests, setpoint samples, stop events).
//!
//! The deterministic rig that drives it against simulated joints is `rtd::rig`, outside the engine.

mod admit;
mod bus;
pub mod cia402;
mod command;
mod cycle;
mod detect;
mod detectors;
mod dispatch;
#[allow(clippy::module_inception)]
mod engine;
mod feedback;
mod foreign;
pub mod joint;
pub mod motion;
pub mod multiturn;
mod output;
pub mod profile;
mod reference;
mod requests;
mod runtime;
pub mod safety;
pub mod settings;
pub mod state_machine;
mod stream;
pub mod timing;
pub mod valid;

pub use bus::BusCondition;
pub use cia402::{Cia402Mode, Cia402Settings, DriveSettings};
pub use engine::{CycleReport, Engine};
pub use foreign::FOREIGN_MASTER_HOLD;
pub use multiturn::{HomingRecord, PositionTracker, RestoreOutcome};
pub use settings::{
    EngineSettings, FollowingErrorSettings, JointLimits, JointSettings, ObserverSettings, OverrunBudget,
    ProfileShape,
};
pub use state_machine::DriveState;
pub use valid::{FieldPath, JointField, Problem, SettingsError, SettingsViolation, ValidSettings};
