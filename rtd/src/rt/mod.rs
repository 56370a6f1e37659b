//! Real-time plumbing of the daemon: memory locking, SCHED_FIFO, CPU affinity, the absolute-deadline
//! periodic timer.
//!
//! This is the only module of `rtd` that may use `unsafe` (in [`sys`], each block with a `// SAFETY:`
//! line). Everything here is Linux-specific and deliberately small:
//! - [`setup`] applies and *verifies* the RT settings (it reads policy, priority and affinity back from
//!   the kernel instead of trusting the return codes) and turns refusals into a typed [`RtSetupError`]
//!   whose `Display` names the fix (`LimitRTPRIO`, `CAP_SYS_NICE`, `LimitMEMLOCK`).
//! - [`clock`] reads `CLOCK_MONOTONIC` and sleeps to an absolute deadline with `clock_nanosleep`.
//! - [`periodic`] is the cycle timer: wake-up lateness, busy time, overruns counted and whole periods
//!   skipped (never a burst of catch-up cycles).
//!
//! It does not decide policy (the strictness `fail | warn` comes from the config and is applied by
//! `run`), and it never logs: callers get values back and report them through the RT log ring.

pub mod clock;
pub mod periodic;
pub mod setup;
mod sys;

pub use clock::{monotonic_now, sleep_until};
pub use periodic::{Periodic, Wake};
pub use setup::{RtSetupError, RtStatus, RtThreadSettings, Strictness};
