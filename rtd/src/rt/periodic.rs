//! The cycle timer: absolute deadlines, lateness and busy time per cycle, overruns skip whole periods.
//!
//! Cycle `k` is due at `start + k·period`. [`Periodic::wait`] sleeps to the next due time and reports how
//! late the thread woke. [`Periodic::finish`] is called when the cycle's work is done: if the work ran
//! past one or more later due times, those cycles are *skipped* (counted, never run back to back), so the
//! loop stays phase-locked to the original schedule without bursting. The schedule arithmetic is pure
//! ([`Periodic::finish`] takes `now`), so it is tested without sleeping.

use nix::errno::Errno;

use super::clock::{monotonic_now, sleep_until};

/// One wake-up of the periodic loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// The due time of this cycle, ns on `CLOCK_MONOTONIC`.
    pub deadline_ns: u64,
    /// When the thread actually woke, ns on `CLOCK_MONOTONIC` (≥ `deadline_ns`).
    pub now_ns: u64,
    /// `now_ns − deadline_ns`: the scheduling latency of this wake-up, ns.
    pub lateness_ns: u64,
}

/// What [`Periodic::finish`] found about the cycle that just ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CycleEnd {
    /// Time from the wake-up to the end of the work, ns.
    pub busy_ns: u64,
    /// Whole periods skipped because the work (plus lateness) ran past the next due time; 0 normally.
    pub skipped: u64,
}

/// An absolute-deadline periodic timer on `CLOCK_MONOTONIC`.
#[derive(Clone, Debug)]
pub struct Periodic {
    period_ns: u64,
    next_ns: u64,
    woke_ns: u64,
    overruns: u64,
    skipped: u64,
}

impl Periodic {
    /// A timer whose first cycle is due one period after `start_ns`. `period_ns` must be > 0 (the config
    /// guarantees it); 0 is treated as 1 ns.
    #[must_use]
    pub fn new(start_ns: u64, period_ns: u64) -> Self {
        let period_ns = period_ns.max(1);
        Self {
            period_ns,
            next_ns: start_ns.saturating_add(period_ns),
            woke_ns: start_ns,
            overruns: 0,
            skipped: 0,
        }
    }

    /// The period, ns.
    #[must_use]
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The due time of the next cycle, ns.
    #[must_use]
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }

    /// Cycles whose work overran the next due time, since start.
    #[must_use]
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Periods skipped because of overruns, since start (≥ `overruns`).
    #[must_use]
    pub fn skipped_periods(&self) -> u64 {
        self.skipped
    }

    /// Sleeps until the next due time and returns the wake-up.
    ///
    /// # Errors
    /// `clock_nanosleep`'s errno other than `EINTR` (which is retried).
    pub fn wait(&mut self) -> Result<Wake, Errno> {
        sleep_until(self.next_ns)?;
        Ok(self.woke(monotonic_now()))
    }

    /// Records a wake-up at `now_ns` for the current due time (what [`Periodic::wait`] does after sleeping).
    pub fn woke(&mut self, now_ns: u64) -> Wake {
        // clock_nanosleep never returns early for TIMER_ABSTIME, but a clock read that is equal or a
        // caller-supplied time must not underflow.
        let now_ns = now_ns.max(self.next_ns);
        self.woke_ns = now_ns;
        Wake {
            deadline_ns: self.next_ns,
            now_ns,
            lateness_ns: now_ns - self.next_ns,
        }
    }

    /// Ends the current cycle at `now_ns`: advances the schedule by one period, or, if `now_ns` has
    /// already reached that next due time, by as many whole periods as needed to put it in the future.
    pub fn finish(&mut self, now_ns: u64) -> CycleEnd {
        let busy_ns = now_ns.saturating_sub(self.woke_ns);
        let mut next = self.next_ns.saturating_add(self.period_ns);
        let mut skipped = 0;
        if now_ns >= next {
            // Every due time in [next, now] is skipped; the next cycle runs at the first due time after now.
            skipped = (now_ns - next) / self.period_ns + 1;
            next = next.saturating_add(skipped.saturating_mul(self.period_ns));
            self.overruns += 1;
            self.skipped += skipped;
        }
        self.next_ns = next;
        CycleEnd { busy_ns, skipped }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn on_time_cycles_advance_by_one_period() {
        let mut p = Periodic::new(10 * MS, MS);
        assert_eq!(p.next_deadline_ns(), 11 * MS);
        let w = p.woke(11 * MS + 20_000);
        assert_eq!(w.lateness_ns, 20_000);
        let end = p.finish(11 * MS + 300_000);
        assert_eq!(
            end,
            CycleEnd {
                busy_ns: 280_000,
                skipped: 0
            }
        );
        assert_eq!(p.next_deadline_ns(), 12 * MS);
        assert_eq!(p.overruns(), 0);
    }

    #[test]
    fn an_overrun_skips_whole_periods_and_keeps_the_phase() {
        let mut p = Periodic::new(0, MS);
        p.woke(MS);
        // Work ends 3.5 periods after the wake-up: due times 2, 3, 4 ms have passed.
        let end = p.finish(4 * MS + MS / 2);
        assert_eq!(end.skipped, 3);
        assert_eq!(
            p.next_deadline_ns(),
            5 * MS,
            "phase-locked to the original schedule"
        );
        assert_eq!((p.overruns(), p.skipped_periods()), (1, 3));
    }

    #[test]
    fn ending_exactly_on_the_next_due_time_is_an_overrun() {
        let mut p = Periodic::new(0, MS);
        p.woke(MS);
        assert_eq!(p.finish(2 * MS).skipped, 1);
        assert_eq!(p.next_deadline_ns(), 3 * MS);
    }

    #[test]
    fn never_bursts_after_a_long_stall() {
        let mut p = Periodic::new(0, MS);
        p.woke(MS);
        p.finish(1_000 * MS + 1);
        // The next cycle is in the future relative to the stall's end: no run of back-to-back cycles.
        assert!(p.next_deadline_ns() > 1_000 * MS + 1);
        assert!(p.next_deadline_ns() <= 1_001 * MS + 1);
    }

    #[test]
    fn waits_really_sleep_to_the_deadline() {
        let mut p = Periodic::new(monotonic_now(), MS);
        for _ in 0..5 {
            let w = p.wait().unwrap();
            assert!(w.now_ns >= w.deadline_ns);
            let now = monotonic_now();
            p.finish(now);
        }
    }
}
