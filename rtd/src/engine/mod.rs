//! The control engine: sans-I/O, per-cycle control of N joints on M CAN buses.
//!
//! The shell (`rtd::run`) builds an [`Engine`] from [`EngineSettings`] at startup, then calls
//! `Engine::cycle` once per period with the time and the buses, and feeds it commands. The engine does no
//! I/O of its own beyond the buses it is handed, never sleeps past its receive window, and does not allocate,
//! lock, log or format inside a cycle. It does not parse configuration, own threads or talk IPC.

mod bus;
mod command;
#[allow(clippy::module_inception)]
mod engine;
pub mod experiment;
pub mod joint;
pub mod motion;
pub mod profile;
pub mod safety;
pub mod settings;
mod slot;
pub mod state_machine;
pub mod unwrap;

pub use bus::BusCondition;
pub use engine::{CycleReport, Engine, EngineError};
pub use settings::{
    ControllerSettings, EngineSettings, FeedforwardSettings, FollowingErrorSettings, JointLimits,
    JointSettings, ProfileShape,
};
pub use state_machine::DriveState;
pub use unwrap::{HomingRecord, PositionTracker, RestoreOutcome};
