//! The daemon's iceoryx2 side, in non-RT threads only, and a client for tools and tests.
//!
//! ```text
//!  RT thread ── RtIpc ══ SPSC rings (ringbuf, preallocated) ══ IPC thread (`start`) ── iceoryx2 ── clients
//! ```
//! - [`IpcConfig`]: instance name → iceoryx2 config with prefix `rtd_<instance>_` (isolation).
//! - [`rings`]: creates the rings; [`RtIpc`] is the RT thread's end (wait-free, allocation-free).
//! - [`start`]: spawns the IPC thread that owns node and ports: publishes state (history 1, safe
//!   overflow: the daemon never waits for a subscriber), stats and info; serves commands by
//!   request-response through the [`CommandForwarder`] (which is iceoryx2-free and unit-tested).
//!   Stale resources of dead nodes of the instance (a crashed daemon) are removed first.
//! - [`Client`]: connect, `command(req, timeout)`, subscribe to state/stats, read info.
//!
//! # Why the RT thread does not publish
//! iceoryx2 0.10's `Publisher::loan_uninit` (and so `loan`, `send_copy`, and the server's
//! response loans) allocates: measured by `rtd/tests/ipc_loan_alloc.rs` with a counting global
//! allocator, **one heap allocation (an `Rc`) per loan, freed at `send`**; `send` and `receive` allocate
//! nothing. An allocation in the RT cycle breaks the daemon's zero-allocation guarantee, and malloc is
//! not bounded in time (glibc may take a lock or call `brk`/`mmap`). So the RT thread copies its
//! `StateSample` into a preallocated SPSC ring (measured: no allocation) and this module's thread
//! publishes it.
//!
//! The cost is latency, not throughput: a sample waits in the ring until the IPC thread's next poll,
//! at most [`IpcConfig::poll_interval`] (200 µs by default) plus the thread's wake-up latency, then
//! one extra copy (5.6 KiB, well below 1 µs). Figures measured on the build machine (debug build of
//! the test, shared 2-vCPU VM, so indicative only) are printed by `ipc_loan_alloc.rs`; see the report
//! of the commit that added it.
//!
//! # What this module does not do
//! No control decisions: commands are checked here only for what needs no joint state
//! (`CommandRequest::validate`), everything else is the engine's reply. No RT scheduling: the IPC
//! thread is an ordinary thread.

mod client;
mod config;
mod forward;
mod ring;
mod server;
mod services;

pub use client::{Client, ClientError, Subscription};
pub use config::{InstanceNameError, IpcConfig};
pub use forward::{CommandForwarder, ForwarderCounters, Submitted};
pub use ring::{
    CommandTicket, IpcRings, ReplyTicket, RingCapacities, RingError, RingKind, RtIpc, RtIpcCounters, rings,
};
pub use server::{IpcError, IpcHandle, IpcReport, start};
pub use services::TopicPayload;
