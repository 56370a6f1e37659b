//! A fixed-capacity queue of frames waiting for their release time (no allocation).
//!
//! Frames come out in release-time order, ties in insertion order, so a constant reply delay keeps
//! the boards' frame order. Overflow drops the new frame and counts it.

use crate::config::OUTBOX_CAPACITY;
use rtd_can::CanFrame;
use rtd_time::Nanos;

#[derive(Clone, Copy, Debug)]
struct Slot {
    release: Nanos,
    seq: u64,
    frame: CanFrame,
}

/// Frames in flight from one joint's boards.
#[derive(Clone, Debug)]
pub(crate) struct Outbox {
    slots: [Option<Slot>; OUTBOX_CAPACITY],
    /// Occupied slots (lets the common empty case skip the scan).
    len: usize,
    next_seq: u64,
    overflows: u64,
}

impl Outbox {
    pub(crate) fn new() -> Self {
        Self {
            slots: [None; OUTBOX_CAPACITY],
            len: 0,
            next_seq: 0,
            overflows: 0,
        }
    }

    /// Queues `frame` for `release`; `false` (and counted) if full.
    pub(crate) fn push(&mut self, release: Nanos, frame: CanFrame) -> bool {
        let seq = self.next_seq;
        self.next_seq += 1;
        if let Some(free) = self.slots.iter_mut().find(|s| s.is_none()) {
            *free = Some(Slot { release, seq, frame });
            self.len += 1;
            true
        } else {
            self.overflows += 1;
            false
        }
    }

    fn earliest(&self) -> Option<(usize, Slot)> {
        if self.len == 0 {
            return None;
        }
        self.slots
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|s| (i, s)))
            .min_by_key(|(_, s)| (s.release, s.seq))
    }

    /// The earliest frame due at `now`, removed.
    pub(crate) fn pop_due(&mut self, now: Nanos) -> Option<CanFrame> {
        let (i, slot) = self.earliest()?;
        if slot.release > now {
            return None;
        }
        if let Some(s) = self.slots.get_mut(i) {
            *s = None;
            self.len -= 1;
        }
        Some(slot.frame)
    }

    /// Release time of the earliest queued frame.
    pub(crate) fn next_release(&self) -> Option<Nanos> {
        self.earliest().map(|(_, s)| s.release)
    }

    /// Frames dropped because the queue was full.
    pub(crate) const fn overflows(&self) -> u64 {
        self.overflows
    }

    pub(crate) fn clear(&mut self) {
        self.slots = [None; OUTBOX_CAPACITY];
        self.len = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(id: u16) -> CanFrame {
        CanFrame::new(id, &[1]).unwrap()
    }

    #[test]
    fn frames_leave_in_release_then_insertion_order() {
        let mut o = Outbox::new();
        assert!(o.push(Nanos(20), f(1)));
        assert!(o.push(Nanos(10), f(2)));
        assert!(o.push(Nanos(10), f(3)));
        assert_eq!(o.pop_due(Nanos(5)), None);
        assert_eq!(o.next_release(), Some(Nanos(10)));
        assert_eq!(o.pop_due(Nanos(30)).map(|x| x.id()), Some(2));
        assert_eq!(o.pop_due(Nanos(30)).map(|x| x.id()), Some(3));
        assert_eq!(o.pop_due(Nanos(30)).map(|x| x.id()), Some(1));
        assert_eq!(o.pop_due(Nanos(30)), None);
    }

    #[test]
    fn overflow_drops_and_counts() {
        let mut o = Outbox::new();
        for _ in 0..OUTBOX_CAPACITY {
            assert!(o.push(Nanos(0), f(1)));
        }
        assert!(!o.push(Nanos(0), f(2)));
        assert_eq!(o.overflows(), 1);
    }
}
