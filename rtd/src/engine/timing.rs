//! The control loop's own timing as a fault cause: the overruns the shell reports, counted in a sliding window
//! against a budget.
//!
//! The engine does not keep time itself: the shell's cycle timer (`rtd::rt::Periodic`) knows when a cycle's
//! work ran past the next due time and whole periods were skipped, and hands each such overrun to
//! [`super::Engine::record_overrun`]. [`TimingMonitor`] keeps the last [`TimingMonitor::CAPACITY`] of them in a
//! fixed ring and answers, for a cycle at `now`, how many fall within the window, how late the worst one was
//! and how long the loop stood still in all ([`OverrunWindow`]). The joints turn that into the `overrun` warning and the `timing` fault
//! (`docs/faults.md`). Everything is `Copy` and fixed-size: it runs in the RT cycle.

use core::time::Duration;

use rtd_time::Nanos;

/// How many overruns, and how much stalled time, within how long the loop tolerates before its joints fault
/// (`[rt]` `overrun_budget`, `overrun_stall_ms`, `overrun_window_ms`).
///
/// Two rules over one window, because a stall hurts the loop in two ways: many short overruns (the count), or
/// a few long ones that leave the loop standing still for much of the window (the stalled time). Issue 14's
/// soak had a burst of six stalls of 10–14 ms within 98 ms: never more than 6 overruns in any 50 ms, so the
/// count alone let the following error trip first and name the wrong cause.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OverrunBudget {
    /// Overruns tolerated within the window; one more latches the `timing` fault (1..[`TimingMonitor::CAPACITY`]).
    pub max_overruns: u32,
    /// Stalled time tolerated within the window: the sum of its overruns' lateness (each overrunning cycle's
    /// finish past its due time); more latches the `timing` fault. > 0.
    pub max_stalled: Duration,
    /// The sliding window, > 0.
    pub window: Duration,
}

impl OverrunBudget {
    /// The default: 6 overruns or 25 ms of stall within 50 ms; the 7th overrun, or more than half of the window
    /// stalled, faults. On the shared development VM under full load the loop overran at most 4 times in any
    /// 50 ms (`docs/faults.md`, "Timing"); the burst of issue 14 was 8 in 50 ms. One stall of 15 ms anywhere in
    /// a move trips nothing on the paper's joint (`rtd/tests/engine_timing.rs`), and one past the boards' 20 ms
    /// watchdog faults the board anyway.
    pub const DEFAULT: Self = Self {
        max_overruns: 6,
        max_stalled: Duration::from_millis(25),
        window: Duration::from_millis(50),
    };

    /// The default stalled-time budget for a window: half of it.
    #[must_use]
    pub fn default_max_stalled(window: Duration) -> Duration {
        window / 2
    }
}

/// How long the `overrun` warning stays after an overrun at least (or the window, if that is longer): long
/// enough for `jog watch` (20 Hz) and an operator to see a single stall.
pub const WARNING_HOLD: Duration = Duration::from_secs(1);

impl Default for OverrunBudget {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The overruns within the window ending at a cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OverrunWindow {
    /// Overruns within the window (saturates at [`TimingMonitor::CAPACITY`]).
    pub overruns: u32,
    /// The worst of them: how long after its due time the overrunning cycle finished, ns.
    pub worst_late_ns: u64,
    /// Periods they skipped in total.
    pub skipped_periods: u64,
    /// Their lateness summed: how long the loop stood still within the window, ns.
    pub stalled_ns: u64,
    /// More overruns, or more stalled time, than the budget allows.
    pub over_budget: bool,
    /// An overrun within the window or the last [`WARNING_HOLD`]: the `overrun` warning.
    pub recent: bool,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Overrun {
    at: Nanos,
    late_ns: u64,
    skipped: u64,
}

/// The last overruns and the budget they are judged against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TimingMonitor {
    budget: OverrunBudget,
    ring: [Overrun; Self::CAPACITY],
    /// Next slot to write.
    head: usize,
    /// Valid entries (≤ CAPACITY).
    len: usize,
}

impl TimingMonitor {
    /// Overruns remembered; the budget must be below it so that exceeding it is always seen.
    pub const CAPACITY: usize = 64;

    /// A monitor with no overruns yet.
    #[must_use]
    pub fn new(budget: OverrunBudget) -> Self {
        Self {
            budget,
            ring: [Overrun::default(); Self::CAPACITY],
            head: 0,
            len: 0,
        }
    }

    /// The budget.
    #[must_use]
    pub fn budget(&self) -> OverrunBudget {
        self.budget
    }

    /// One overrun at `at` that finished `late_ns` after its due time and skipped `skipped` periods.
    pub fn record(&mut self, at: Nanos, late_ns: u64, skipped: u64) {
        if let Some(slot) = self.ring.get_mut(self.head) {
            *slot = Overrun { at, late_ns, skipped };
        }
        self.head = (self.head + 1) % Self::CAPACITY;
        self.len = (self.len + 1).min(Self::CAPACITY);
    }

    /// The overruns within the window that ends at `now` (those at `now − window` or later).
    #[must_use]
    pub fn window(&self, now: Nanos) -> OverrunWindow {
        let from = now.saturating_sub(Nanos::from(self.budget.window));
        let hold = now.saturating_sub(Nanos::from(self.budget.window.max(WARNING_HOLD)));
        let newest = self.ring.get((self.head + Self::CAPACITY - 1) % Self::CAPACITY);
        let mut w = OverrunWindow {
            recent: self.len > 0 && newest.is_some_and(|o| o.at >= hold),
            ..OverrunWindow::default()
        };
        for k in 0..self.len {
            let i = (self.head + Self::CAPACITY - 1 - k) % Self::CAPACITY;
            let Some(o) = self.ring.get(i) else { break };
            // Newest first: the first one outside the window ends the scan.
            if o.at < from {
                break;
            }
            w.overruns += 1;
            w.worst_late_ns = w.worst_late_ns.max(o.late_ns);
            w.skipped_periods = w.skipped_periods.saturating_add(o.skipped);
            w.stalled_ns = w.stalled_ns.saturating_add(o.late_ns);
        }
        w.over_budget = w.overruns > self.budget.max_overruns
            || u128::from(w.stalled_ns) > self.budget.max_stalled.as_nanos();
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn counts_within_the_window_and_trips_one_past_the_budget() {
        let mut m = TimingMonitor::new(OverrunBudget {
            max_overruns: 2,
            max_stalled: Duration::from_millis(50),
            window: Duration::from_millis(50),
        });
        assert_eq!(m.window(Nanos(MS)), OverrunWindow::default());
        m.record(Nanos(10 * MS), 2 * MS, 2);
        m.record(Nanos(20 * MS), 3 * MS, 3);
        let w = m.window(Nanos(30 * MS));
        assert_eq!(
            (
                w.overruns,
                w.worst_late_ns,
                w.skipped_periods,
                w.stalled_ns,
                w.over_budget
            ),
            (2, 3 * MS, 5, 5 * MS, false)
        );
        assert!(w.recent);
        m.record(Nanos(40 * MS), MS, 1);
        assert!(m.window(Nanos(40 * MS)).over_budget);
        // The first one leaves the window at 60 ms (10 ms + 50 ms is still inside).
        assert!(m.window(Nanos(60 * MS)).over_budget);
        let w = m.window(Nanos(60 * MS + 1));
        assert_eq!((w.overruns, w.worst_late_ns, w.over_budget), (2, 3 * MS, false));
        let w = m.window(Nanos(200 * MS));
        assert_eq!(
            (w.overruns, w.recent),
            (0, true),
            "the warning outlasts the window"
        );
        assert!(m.window(Nanos(1040 * MS)).recent);
        assert_eq!(m.window(Nanos(1040 * MS + 1)), OverrunWindow::default());
    }

    #[test]
    fn a_full_ring_keeps_the_newest_and_saturates() {
        let mut m = TimingMonitor::new(OverrunBudget {
            max_overruns: 63,
            max_stalled: Duration::from_secs(1),
            window: Duration::from_secs(1),
        });
        for k in 0..200u64 {
            m.record(Nanos(k * MS), k, 1);
        }
        let w = m.window(Nanos(200 * MS));
        assert_eq!(w.overruns as usize, TimingMonitor::CAPACITY);
        assert_eq!(w.worst_late_ns, 199);
        assert!(w.over_budget);
    }

    #[test]
    fn stalled_time_over_its_budget_trips_with_few_overruns() {
        let mut m = TimingMonitor::new(OverrunBudget::DEFAULT);
        // Two stalls of 12 ms within 50 ms: 24 ms stood still, within the 25 ms budget.
        m.record(Nanos(100 * MS), 12 * MS, 12);
        m.record(Nanos(130 * MS), 12 * MS, 12);
        let w = m.window(Nanos(131 * MS));
        assert_eq!((w.overruns, w.stalled_ns, w.over_budget), (2, 24 * MS, false));
        // One more of 2 ms: 26 ms, over it, with 3 overruns (the count's budget is 6).
        m.record(Nanos(140 * MS), 2 * MS, 2);
        let w = m.window(Nanos(141 * MS));
        assert_eq!((w.overruns, w.stalled_ns, w.over_budget), (3, 26 * MS, true));
        // The first leaves the window after 150 ms: 14 ms left.
        let w = m.window(Nanos(150 * MS + 1));
        assert_eq!((w.overruns, w.stalled_ns, w.over_budget), (2, 14 * MS, false));
    }
}
