//! [`SendBuffer`]: the send buffer of a cannelloni gateway between the boards and the daemon, so that
//! its effect on the control loop can be measured (`--udp-buffer-us`, docs/socketcan.md).
//!
//! cannelloni (UDP mode) does not send a CAN frame when it arrives: it appends it to a buffer and sends
//! the buffer as one datagram when a periodic timer of `-t` µs fires (default 100 000 µs) or when the
//! next frame might not fit the datagram. The timer is armed when a frame enters an empty buffer and
//! disarmed when it fires on an empty one. [`SendBuffer`] keeps that schedule for the simulated boards'
//! replies: they are held here and handed to the UDP bus only when the timer fires or the buffer is
//! full, then leave in one datagram (with `until-flush` batching).
//!
//! What it does not do: cannelloni's per-id timeout table (`-T`), or any delay in the other direction
//! (the daemon's SYNC and commands reach the boards at once, as they would through a gateway whose
//! topside end is rtd's own `UdpBus`, which sends every cycle).

use rtd_can::bus::udp::wire::{HEADER_LEN, MAX_CLASSIC_RECORD_LEN};
use rtd_can::frame::CanFrame;
use rtd_time::Nanos;
use std::time::Duration;

/// Replies held until cannelloni's timer would send them.
#[derive(Debug)]
pub struct SendBuffer {
    interval: Nanos,
    /// Most frames per datagram (cannelloni sends early when the next frame might not fit).
    capacity: usize,
    /// When the timer fires next; `None` while disarmed.
    next_fire: Option<Nanos>,
    frames: Vec<CanFrame>,
}

impl SendBuffer {
    /// A buffer flushed every `interval` (cannelloni's `-t`), of datagrams of at most `max_datagram`
    /// bytes (counting every frame at its largest classic size).
    #[must_use]
    pub fn new(interval: Duration, max_datagram: usize) -> Self {
        let capacity = (max_datagram.saturating_sub(HEADER_LEN) / MAX_CLASSIC_RECORD_LEN).max(1);
        SendBuffer {
            interval: Nanos(u64::try_from(interval.as_nanos()).unwrap_or(u64::MAX).max(1)),
            capacity,
            next_fire: None,
            frames: Vec::with_capacity(capacity),
        }
    }

    /// Holds `frame`; arms the timer if the buffer was empty.
    pub fn push(&mut self, now: Nanos, frame: CanFrame) {
        if self.next_fire.is_none() {
            self.next_fire = Some(now + self.interval);
        }
        self.frames.push(frame);
    }

    /// The frames to send now, if the timer has fired or the buffer is full (then drained from the
    /// buffer by the caller); re-arms the periodic timer, or disarms it on an empty buffer.
    pub fn due(&mut self, now: Nanos) -> Option<std::vec::Drain<'_, CanFrame>> {
        let full = self.frames.len() >= self.capacity;
        let fired = self.next_fire.is_some_and(|t| t <= now);
        if !(full || fired) {
            return None;
        }
        if fired {
            // Periodic, like a timerfd interval: the next expiry one interval later (never in the past).
            self.next_fire = if self.frames.is_empty() {
                None
            } else {
                self.next_fire.map(|t| {
                    let next = t + self.interval;
                    if next <= now { now + self.interval } else { next }
                })
            };
        }
        if self.frames.is_empty() {
            return None;
        }
        Some(self.frames.drain(..))
    }

    /// How long until the timer fires (`None` while disarmed).
    #[must_use]
    pub fn until_due(&self, now: Nanos) -> Option<Duration> {
        self.next_fire.map(|t| t.saturating_sub(now).as_duration())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(id: u16) -> CanFrame {
        CanFrame::new(id, &[1, 2, 3]).unwrap()
    }

    #[test]
    fn frames_wait_for_the_periodic_timer_like_cannellonis() {
        let mut b = SendBuffer::new(Duration::from_millis(100), 1472);
        assert!(b.due(Nanos(0)).is_none());
        b.push(Nanos::from_millis(1), frame(0x101));
        assert_eq!(
            b.until_due(Nanos::from_millis(1)),
            Some(Duration::from_millis(100))
        );
        b.push(Nanos::from_millis(2), frame(0x182));
        assert!(
            b.due(Nanos::from_millis(100)).is_none(),
            "held until the timer fires"
        );
        assert_eq!(b.due(Nanos::from_millis(101)).map(Iterator::count), Some(2));
        // Still armed (periodic); it disarms when it fires on an empty buffer.
        assert_eq!(
            b.until_due(Nanos::from_millis(101)),
            Some(Duration::from_millis(100))
        );
        assert!(b.due(Nanos::from_millis(201)).is_none());
        assert_eq!(b.until_due(Nanos::from_millis(201)), None);
    }

    #[test]
    fn a_full_buffer_is_sent_before_the_timer() {
        let mut b = SendBuffer::new(Duration::from_secs(1), 18 + 2 * MAX_CLASSIC_RECORD_LEN);
        b.push(Nanos(0), frame(1));
        assert!(b.due(Nanos(1)).is_none());
        b.push(Nanos(2), frame(2));
        b.push(Nanos(3), frame(3));
        assert_eq!(b.due(Nanos(4)).map(Iterator::count), Some(3));
    }
}
