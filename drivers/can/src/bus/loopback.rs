//! An in-process bus between exactly two ends, for tests and for wiring a simulator to a controller
//! in one process.
//!
//! Each direction is a preallocated single-producer/single-consumer ring (`ringbuf`), so `send` and
//! `try_recv` neither allocate nor lock, and the two ends may live in different threads. A frame sent
//! on one end is received, in order, on the other; an end never receives its own frames (like a
//! SocketCAN socket with `recv_own_msgs` off).
//!
//! Fault knobs for tests: a [`LoopbackInjector`] per end queues controller error events
//! ([`BusErrorEvent`]) and puts that end bus-off. It does not drop, delay or corrupt frames: those
//! knobs belong to the simulator's bus, which models the devices as well.
//!
//! Each end has an `eventfd` ([`CanBus::poll_fd`]) that becomes readable when a frame or an event is
//! queued for it, so a caller can wait for a loopback end in one `ppoll` with its other buses (one
//! `write(2)` per send; if the kernel refuses the eventfd, the end has no descriptor). `wait_rx` polls the
//! ring with short sleeps; it is meant for non-RT callers and tests.

use super::{BusError, BusErrorEvent, BusEvent, CanBus};
use crate::frame::CanFrame;
use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use core::time::Duration;
use nix::sys::eventfd::{EfdFlags, EventFd};
use ringbuf::traits::{Consumer, Observer, Producer, Split};
use ringbuf::{HeapCons, HeapProd, HeapRb};
use rtd_time::{Clock, MonotonicClock, Nanos};
use std::os::fd::{AsFd, BorrowedFd};
use std::sync::Arc;

/// Sleep between checks in [`LoopbackBus::wait_rx`].
const WAIT_POLL_INTERVAL: Duration = Duration::from_micros(50);

/// The injectable error events, in delivery order (most severe first, as SocketCAN reports them).
const EVENT_ORDER: [BusErrorEvent; 12] = [
    BusErrorEvent::BusOff,
    BusErrorEvent::Restarted,
    BusErrorEvent::ErrorPassive,
    BusErrorEvent::ErrorWarning,
    BusErrorEvent::ErrorActive,
    BusErrorEvent::RxOverflow,
    BusErrorEvent::NoAck,
    BusErrorEvent::Protocol,
    BusErrorEvent::Transceiver,
    BusErrorEvent::TxTimeout,
    BusErrorEvent::LostArbitration,
    BusErrorEvent::Other,
];

/// The event's position in [`EVENT_ORDER`]; an exhaustive match, so a new variant cannot be forgotten.
const fn event_index(ev: BusErrorEvent) -> u32 {
    match ev {
        BusErrorEvent::BusOff => 0,
        BusErrorEvent::Restarted => 1,
        BusErrorEvent::ErrorPassive => 2,
        BusErrorEvent::ErrorWarning => 3,
        BusErrorEvent::ErrorActive => 4,
        BusErrorEvent::RxOverflow => 5,
        BusErrorEvent::NoAck => 6,
        BusErrorEvent::Protocol => 7,
        BusErrorEvent::Transceiver => 8,
        BusErrorEvent::TxTimeout => 9,
        BusErrorEvent::LostArbitration => 10,
        BusErrorEvent::Other => 11,
    }
}

fn event_bit(ev: BusErrorEvent) -> u32 {
    1 << event_index(ev)
}

/// State of one end shared with its injector and its peer.
#[derive(Debug)]
struct EndState {
    /// Readable while something may be queued for this end (`None`: the kernel refused an eventfd).
    ready: Option<EventFd>,
    /// Pending injected error events of this end, one bit per [`EVENT_ORDER`] entry.
    pending: AtomicU32,
    /// This end's controller is bus-off: sends fail.
    bus_off: AtomicBool,
    /// Set when this end is dropped.
    closed: AtomicBool,
}

impl EndState {
    fn new() -> Self {
        Self {
            ready: EventFd::from_flags(EfdFlags::EFD_NONBLOCK | EfdFlags::EFD_CLOEXEC).ok(),
            pending: AtomicU32::new(0),
            bus_off: AtomicBool::new(false),
            closed: AtomicBool::new(false),
        }
    }

    /// Something was queued for this end: make its descriptor readable.
    fn signal(&self) {
        if let Some(fd) = &self.ready {
            // Fails only if the counter would overflow (it is then readable anyway).
            let _ = fd.write(1);
        }
    }

    /// The end found nothing queued: make the descriptor unreadable again (before looking once more, so a
    /// frame queued meanwhile leaves it readable).
    fn reset(&self) {
        if let Some(fd) = &self.ready {
            // EAGAIN: already unreadable.
            let _ = fd.read();
        }
    }
}

/// One end of an in-process bus. Create a connected pair with [`pair`].
pub struct LoopbackBus {
    name: &'static str,
    tx: HeapProd<CanFrame>,
    rx: HeapCons<CanFrame>,
    own: Arc<EndState>,
    peer: Arc<EndState>,
}

impl core::fmt::Debug for LoopbackBus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LoopbackBus")
            .field("name", &self.name)
            .field("rx_pending", &self.rx.occupied_len())
            .field("bus_off", &self.own.bus_off.load(Ordering::Relaxed))
            .finish_non_exhaustive()
    }
}

/// Two connected ends, named `"loopback-a"` and `"loopback-b"`, each direction holding up to
/// `capacity` frames (at least 1). Allocates both rings now; nothing allocates afterwards.
#[must_use]
pub fn pair(capacity: usize) -> (LoopbackBus, LoopbackBus) {
    let capacity = capacity.max(1);
    let (a_tx, b_rx) = HeapRb::<CanFrame>::new(capacity).split();
    let (b_tx, a_rx) = HeapRb::<CanFrame>::new(capacity).split();
    let a_state = Arc::new(EndState::new());
    let b_state = Arc::new(EndState::new());
    let a = LoopbackBus {
        name: "loopback-a",
        tx: a_tx,
        rx: a_rx,
        own: a_state.clone(),
        peer: b_state.clone(),
    };
    let b = LoopbackBus {
        name: "loopback-b",
        tx: b_tx,
        rx: b_rx,
        own: b_state,
        peer: a_state,
    };
    (a, b)
}

impl LoopbackBus {
    /// A handle to inject faults into this end (cloneable, `Send`, usable from another thread).
    #[must_use]
    pub fn injector(&self) -> LoopbackInjector {
        LoopbackInjector {
            state: self.own.clone(),
        }
    }

    /// Frames waiting to be received on this end.
    #[must_use]
    pub fn rx_pending(&self) -> usize {
        self.rx.occupied_len()
    }

    fn take_pending_event(&self) -> Option<BusErrorEvent> {
        let mut cur = self.own.pending.load(Ordering::Acquire);
        while cur != 0 {
            let lowest = cur & cur.wrapping_neg();
            match self.own.pending.compare_exchange_weak(
                cur,
                cur & !lowest,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => {
                    let idx = lowest.trailing_zeros() as usize;
                    return Some(EVENT_ORDER.get(idx).copied().unwrap_or(BusErrorEvent::Other));
                }
                Err(actual) => cur = actual,
            }
        }
        None
    }

    fn has_event(&self) -> bool {
        !self.rx.is_empty() || self.own.pending.load(Ordering::Acquire) != 0
    }
}

impl Drop for LoopbackBus {
    fn drop(&mut self) {
        self.own.closed.store(true, Ordering::Release);
        // Wake a peer waiting on its descriptor: its next send reports the close.
        self.peer.signal();
    }
}

impl CanBus for LoopbackBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        if self.own.bus_off.load(Ordering::Acquire) {
            return Err(BusError::BusOff);
        }
        if self.peer.closed.load(Ordering::Acquire) {
            return Err(BusError::Closed);
        }
        self.tx.try_push(*frame).map_err(|_| BusError::TxFull)?;
        self.peer.signal();
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        // Controller events first: they are about the state the frames were received in.
        if let Some(ev) = self.take_pending_event() {
            return Ok(Some(BusEvent::Error(ev)));
        }
        if let Some(frame) = self.rx.try_pop() {
            return Ok(Some(BusEvent::Frame(frame)));
        }
        self.own.reset();
        if let Some(ev) = self.take_pending_event() {
            return Ok(Some(BusEvent::Error(ev)));
        }
        Ok(self.rx.try_pop().map(BusEvent::Frame))
    }

    fn poll_fd(&self) -> Option<BorrowedFd<'_>> {
        self.own.ready.as_ref().map(AsFd::as_fd)
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        if self.has_event() {
            return Ok(true);
        }
        let clock = MonotonicClock;
        let deadline: Nanos = clock.now() + timeout;
        loop {
            let now = clock.now();
            if now >= deadline {
                return Ok(self.has_event());
            }
            std::thread::sleep((deadline - now).as_duration().min(WAIT_POLL_INTERVAL));
            if self.has_event() {
                return Ok(true);
            }
            if self.peer.closed.load(Ordering::Acquire) {
                return Err(BusError::Closed);
            }
        }
    }

    fn name(&self) -> &str {
        self.name
    }
}

/// Fault knobs of one [`LoopbackBus`] end.
#[derive(Clone, Debug)]
pub struct LoopbackInjector {
    state: Arc<EndState>,
}

impl LoopbackInjector {
    /// Queue `event` for the end's next `try_recv` (before any pending frame). Queuing the same event
    /// twice before it is received delivers it once, like a controller state that is reported, not counted.
    pub fn inject(&self, event: BusErrorEvent) {
        self.state.pending.fetch_or(event_bit(event), Ordering::AcqRel);
        self.state.signal();
    }

    /// Put the end bus-off (`true`: sends fail with [`BusError::BusOff`] and a
    /// [`BusErrorEvent::BusOff`] is queued) or restart it (`false`: sends work again and a
    /// [`BusErrorEvent::Restarted`] is queued). Setting the current state again does nothing.
    pub fn set_bus_off(&self, bus_off: bool) {
        if self.state.bus_off.swap(bus_off, Ordering::AcqRel) != bus_off {
            self.inject(if bus_off {
                BusErrorEvent::BusOff
            } else {
                BusErrorEvent::Restarted
            });
        }
    }

    /// Whether the end is bus-off.
    #[must_use]
    pub fn is_bus_off(&self) -> bool {
        self.state.bus_off.load(Ordering::Acquire)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(id: u16) -> CanFrame {
        CanFrame::new(id, &[id as u8]).unwrap()
    }

    /// Whether `bus`'s descriptor is readable now.
    fn readable(bus: &LoopbackBus) -> bool {
        use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
        let mut fds = [PollFd::new(bus.poll_fd().unwrap(), PollFlags::POLLIN)];
        poll(&mut fds, PollTimeout::ZERO).unwrap() == 1
    }

    #[test]
    fn the_descriptor_is_readable_exactly_while_something_is_queued() {
        let (mut a, mut b) = pair(4);
        assert!(!readable(&b));
        a.send(&f(1)).unwrap();
        a.send(&f(2)).unwrap();
        assert!(readable(&b) && !readable(&a));
        assert!(matches!(b.try_recv(), Ok(Some(BusEvent::Frame(_)))));
        assert!(matches!(b.try_recv(), Ok(Some(BusEvent::Frame(_)))));
        // Drained: the next look that finds nothing makes it unreadable.
        assert_eq!(b.try_recv(), Ok(None));
        assert!(!readable(&b));
        b.injector().inject(BusErrorEvent::ErrorPassive);
        assert!(readable(&b));
        assert_eq!(
            b.try_recv(),
            Ok(Some(BusEvent::Error(BusErrorEvent::ErrorPassive)))
        );
        assert_eq!(b.try_recv(), Ok(None));
        assert!(!readable(&b));
    }

    #[test]
    fn event_order_and_index_agree() {
        for (i, ev) in EVENT_ORDER.iter().enumerate() {
            assert_eq!(event_index(*ev) as usize, i, "{ev:?}");
        }
    }

    #[test]
    fn conformance_suite_passes() {
        use super::super::conformance::{Backpressure, a_burst_arrives_complete_and_in_order, run_all};
        run_all(Backpressure::Lossless, || pair(64));
        let (mut a, mut b) = pair(64);
        a_burst_arrives_complete_and_in_order(&mut a, &mut b);
    }

    #[test]
    fn ring_full_reports_tx_full_and_keeps_earlier_frames() {
        let (mut a, mut b) = pair(2);
        a.send(&f(1)).unwrap();
        a.send(&f(2)).unwrap();
        assert_eq!(a.send(&f(3)), Err(BusError::TxFull));
        assert_eq!(b.rx_pending(), 2);
        assert_eq!(b.try_recv(), Ok(Some(BusEvent::Frame(f(1)))));
        a.send(&f(4)).unwrap();
        assert_eq!(b.try_recv(), Ok(Some(BusEvent::Frame(f(2)))));
        assert_eq!(b.try_recv(), Ok(Some(BusEvent::Frame(f(4)))));
    }

    #[test]
    fn bus_off_blocks_sends_and_is_reported_then_restart() {
        let (mut a, mut b) = pair(8);
        let inj = a.injector();
        b.send(&f(7)).unwrap();
        inj.set_bus_off(true);
        assert!(inj.is_bus_off());
        assert_eq!(a.send(&f(1)), Err(BusError::BusOff));
        assert_eq!(a.try_recv(), Ok(Some(BusEvent::Error(BusErrorEvent::BusOff))));
        assert_eq!(a.try_recv(), Ok(Some(BusEvent::Frame(f(7)))));
        inj.set_bus_off(false);
        assert_eq!(a.try_recv(), Ok(Some(BusEvent::Error(BusErrorEvent::Restarted))));
        assert_eq!(a.send(&f(1)), Ok(()));
        assert_eq!(b.try_recv(), Ok(Some(BusEvent::Frame(f(1)))));
        assert_eq!(a.try_recv(), Ok(None));
    }

    #[test]
    fn injected_events_arrive_most_severe_first_and_once() {
        let (mut a, _b) = pair(8);
        let inj = a.injector();
        inj.inject(BusErrorEvent::NoAck);
        inj.inject(BusErrorEvent::ErrorPassive);
        inj.inject(BusErrorEvent::NoAck);
        assert!(a.wait_rx(Duration::ZERO).unwrap());
        assert_eq!(
            a.try_recv(),
            Ok(Some(BusEvent::Error(BusErrorEvent::ErrorPassive)))
        );
        assert_eq!(a.try_recv(), Ok(Some(BusEvent::Error(BusErrorEvent::NoAck))));
        assert_eq!(a.try_recv(), Ok(None));
    }

    #[test]
    fn dropped_peer_is_reported_as_closed() {
        let (mut a, b) = pair(8);
        drop(b);
        assert_eq!(a.send(&f(1)), Err(BusError::Closed));
        assert_eq!(a.wait_rx(Duration::from_millis(1)), Err(BusError::Closed));
    }

    #[test]
    fn ends_work_from_two_threads() {
        let (mut a, mut b) = pair(16);
        let t = std::thread::spawn(move || {
            let mut got = 0u16;
            while got < 1000 {
                if b.wait_rx(Duration::from_secs(5)).unwrap()
                    && let Some(BusEvent::Frame(fr)) = b.try_recv().unwrap()
                {
                    assert_eq!(fr.id(), got % 0x800);
                    got += 1;
                }
            }
        });
        let mut sent = 0u16;
        while sent < 1000 {
            match a.send(&CanFrame::new(sent % 0x800, &[]).unwrap()) {
                Ok(()) => sent += 1,
                Err(BusError::TxFull) => std::thread::yield_now(),
                Err(e) => panic!("{e}"),
            }
        }
        t.join().unwrap();
    }
}
