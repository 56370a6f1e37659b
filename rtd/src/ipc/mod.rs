//! The daemon's glue to `rtd-ipc`: the statistics ring from the RT thread and the thread that publishes
//! statistics and info. The state, the commands, the setpoints and the stops do not pass here: the RT
//! thread owns its ports (`rtd_ipc::RtPorts`, created in `run::rt_loop`); `rtd_ipc`'s crate doc says why.
//!
//! ```text
//!  RT thread ── StatsTx ══ SPSC ring (ringbuf, preallocated) ══ stats thread (`start`) ── SidePorts ── rtd/stats, rtd/info
//! ```
//! [`StatsTx::push`] is wait-free and allocation-free (a copy into the ring, two atomics); a full ring drops
//! the snapshot and counts it (`stats_drops`): statistics are a few snapshots a second, a lost one is
//! replaced by the next.
//!
//! What it does not do: decide anything, or run at RT priority (the thread is an ordinary one).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use ringbuf::traits::{Consumer, Observer, Producer, Split};
use ringbuf::{HeapCons, HeapProd, HeapRb};
use rtd_ipc::{DaemonSetup, IpcError, SideCounters, SidePorts};
use rtd_ipc_types::{DaemonInfo, DaemonStats};

/// Snapshots the stats ring holds (8.3 KiB each): a second of snapshots at the RT loop's few Hz.
pub const STATS_RING: usize = 4;

/// The RT thread's end of the stats ring. `Send`: made at startup, moved into the RT thread.
pub struct StatsTx {
    tx: HeapProd<DaemonStats>,
    drops: u64,
}

impl core::fmt::Debug for StatsTx {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("StatsTx")
            .field("drops", &self.drops)
            .finish_non_exhaustive()
    }
}

impl StatsTx {
    /// Queue a snapshot; `false` (and counted) if the ring is full. RT-safe: one copy, no allocation.
    pub fn push(&mut self, stats: &DaemonStats) -> bool {
        let ok = self.tx.push_slice(core::slice::from_ref(stats)) == 1;
        if !ok {
            self.drops = self.drops.wrapping_add(1);
        }
        ok
    }

    /// Snapshots dropped so far.
    pub fn drops(&self) -> u64 {
        self.drops
    }
}

/// The stats ring alone, for tests of the RT cycle: the RT end and a consumer end.
///
/// # Panics
/// Never for `capacity ≥ 1` (the allocation of a few snapshots).
pub fn stats_ring(capacity: usize) -> (StatsTx, HeapCons<DaemonStats>) {
    let (tx, rx) = HeapRb::<DaemonStats>::new(capacity.max(1)).split();
    (StatsTx { tx, drops: 0 }, rx)
}

/// The running stats thread.
#[derive(Debug)]
pub struct StatsHandle {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<SideCounters>>,
}

impl StatsHandle {
    /// Publish what is still queued, stop the thread and return what it published.
    pub fn shutdown(mut self) -> Option<SideCounters> {
        self.stop.store(true, Ordering::Release);
        self.thread.take().and_then(|t| t.join().ok())
    }
}

impl Drop for StatsHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Start the stats thread: its node and publishers exist (and `info` is published) when this returns.
///
/// # Errors
/// [`IpcError`] of the node or the publishers ([`IpcError::AlreadyRunning`] if a live daemon owns the
/// instance); [`IpcError::Spawn`].
pub fn start(setup: &DaemonSetup, info: &DaemonInfo) -> Result<(StatsTx, StatsHandle), IpcError> {
    let (tx, mut rx) = stats_ring(STATS_RING);
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel::<Result<(), IpcError>>(1);
    let (setup, info, thread_stop) = (setup.clone(), *info, Arc::clone(&stop));
    let poll = setup.config().poll_interval;
    let thread = std::thread::Builder::new()
        .name("rtd-stats".into())
        .spawn(move || {
            let mut ports = match SidePorts::create(&setup, &info) {
                Ok(p) => p,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return SideCounters::default();
                }
            };
            let _ = ready_tx.send(Ok(()));
            loop {
                let stopping = thread_stop.load(Ordering::Acquire);
                while let Some(s) = rx.try_pop() {
                    ports.publish_stats(&s);
                }
                ports.refresh();
                if stopping {
                    break;
                }
                std::thread::sleep(poll);
            }
            let counters = ports.counters();
            tracing::debug!(?counters, queued = rx.occupied_len(), "stats thread stopped");
            counters
        })
        .map_err(IpcError::Spawn)?;
    // Node creation is bounded on its own (`IpcError::NodeTimeout`), so this waits at most about that long.
    match ready_rx.recv() {
        Ok(Ok(())) => Ok((
            tx,
            StatsHandle {
                stop,
                thread: Some(thread),
            },
        )),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(e)
        }
        Err(_) => {
            let _ = thread.join();
            Err(IpcError::Spawn(std::io::Error::other(
                "the stats thread ended before it reported",
            )))
        }
    }
}
