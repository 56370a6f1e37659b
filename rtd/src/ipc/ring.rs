//! The SPSC rings between the RT thread and the IPC thread (ringbuf 0.6, preallocated at startup).
//!
//! ```text
//!  RT thread (RtIpc)                               IPC thread (IpcRings → ipc::start)
//!   push_state(&StateSample)   ── state ring ──▶   publish on rtd/state
//!   push_stats(&DaemonStats)   ── stats ring ──▶   publish on rtd/stats
//!   pop_command() ◀──────────── command ring ───   server.receive() → CommandForwarder
//!   push_reply(ReplyTicket)    ── reply ring ──▶   respond to the matching request
//! ```
//!
//! Every `RtIpc` method is wait-free, allocation-free and lock-free (two atomics per operation): it is
//! meant for the RT cycle. When a ring is full the RT side drops and counts; it never waits for the
//! IPC side. Dropped replies surface to the client as `RejectReason::Timeout`.

use ringbuf::HeapRb;
use ringbuf::traits::{Consumer, Observer, Producer, Split};
use ringbuf::{HeapCons, HeapProd};
use rtd_ipc_types::{CommandReply, CommandRequest, DaemonStats, StateSample};

/// A command forwarded to the RT thread: the IPC side's id and the raw request (already checked by
/// `CommandRequest::validate`; the engine decides the rest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandTicket {
    /// Id to quote in the [`ReplyTicket`].
    pub id: u64,
    /// The request as the client sent it.
    pub request: CommandRequest,
}

/// The RT thread's answer to a [`CommandTicket`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplyTicket {
    /// The ticket's id.
    pub id: u64,
    /// The answer.
    pub reply: CommandReply,
}

/// Ring capacities, in elements. All must be ≥ 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RingCapacities {
    /// State samples (5.6 KiB each). Default 256: a quarter second of slack at 1 kHz, 1.4 MiB.
    pub state: usize,
    /// Stats snapshots (8.3 KiB each). Default 4.
    pub stats: usize,
    /// Commands in flight to the RT thread, and replies back. Default 32.
    pub commands: usize,
}

impl Default for RingCapacities {
    fn default() -> Self {
        Self {
            state: 256,
            stats: 4,
            commands: 32,
        }
    }
}

/// Which ring could not be created.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RingKind {
    /// [`RingCapacities::state`].
    State,
    /// [`RingCapacities::stats`].
    Stats,
    /// [`RingCapacities::commands`] (command or reply ring).
    Commands,
}

/// A ring could not be created (zero capacity, or the allocation failed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("cannot create the {kind:?} ring with capacity {capacity} (must be >= 1 and fit in memory)")]
pub struct RingError {
    /// The ring.
    pub kind: RingKind,
    /// The requested capacity.
    pub capacity: usize,
}

fn ring<T>(kind: RingKind, capacity: usize) -> Result<(HeapProd<T>, HeapCons<T>), RingError> {
    HeapRb::<T>::try_new(capacity)
        .map(Split::split)
        .map_err(|_| RingError { kind, capacity })
}

/// Create all rings (startup only: allocates).
///
/// # Errors
/// [`RingError`] for a zero capacity or a failed allocation.
pub fn rings(capacities: &RingCapacities) -> Result<(RtIpc, IpcRings), RingError> {
    let (state_tx, state_rx) = ring(RingKind::State, capacities.state)?;
    let (stats_tx, stats_rx) = ring(RingKind::Stats, capacities.stats)?;
    let (command_tx, command_rx) = ring(RingKind::Commands, capacities.commands)?;
    let (reply_tx, reply_rx) = ring(RingKind::Commands, capacities.commands)?;
    Ok((
        RtIpc {
            state_tx,
            stats_tx,
            command_rx,
            reply_tx,
            counters: RtIpcCounters::default(),
        },
        IpcRings {
            state_rx,
            stats_rx,
            command_tx,
            reply_rx,
        },
    ))
}

/// What the RT side had to drop because a ring was full.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtIpcCounters {
    /// State samples dropped (the publisher thread fell behind).
    pub state_drops: u64,
    /// Stats snapshots dropped.
    pub stats_drops: u64,
    /// Replies dropped (the client will see a timeout).
    pub reply_drops: u64,
}

/// The RT thread's ends of the rings. `Send`: create it at startup and move it into the RT thread.
pub struct RtIpc {
    state_tx: HeapProd<StateSample>,
    stats_tx: HeapProd<DaemonStats>,
    command_rx: HeapCons<CommandTicket>,
    reply_tx: HeapProd<ReplyTicket>,
    counters: RtIpcCounters,
}

impl core::fmt::Debug for RtIpc {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RtIpc")
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl RtIpc {
    /// Queue this cycle's state for publishing; `false` (and counted) if the ring is full.
    /// RT-safe: one copy into preallocated memory.
    pub fn push_state(&mut self, sample: &StateSample) -> bool {
        let ok = self.state_tx.push_slice(core::slice::from_ref(sample)) == 1;
        if !ok {
            self.counters.state_drops = self.counters.state_drops.wrapping_add(1);
        }
        ok
    }

    /// Queue a stats snapshot; `false` (and counted) if the ring is full. RT-safe.
    pub fn push_stats(&mut self, stats: &DaemonStats) -> bool {
        let ok = self.stats_tx.push_slice(core::slice::from_ref(stats)) == 1;
        if !ok {
            self.counters.stats_drops = self.counters.stats_drops.wrapping_add(1);
        }
        ok
    }

    /// The next command for the RT thread, if any. RT-safe.
    pub fn pop_command(&mut self) -> Option<CommandTicket> {
        self.command_rx.try_pop()
    }

    /// Answer a command; `false` (and counted) if the reply ring is full. RT-safe.
    pub fn push_reply(&mut self, id: u64, reply: CommandReply) -> bool {
        let ok = self.reply_tx.try_push(ReplyTicket { id, reply }).is_ok();
        if !ok {
            self.counters.reply_drops = self.counters.reply_drops.wrapping_add(1);
        }
        ok
    }

    /// Drop counters so far (copy them into `DaemonStats::state_drops`).
    pub fn counters(&self) -> RtIpcCounters {
        self.counters
    }

    /// Commands waiting in the command ring (for tests and diagnostics).
    pub fn commands_queued(&self) -> usize {
        self.command_rx.occupied_len()
    }

    /// Free slots in the state ring (for tests and diagnostics).
    pub fn state_vacant(&self) -> usize {
        self.state_tx.vacant_len()
    }
}

/// The IPC thread's ends of the rings; hand them to [`crate::ipc::start`].
pub struct IpcRings {
    pub(crate) state_rx: HeapCons<StateSample>,
    pub(crate) stats_rx: HeapCons<DaemonStats>,
    pub(crate) command_tx: HeapProd<CommandTicket>,
    pub(crate) reply_rx: HeapCons<ReplyTicket>,
}

impl core::fmt::Debug for IpcRings {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("IpcRings")
            .field("state_queued", &self.state_rx.occupied_len())
            .field("stats_queued", &self.stats_rx.occupied_len())
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_rings_drop_and_count_instead_of_waiting() {
        let caps = RingCapacities {
            state: 2,
            stats: 1,
            commands: 1,
        };
        let (mut rt, mut ipc) = rings(&caps).unwrap();
        let mut s = StateSample::ZERO;
        for seq in 0..5 {
            s.seq = seq;
            rt.push_state(&s);
        }
        assert_eq!(rt.counters().state_drops, 3);
        assert_eq!(ipc.state_rx.try_pop().map(|s| s.seq), Some(0));
        assert_eq!(ipc.state_rx.try_pop().map(|s| s.seq), Some(1));
        assert!(ipc.state_rx.try_pop().is_none());
        assert!(rt.push_stats(&DaemonStats::ZERO));
        assert!(!rt.push_stats(&DaemonStats::ZERO));
        assert_eq!(rt.counters().stats_drops, 1);
        assert!(rt.push_reply(1, CommandReply::accepted(0)));
        assert!(!rt.push_reply(2, CommandReply::accepted(0)));
        assert_eq!(rt.counters().reply_drops, 1);
        assert_eq!(ipc.reply_rx.try_pop().map(|t| t.id), Some(1));
    }

    #[test]
    fn zero_capacity_is_an_error() {
        let caps = RingCapacities {
            stats: 0,
            ..RingCapacities::default()
        };
        assert_eq!(
            rings(&caps).err(),
            Some(RingError {
                kind: RingKind::Stats,
                capacity: 0
            })
        );
    }
}
