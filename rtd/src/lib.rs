//! rtd: the real-time joint controller daemon for oil-filled underwater manipulator joints.
//!
//! The binary (`src/main.rs`) parses the command line and calls [`run::run`]. The library is split by
//! reason to change:
//! - [`config`]: TOML → a validated `Config` (every violation reported), the embedded `--sim` default;
//! - [`engine`]: the sans-I/O per-cycle control of N joints on M buses (no allocation in a cycle);
//! - [`ipc`]: the glue to `rtd-ipc`: the stats ring and the thread that publishes stats and info (the RT
//!   thread owns its own ports, `rtd_ipc::RtPorts`);
//! - [`rt`]: mlockall, SCHED_FIFO, affinity, the absolute-deadline timer (the only `unsafe` in the crate);
//! - [`logging`]: the fixed-size RT log ring drained into `tracing` by a non-RT thread;
//! - [`persist`]: the homing state file, written atomically from a non-RT thread;
//! - [`notify`]: systemd `sd_notify` (READY, WATCHDOG while the cycle advances, STOPPING);
//! - [`run`]: startup → RT loop (it owns the waiting for the buses) → shutdown, wiring all of the above;
//! - [`rig`]: the deterministic test rig (engine + simulated joints + manual clock), not used by the daemon.
//!
//! It deliberately does not contain physics or control math (rtd-model, rtd-control), CAN ids or
//! scalings (rtd-can), or IPC message layouts (rtd-ipc-types).
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod cli;
pub mod config;
pub mod engine;
pub mod ipc;
pub mod logging;
pub mod notify;
pub mod persist;
pub mod rig;
pub mod rt;
pub mod run;
