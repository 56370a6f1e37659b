//! rtd's iceoryx2 layer: where an instance's files live, the services with their QoS, the daemon's ports,
//! and the clients of tools and planners. The daemon (`rtd`) and every tool (`jog`, `rtd-log`, `rtd-bench`,
//! `rtd-soak`, planners) depend on it; it depends on `rtd-ipc-types` only, never on the daemon.
//!
//! ```text
//!  daemon RT thread ── RtPorts ══ rtd/state (publish, every cycle, right after the cycle's busy time)
//!                              ══ rtd/command (serve: each request answered in the cycle that takes it)
//!                              ══ rtd/setpoint (subscribe: every planner's samples, drained each cycle)
//!                              ══ rtd/stop (listen: quick-stop and disable events, drained each cycle)
//!  daemon stats thread ─ SidePorts ══ rtd/stats, rtd/info (a few Hz; off the RT thread)
//!  tools ── Viewer (state, stats, info, send_stop; no command port)
//!        └─ Client = Viewer + a command port + client id + stream claim + SetpointPublisher
//! ```
//! - [`IpcConfig`]: instance name → iceoryx2 config; [`IpcRoot`]: the per-daemon root directory
//!   (`/run/rtd`, `$XDG_RUNTIME_DIR/rtd`, `/tmp/rtd-<uid>`, `RTD_IPC_ROOT`) and the prefix
//!   `rtd_<instance>_<root hash>_` (isolation between instances and users).
//! - [`counter`]: the instance's iceoryx2 node counter in `/dev/shm`, made by the daemon under a
//!   secret name and checked by clients, so that no other user's file can stall node creation.
//! - [`DaemonSetup`] (root, counter, stale nodes of a crashed daemon removed), [`SidePorts`] (stats, info),
//!   [`RtPorts`] (the RT thread's four ports).
//! - [`Viewer`]: find the daemon (own root, then the system one), subscribe, read info, send a stop event.
//!   [`Client`]: a viewer that also commands (`command(req, timeout)`, stream claim and release,
//!   [`SetpointPublisher`]).
//!
//! # Why the RT thread publishes, serves and listens itself
//! Until issue 12 a SCHED_OTHER IPC thread polled SPSC rings every 200 µs and published for the RT thread,
//! because iceoryx2 0.10's `Publisher::loan_uninit` (and the server's response loan) allocates **one `Rc` per
//! loan**, freed at `send` (`rtd/tests/ipc_loan_alloc.rs` counts it), and an allocation in the cycle breaks
//! the zero-allocation rule. That thread put 111–115 µs (p50) between the cycle's end and a subscriber, 55×
//! bare iceoryx2's 2 µs, and the command path had the same poll.
//!
//! Now the RT thread owns [`RtPorts`] and calls them without waiting: stops, then commands, then setpoints,
//! then the engine, then the state is published last, right after the cycle's `busy_ns` is taken, so "cycle
//! end → subscriber" is the publish itself. The loan's `Rc` goes to the daemon's global allocator
//! (`rtd-rt-alloc`), which serves the RT thread's small allocations from a static, preallocated pool and
//! counts every call past it (`DaemonStats::rt_heap_allocations`, `rt_pool_high_water`); the counting test
//! at the bottom of `rtd/src/run/rt_loop.rs` runs ≥ 10 000 publishing cycles with real ports and proves no
//! call reaches past the pool.
//!
//! Measured (`rtd-bench e2e`, release, the 2-core VM, `docs/benchmarks.md`; three runs at an idle machine,
//! each side in 5 alternated rounds): cycle end → subscriber 5–18 µs at the median and 8–45 µs at p99 for
//! 1–16 subscribers (was 128–193 µs at the median before the RT thread published), **0.62–1.39× bare
//! iceoryx2's p50 and 0.24–1.26× its p99** in the same run, so issue 12's goal (≤ 1.5×, ≤ 2×) holds in every
//! run. A planner's setpoint is applied in the cycle after the state it answers, 0.98× the bare loop's
//! latency, with 0 lost. Command request → reply is 0.63–0.74 ms (was 1.19 ms).
//!
//! The other route, an IPC thread at SCHED_FIFO below the RT thread woken by an eventfd, was not taken: a
//! wake-up of another thread costs tens of µs on this VM, against a target of p50 ≤ 1.5× bare iceoryx2.
//! Statistics and info stay off the RT thread (the stats ring and [`SidePorts`]): they come a few times a
//! second and nobody's latency depends on them.
//!
//! The stop path that no client limit closes is [`stop`]'s event service: see there why.
//!
//! # What this crate does not do
//! No control decisions: the RT ports hand requests, setpoints and stops to the daemon's closures (the
//! engine replies and decides). No RT scheduling, no message layouts (`rtd-ipc-types`).

mod client;
mod config;
pub mod counter;
mod daemon;
mod error;
mod found;
mod root;
mod rt_ports;
mod services;
pub mod stop;
mod subscription;
mod viewer;

pub use client::{Client, PendingReply, SetpointPublisher};
pub use config::{DaemonSetupError, InstanceNameError, IpcConfig};
pub use counter::{CounterError, NodeCounter};
pub use daemon::{DaemonSetup, IpcError, SideCounters, SidePorts};
pub use error::ClientError;
pub use found::{Found, Looked, LookedIn};
pub use root::{IpcRoot, RootError, RootKind};
pub use rt_ports::{RtPortCounters, RtPorts};
pub use services::{TopicPayload, setpoint_builder};
pub use subscription::Subscription;
pub use viewer::Viewer;
