//! Sequence-number bookkeeping of received datagrams: loss, reordering, duplicates, restarts.
//!
//! cannelloni numbers its datagrams with a `uint8_t` that starts at 0 and wraps (`m_sequenceNumber++` in
//! `udpthread.cpp`) and does not check them on receipt. Here the receiver classifies every datagram
//! against the next expected number, with a 64-datagram window of what was seen behind it:
//!
//! - the expected number: in order;
//! - 1..=127 ahead: the numbers in between are a *gap* (counted as lost until they turn up);
//! - up to 64 behind: *late* (reordered) if not seen yet — it fills a gap, so lost = gaps − late — or a
//!   *duplicate* if seen (numbers before the first datagram, or before a resynchronisation, count as
//!   seen: they fill no gap);
//! - further behind: the sender most likely restarted (its counter began again at 0), so the tracker
//!   *resynchronises* on it. A sender that restarts after fewer than 64 datagrams looks like duplicates
//!   at first; two duplicates in a row with consecutive numbers (which a network does not make, a
//!   restarted sender does) are taken as the restart, so at most one datagram is dropped for it.
//!
//! With 8-bit numbers a gap of 128 or more is indistinguishable from reordering; at one datagram per
//! frame and a 1 kHz cycle, 64 datagrams are about 20 ms, far beyond any reordering on a LAN. The tracker
//! only classifies; what to deliver is the caller's choice ([`super::UdpBus`] drops duplicates only).

/// Datagrams remembered behind the expected number.
pub const WINDOW: u8 = 64;

/// How a datagram's sequence number relates to those before it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Arrival {
    /// The first datagram, or the expected next one.
    InOrder,
    /// Ahead of the expected number: `skipped` datagrams in between have not arrived (yet).
    AfterGap {
        /// Sequence numbers skipped, 1..=127.
        skipped: u8,
    },
    /// Behind the expected number and not seen before: it arrived after later ones.
    Late,
    /// Seen before (within the window).
    Duplicate,
    /// Far behind the expected number: taken as a restarted sender; tracking starts again from it.
    Resync,
}

/// Running counts of [`Arrival`]s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct SequenceCounters {
    /// Sequence numbers skipped by forward jumps, since open.
    pub gaps: u64,
    /// Datagrams that arrived after later ones (each filled one gap).
    pub late: u64,
    /// Datagrams seen twice.
    pub duplicates: u64,
    /// Restarts of the sender detected.
    pub resyncs: u64,
}

impl SequenceCounters {
    /// Datagrams missing: skipped and not arrived late. (A datagram that arrives after it left the window
    /// stays counted as lost.)
    #[must_use]
    pub const fn lost(&self) -> u64 {
        self.gaps.saturating_sub(self.late)
    }
}

/// Classifies sequence numbers; fixed-size state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SequenceTracker {
    /// The next expected number; `None` before the first datagram.
    expected: Option<u8>,
    /// Bit k set: number `expected - 1 - k` was seen.
    seen: u64,
    /// The number of the previous datagram if it was a duplicate.
    last_duplicate: Option<u8>,
    counters: SequenceCounters,
}

impl SequenceTracker {
    /// A tracker that has seen nothing.
    #[must_use]
    pub const fn new() -> SequenceTracker {
        SequenceTracker {
            expected: None,
            seen: 0,
            last_duplicate: None,
            counters: SequenceCounters {
                gaps: 0,
                late: 0,
                duplicates: 0,
                resyncs: 0,
            },
        }
    }

    /// Classify a datagram numbered `seq` and count it.
    pub fn observe(&mut self, seq: u8) -> Arrival {
        let previous_duplicate = self.last_duplicate.take();
        let Some(expected) = self.expected else {
            self.restart_at(seq);
            return Arrival::InOrder;
        };
        let ahead = seq.wrapping_sub(expected);
        if ahead < 128 {
            // `ahead` numbers were skipped; shift them (and `seq` itself) into the window.
            self.seen = self.seen.checked_shl(u32::from(ahead) + 1).unwrap_or(0) | 1;
            self.expected = Some(seq.wrapping_add(1));
            if ahead == 0 {
                return Arrival::InOrder;
            }
            self.counters.gaps += u64::from(ahead);
            return Arrival::AfterGap { skipped: ahead };
        }
        // Behind: `expected - 1 - behind` == seq.
        let behind = expected.wrapping_sub(seq).wrapping_sub(1);
        if behind >= WINDOW {
            self.counters.resyncs += 1;
            self.restart_at(seq);
            return Arrival::Resync;
        }
        let bit = 1u64 << behind;
        if self.seen & bit != 0 {
            if previous_duplicate == Some(seq.wrapping_sub(1)) {
                self.counters.resyncs += 1;
                self.restart_at(seq);
                return Arrival::Resync;
            }
            self.last_duplicate = Some(seq);
            self.counters.duplicates += 1;
            Arrival::Duplicate
        } else {
            self.seen |= bit;
            self.counters.late += 1;
            Arrival::Late
        }
    }

    /// Track from `seq` on. The numbers before it were never waited for, so the window counts them as
    /// seen: one that turns up is a duplicate (dropped), not a late arrival filling a gap that was never
    /// counted (which would hide a later loss from [`SequenceCounters::lost`]).
    fn restart_at(&mut self, seq: u8) {
        self.expected = Some(seq.wrapping_add(1));
        self.seen = u64::MAX;
    }

    /// The counts so far.
    #[must_use]
    pub const fn counters(&self) -> SequenceCounters {
        self.counters
    }

    /// The next expected sequence number (`None` before the first datagram).
    #[must_use]
    pub const fn expected(&self) -> Option<u8> {
        self.expected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(seqs: &[u8]) -> (Vec<Arrival>, SequenceCounters) {
        let mut t = SequenceTracker::new();
        let a = seqs.iter().map(|&s| t.observe(s)).collect();
        (a, t.counters())
    }

    #[test]
    fn in_order_across_the_wrap() {
        let seqs: Vec<u8> = (250..=255).chain(0..=5).collect();
        let (a, c) = run(&seqs);
        assert!(a.iter().all(|&x| x == Arrival::InOrder));
        assert_eq!(c, SequenceCounters::default());
    }

    #[test]
    fn a_gap_counts_lost_until_the_datagram_turns_up() {
        let (a, c) = run(&[10, 11, 14, 15]);
        assert_eq!(a[2], Arrival::AfterGap { skipped: 2 });
        assert_eq!((c.gaps, c.lost()), (2, 2));
        let (a, c) = run(&[10, 11, 14, 12, 13, 15]);
        assert_eq!(&a[3..5], &[Arrival::Late, Arrival::Late]);
        assert_eq!((c.gaps, c.late, c.lost()), (2, 2, 0));
    }

    #[test]
    fn swapped_pair_is_one_late_no_loss() {
        let (a, c) = run(&[254, 0, 255, 1]);
        assert_eq!(
            a,
            [
                Arrival::InOrder,
                Arrival::AfterGap { skipped: 1 },
                Arrival::Late,
                Arrival::InOrder
            ]
        );
        assert_eq!((c.lost(), c.late, c.duplicates), (0, 1, 0));
    }

    #[test]
    fn duplicates_are_recognised_in_the_window() {
        let (a, c) = run(&[1, 2, 3, 2, 5, 3, 3, 4]);
        assert_eq!(a[3], Arrival::Duplicate);
        assert_eq!(&a[5..], &[Arrival::Duplicate, Arrival::Duplicate, Arrival::Late]);
        assert_eq!((c.duplicates, c.lost()), (3, 0));
        // The window edge: 64 behind is a duplicate, 65 behind a restart.
        let mut t = SequenceTracker::new();
        for s in 0..=64u8 {
            t.observe(s);
        }
        assert_eq!(t.observe(1), Arrival::Duplicate);
        assert_eq!(t.observe(0), Arrival::Resync);
        assert_eq!(t.expected(), Some(1));
    }

    #[test]
    fn a_restarted_sender_resynchronises() {
        let (a, c) = run(&[100, 101, 102, 0, 1, 2]);
        assert_eq!(a[3], Arrival::Resync);
        assert!(a[4..].iter().all(|&x| x == Arrival::InOrder));
        assert_eq!((c.resyncs, c.lost()), (1, 0));
    }

    #[test]
    fn an_early_restart_is_recognised_by_a_run_of_duplicates() {
        let (a, c) = run(&[0, 1, 2, 3, 4, 0, 1, 2, 3, 4, 5]);
        assert_eq!(&a[5..8], &[Arrival::Duplicate, Arrival::Resync, Arrival::InOrder]);
        assert!(a[8..].iter().all(|&x| x == Arrival::InOrder));
        assert_eq!((c.duplicates, c.resyncs, c.lost()), (1, 1, 0));
    }

    #[test]
    fn a_datagram_from_before_tracking_began_hides_no_loss() {
        // 3 was sent before the first datagram seen (5): it fills no gap, so it cannot cancel the loss
        // of 6 (found by the fuzz target `udp_sequence`: late exceeded gaps, lost read 0).
        let (a, c) = run(&[5, 3, 7]);
        assert_eq!(a[1], Arrival::Duplicate);
        assert_eq!((c.gaps, c.late, c.lost()), (1, 0, 1));
        // The same after a restart.
        let (a, c) = run(&[100, 101, 0, 250, 2]);
        assert_eq!(a[2..4], [Arrival::Resync, Arrival::Duplicate]);
        assert_eq!((c.gaps, c.late, c.lost()), (1, 0, 1));
    }

    #[test]
    fn big_gaps_clear_the_window() {
        let (a, c) = run(&[0, 127, 1]);
        assert_eq!(a[1], Arrival::AfterGap { skipped: 126 });
        // 1 is 126 behind 128: out of the window.
        assert_eq!(a[2], Arrival::Resync);
        assert_eq!(c.gaps, 126);
    }
}
