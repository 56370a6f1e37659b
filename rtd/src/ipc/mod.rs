//! The daemon's iceoryx2 side, in non-RT threads only, and a client for tools and tests.
//!
//! ```text
//!  RT thread ── RtIpc ══ SPSC rings (ringbuf, preallocated) ══ IPC thread (`start`) ── iceoryx2 ── clients
//! ```
//! - [`IpcConfig`]: instance name → iceoryx2 config; [`IpcRoot`]: the per-daemon root directory
//!   (`/run/rtd`, `$XDG_RUNTIME_DIR/rtd`, `/tmp/rtd-<uid>`, `RTD_IPC_ROOT`) and the prefix
//!   `rtd_<instance>_<root hash>_` (isolation between instances and users).
//! - [`counter`]: the instance's iceoryx2 node counter in `/dev/shm`, made by the daemon under a
//!   secret name and checked by clients, so that no other user's file can stall node creation.
//! - [`rings`]: creates the rings; [`RtIpc`] is the RT thread's end (wait-free, allocation-free).
//! - [`start`]: spawns the IPC thread that owns node and ports: publishes state (history 1, safe
//!   overflow: the daemon never waits for a subscriber), stats and info; serves commands by
//!   request-response through the [`CommandForwarder`] (which is iceoryx2-free and unit-tested).
//!   Stale resources of dead nodes of the instance (a crashed daemon) are removed first.
//! - [`Client`]: find the daemon (own root, then the system one), connect, `command(req, timeout)`,
//!   subscribe to state/stats, read info.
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
//! The cost is latency, not CPU time. Measured by `cargo test -p rtd --release --test ipc_loan_alloc
//! -- --nocapture --test-threads=1` (release, shared 2-vCPU VM with a load average of ~14 from other
//! builds, not PREEMPT_RT; medians are meaningful, tails are the machine's):
//!
//! | operation (StateSample, 5.6 KiB)                        | allocations | p50     | p99      |
//! |---------------------------------------------------------|-------------|---------|----------|
//! | iceoryx2 `loan_uninit`                                  | 1 per loan  | 105 ns  | 136 ns   |
//! | iceoryx2 `write_payload` + `send`                       | 0           | 165 ns  | 215 ns   |
//! | RT side: `RtIpc::push_state` + `pop_command`            | 0           | 0.52 µs | 1.2 µs   |
//! | push → IPC thread (poll 200 µs) → iceoryx2 → subscriber | —           | 211 µs  | 23 ms    |
//!
//! So publishing from the RT thread would cost it about as much CPU as the ring copy does, but with a
//! malloc per cycle; the ring keeps the RT cycle allocation-free and adds about one poll interval
//! (plus the IPC thread's wake-up latency, large on a loaded non-RT kernel) before a subscriber sees
//! the sample. Sequence numbers are untouched, so consumers see every sample, only later; the state
//! ring (256 samples) absorbs IPC-thread stalls of a quarter second at 1 kHz before it drops (counted
//! in `RtIpc::counters`, to be copied into `DaemonStats::state_drops`). Lower
//! [`IpcConfig::poll_interval`] trades CPU for latency.
//!
//! # What this module does not do
//! No control decisions: commands are checked here only for what needs no joint state
//! (`CommandRequest::validate`), everything else is the engine's reply. No RT scheduling: the IPC
//! thread is an ordinary thread.

mod client;
mod config;
pub mod counter;
mod forward;
mod found;
mod ring;
mod root;
mod server;
mod services;

pub use client::{Client, ClientError, Found, Looked, LookedIn, Subscription};
pub use config::{DaemonSetupError, InstanceNameError, IpcConfig};
pub use counter::{CounterError, NodeCounter};
pub use forward::{CommandForwarder, ForwarderCounters, Submitted};
pub use ring::{
    CommandTicket, IpcRings, ReplyTicket, RingCapacities, RingError, RingKind, RtIpc, RtIpcCounters, rings,
};
pub use root::{IpcRoot, RootError, RootKind};
pub use server::{IpcError, IpcHandle, IpcReport, start};
pub use services::TopicPayload;
