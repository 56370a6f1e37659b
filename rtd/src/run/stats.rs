//! The daemon statistics the RT thread accumulates and snapshots a few times a second.
//!
//! Everything is preallocated: the `DaemonStats` lives in a `Box` created at startup, recording is
//! arithmetic on fixed histograms, and a snapshot is one copy into the IPC ring. The per-bus and per-joint
//! CAN counters are the engine's; [`StatsAccumulator::snapshot`] lets the caller copy them in.

use rtd_ipc_types::{DaemonStats, MAX_BUSES, MAX_JOINTS};

/// Snapshot interval, ns (5 Hz).
pub const SNAPSHOT_INTERVAL_NS: u64 = 200_000_000;

/// Accumulates timing statistics over the daemon's life.
#[derive(Debug)]
pub struct StatsAccumulator {
    stats: Box<DaemonStats>,
    last_wake_ns: Option<u64>,
    next_snapshot_ns: u64,
}

impl StatsAccumulator {
    /// Empty statistics for `joints` joints on `buses` buses (clamped to the IPC capacities). Allocates.
    #[must_use]
    pub fn new(joints: usize, buses: usize, start_ns: u64) -> Self {
        let mut stats = Box::new(DaemonStats::ZERO);
        stats.joint_count = u16::try_from(joints.min(MAX_JOINTS)).unwrap_or(0);
        stats.bus_count = u16::try_from(buses.min(MAX_BUSES)).unwrap_or(0);
        Self {
            stats,
            last_wake_ns: None,
            next_snapshot_ns: start_ns.saturating_add(SNAPSHOT_INTERVAL_NS),
        }
    }

    /// Records one executed cycle: its wake-up time, lateness and busy time, ns.
    pub fn record_cycle(&mut self, wake_ns: u64, lateness_ns: u64, busy_ns: u64) {
        let s = &mut *self.stats;
        s.cycles += 1;
        if let Some(last) = self.last_wake_ns {
            s.period.record(wake_ns.saturating_sub(last));
        }
        self.last_wake_ns = Some(wake_ns);
        s.lateness.record(lateness_ns);
        s.busy.record(busy_ns);
    }

    /// Records an overrun that skipped `skipped` periods.
    pub fn record_overrun(&mut self, skipped: u64) {
        self.stats.overruns += 1;
        self.stats.skipped_periods += skipped;
    }

    /// Counts a handled command.
    pub fn record_command(&mut self) {
        self.stats.commands += 1;
    }

    /// If a snapshot is due at `now_ns`: stamps it, lets `fill` copy in the counters owned by others
    /// (engine CAN counters, IPC drop counts) and returns it for publishing.
    pub fn snapshot(&mut self, now_ns: u64, fill: impl FnOnce(&mut DaemonStats)) -> Option<&DaemonStats> {
        if now_ns < self.next_snapshot_ns {
            return None;
        }
        self.next_snapshot_ns = now_ns.saturating_add(SNAPSHOT_INTERVAL_NS);
        let s = &mut *self.stats;
        s.seq += 1;
        s.t_ns = now_ns;
        fill(s);
        Some(s)
    }

    /// The statistics so far.
    #[must_use]
    pub fn current(&self) -> &DaemonStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycles_fill_the_histograms() {
        let mut a = StatsAccumulator::new(1, 1, 0);
        a.record_cycle(1_000_000, 10_000, 50_000);
        a.record_cycle(2_000_000, 20_000, 60_000);
        a.record_overrun(3);
        let s = a.current();
        assert_eq!((s.cycles, s.overruns, s.skipped_periods), (2, 1, 3));
        assert_eq!(s.period.count, 1, "the first wake-up has no period");
        assert_eq!(s.lateness.max_ns, 20_000);
        assert_eq!(s.busy.min_ns, 50_000);
    }

    #[test]
    fn snapshots_come_at_the_interval() {
        let mut a = StatsAccumulator::new(2, 1, 0);
        assert!(a.snapshot(SNAPSHOT_INTERVAL_NS - 1, |_| {}).is_none());
        let s = a.snapshot(SNAPSHOT_INTERVAL_NS, |s| s.state_drops = 7).unwrap();
        assert_eq!((s.seq, s.state_drops, s.joint_count), (1, 7, 2));
        assert!(a.snapshot(SNAPSHOT_INTERVAL_NS + 1, |_| {}).is_none());
        assert_eq!(a.snapshot(2 * SNAPSHOT_INTERVAL_NS + 5, |_| {}).unwrap().seq, 2);
    }
}
