//! A conformance suite every [`CanBus`] backend must pass, generic over the backend.
//!
//! Each check takes two connected ends of a fresh bus (nothing else on it) and panics with a message
//! on a violation: this is test support, compiled only for tests or with the `conformance` feature
//! (so that it can also run against `vcan0` in a VM with a CAN-enabled kernel). [`run_all`] runs
//! every check on fresh pairs. No check asserts a timing bound (the machines are noisy).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use super::{BusError, BusEvent, CanBus};
use crate::frame::CanFrame;
use core::time::Duration;

/// Generous upper bound for a frame to cross a bus that is idle otherwise.
pub const ARRIVAL_TIMEOUT: Duration = Duration::from_secs(2);

/// How a backend behaves when the receiver does not keep up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backpressure {
    /// The sender sees [`BusError::TxFull`] before anything is lost (loopback rings, a socket pair).
    Lossless,
    /// Frames may be dropped at the receiver without the sender noticing (vcan, a real bus: a CAN
    /// controller does not know whether a socket on another node reads). Only bursts that fit any
    /// receive queue are checked.
    ReceiverMayDrop,
}

/// Frames in the burst checked for [`Backpressure::ReceiverMayDrop`] backends (fits the default
/// socket receive buffer with room to spare).
pub const BURST: u32 = 32;

/// Run every check, each on a fresh pair from `make_pair`.
pub fn run_all<A: CanBus, B: CanBus>(backpressure: Backpressure, mut make_pair: impl FnMut() -> (A, B)) {
    let (mut a, mut b) = make_pair();
    idle_bus_has_nothing_to_receive(&mut a, &mut b);
    let (mut a, mut b) = make_pair();
    frames_cross_in_order_with_exact_content(&mut a, &mut b);
    let (mut a, mut b) = make_pair();
    frames_cross_in_order_with_exact_content(&mut b, &mut a);
    let (mut a, mut b) = make_pair();
    an_end_does_not_receive_its_own_frames(&mut a, &mut b);
    let (mut a, mut b) = make_pair();
    wait_rx_reports_a_pending_frame(&mut a, &mut b);
    let (mut a, mut b) = make_pair();
    poll_fd_becomes_readable_for_a_frame(&mut a, &mut b);
    let (mut a, mut b) = make_pair();
    match backpressure {
        Backpressure::Lossless => tx_full_loses_nothing_that_was_accepted(&mut a, &mut b),
        Backpressure::ReceiverMayDrop => a_burst_arrives_complete_and_in_order(&mut a, &mut b),
    }
    let (a, b) = make_pair();
    names_are_not_empty(&a, &b);
}

/// Receive the next data frame on `rx`, waiting up to [`ARRIVAL_TIMEOUT`]; error events are skipped.
pub fn recv_frame<B: CanBus>(rx: &mut B) -> CanFrame {
    for _ in 0..1000 {
        assert!(
            rx.wait_rx(ARRIVAL_TIMEOUT).unwrap(),
            "{}: no frame within {ARRIVAL_TIMEOUT:?}",
            rx.name()
        );
        match rx.try_recv().unwrap() {
            Some(BusEvent::Frame(f)) => return f,
            Some(BusEvent::Error(_)) => {}
            None => panic!("{}: wait_rx said readable but try_recv returned None", rx.name()),
        }
    }
    panic!("{}: only error events", rx.name());
}

/// On a fresh bus `try_recv` returns `None` and `wait_rx` times out with `false`.
pub fn idle_bus_has_nothing_to_receive<A: CanBus, B: CanBus>(a: &mut A, b: &mut B) {
    assert_eq!(a.try_recv().unwrap(), None, "{}", a.name());
    assert_eq!(b.try_recv().unwrap(), None, "{}", b.name());
    assert!(!a.wait_rx(Duration::ZERO).unwrap(), "{}", a.name());
    assert!(!b.wait_rx(Duration::from_millis(2)).unwrap(), "{}", b.name());
}

/// Frames of every length and the extreme ids arrive in order, byte for byte.
pub fn frames_cross_in_order_with_exact_content<A: CanBus, B: CanBus>(tx: &mut A, rx: &mut B) {
    let mut sent = [CanFrame::default(); 11];
    for (i, slot) in sent.iter_mut().enumerate() {
        let id = match i {
            0 => 0x000,
            1 => 0x7FF,
            _ => 0x100 + i as u16,
        };
        let len = i % 9;
        let data: [u8; 8] = core::array::from_fn(|k| (i * 16 + k) as u8 ^ 0xA5);
        *slot = CanFrame::from_array(id, data, len).unwrap();
        tx.send(slot).unwrap();
    }
    for expected in sent {
        assert_eq!(recv_frame(rx), expected, "{} -> {}", tx.name(), rx.name());
    }
    assert_eq!(rx.try_recv().unwrap(), None, "{}: extra frame", rx.name());
}

/// A sender never receives what it sent (receive-own-messages off).
pub fn an_end_does_not_receive_its_own_frames<A: CanBus, B: CanBus>(a: &mut A, b: &mut B) {
    let f = CanFrame::new(0x123, &[1, 2, 3]).unwrap();
    a.send(&f).unwrap();
    assert_eq!(recv_frame(b), f);
    assert_eq!(a.try_recv().unwrap(), None, "{} received its own frame", a.name());
}

/// `wait_rx` returns `true` once a frame is pending, and the frame is then there.
pub fn wait_rx_reports_a_pending_frame<A: CanBus, B: CanBus>(a: &mut A, b: &mut B) {
    let f = CanFrame::new(0x080, &[0x2A, 0x64]).unwrap();
    a.send(&f).unwrap();
    assert!(b.wait_rx(ARRIVAL_TIMEOUT).unwrap(), "{}", b.name());
    assert!(
        b.wait_rx(Duration::ZERO).unwrap(),
        "{}: a second wait must still see the frame",
        b.name()
    );
    assert_eq!(b.try_recv().unwrap(), Some(BusEvent::Frame(f)));
}

/// The end's descriptor (every backend of this suite has one: the RT loop waits on it in one `ppoll`) becomes
/// readable when a frame was sent to it, and the frame is then there.
pub fn poll_fd_becomes_readable_for_a_frame<A: CanBus, B: CanBus>(a: &mut A, b: &mut B) {
    use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
    let f = CanFrame::new(0x101, &[7, 7]).unwrap();
    a.send(&f).unwrap();
    a.flush().unwrap();
    let fd = b
        .poll_fd()
        .unwrap_or_else(|| panic!("{}: no descriptor to wait on", b.name()));
    let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
    let ms = u16::try_from(ARRIVAL_TIMEOUT.as_millis()).unwrap();
    assert_eq!(
        poll(&mut fds, PollTimeout::from(ms)).unwrap(),
        1,
        "{}: not readable",
        b.name()
    );
    assert_eq!(recv_frame(b), f);
}

/// Sending into a receiver that does not read eventually fails with `TxFull` (never blocks), and
/// every frame accepted before that arrives, in order. A backend whose queue never fills within
/// 100 000 frames (e.g. vcan with a fast reader) passes the ordering part only.
pub fn tx_full_loses_nothing_that_was_accepted<A: CanBus, B: CanBus>(tx: &mut A, rx: &mut B) {
    let mut accepted = 0u32;
    while accepted < 100_000 {
        let f = CanFrame::new((accepted % 0x800) as u16, &accepted.to_le_bytes()).unwrap();
        match tx.send(&f) {
            Ok(()) => accepted += 1,
            Err(BusError::TxFull) => break,
            Err(e) => panic!("{}: send failed with {e} instead of TxFull", tx.name()),
        }
    }
    assert!(accepted > 0, "{}: not a single frame fitted", tx.name());
    for i in 0..accepted {
        let f = recv_frame(rx);
        assert_eq!(
            f.data(),
            &i.to_le_bytes(),
            "{}: frame {i} of {accepted}",
            rx.name()
        );
    }
    assert_eq!(rx.try_recv().unwrap(), None);
    // After draining, the queue accepts frames again.
    let f = CanFrame::new(0x55, &[]).unwrap();
    tx.send(&f).unwrap();
    assert_eq!(recv_frame(rx), f);
}

/// A burst of [`BURST`] frames sent back to back arrives complete and in order.
pub fn a_burst_arrives_complete_and_in_order<A: CanBus, B: CanBus>(tx: &mut A, rx: &mut B) {
    for i in 0..BURST {
        let f = CanFrame::new(0x200 + i as u16, &i.to_le_bytes()).unwrap();
        loop {
            match tx.send(&f) {
                Ok(()) => break,
                Err(BusError::TxFull) => std::thread::sleep(Duration::from_micros(100)),
                Err(e) => panic!("{}: send failed with {e}", tx.name()),
            }
        }
    }
    for i in 0..BURST {
        assert_eq!(
            recv_frame(rx).data(),
            &i.to_le_bytes(),
            "{}: frame {i} of the burst",
            rx.name()
        );
    }
}

/// Both ends have a non-empty name.
pub fn names_are_not_empty<A: CanBus, B: CanBus>(a: &A, b: &B) {
    assert!(!a.name().is_empty() && !b.name().is_empty());
}
