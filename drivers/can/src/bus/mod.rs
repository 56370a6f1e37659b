//! Transports: how frames get on and off a bus, behind one trait.
//!
//! [`CanBus`] is deliberately small and transport-agnostic (SocketCAN, the in-process [`loopback`] for
//! tests, CAN over [`udp`] in cannelloni's format): non-blocking send, an explicit flush for transports
//! that batch frames, non-blocking receive, the file descriptor to wait on ([`CanBus::poll_fd`]: the RT
//! loop waits for all its buses in one `ppoll`), and a bounded wait for the next received event so a non-RT
//! caller (tools, the joint simulator) need not spin. Backends move bytes and report controller errors; they
//! do **not** time out replies, retry, check counters or CRCs, or decide what a bus-off means for the
//! joints. That policy belongs to the daemon.
//!
//! Every method but [`CanBus::wait_rx`] is callable from the RT thread: no allocation, no locks, no logging,
//! no blocking. Errors are `Copy`.

pub mod loopback;
pub mod socketcan;
pub mod tcp;
pub mod tcp_link;
pub mod udp;

#[cfg(any(test, feature = "conformance"))]
pub mod conformance;

use crate::frame::CanFrame;
use core::time::Duration;
use std::os::fd::BorrowedFd;

/// Something the bus delivered: a data frame, or a report from the CAN controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BusEvent {
    /// A classic data frame with an 11-bit id (other frame types are not delivered).
    Frame(CanFrame),
    /// An error report from the controller or driver (SocketCAN error frame, or injected).
    Error(BusErrorEvent),
}

/// A controller or bus condition reported by the transport (Linux `linux/can/error.h` classes, reduced
/// to what a controller needs to react to). One SocketCAN error frame may carry several classes; it is
/// reported as the most severe, in the order the variants are listed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum BusErrorEvent {
    /// The controller went bus-off (TEC > 255): it no longer sends or acknowledges until restarted.
    BusOff,
    /// The controller was restarted after bus-off (automatically or by `ip link ... restart`).
    Restarted,
    /// The controller entered error-passive (TEC or REC > 127).
    ErrorPassive,
    /// An error counter crossed the warning level (> 95).
    ErrorWarning,
    /// The controller is error-active again.
    ErrorActive,
    /// The controller or driver dropped received frames (RX overflow): frames were lost.
    RxOverflow,
    /// A transmitted frame got no acknowledgement (no other node on the bus, or all nodes off).
    NoAck,
    /// A protocol violation (bit, stuff, form, CRC error) was seen on the bus.
    Protocol,
    /// The transceiver reported a wiring fault (CAN_H / CAN_L short or open).
    Transceiver,
    /// A transmission timed out in the driver.
    TxTimeout,
    /// Arbitration was lost (informational; the controller retries by itself).
    LostArbitration,
    /// Any other error report.
    Other,
}

impl core::fmt::Display for BusErrorEvent {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            BusErrorEvent::BusOff => "bus-off",
            BusErrorEvent::Restarted => "controller restarted",
            BusErrorEvent::ErrorPassive => "error-passive",
            BusErrorEvent::ErrorWarning => "error warning level",
            BusErrorEvent::ErrorActive => "error-active",
            BusErrorEvent::RxOverflow => "receive overflow (frames lost)",
            BusErrorEvent::NoAck => "no acknowledgement",
            BusErrorEvent::Protocol => "protocol violation",
            BusErrorEvent::Transceiver => "transceiver fault",
            BusErrorEvent::TxTimeout => "transmit timeout",
            BusErrorEvent::LostArbitration => "lost arbitration",
            BusErrorEvent::Other => "other bus error",
        })
    }
}

/// Why a send, receive or wait failed. `Copy`: produced on the RT path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BusError {
    /// The transmit queue is full (SocketCAN `ENOBUFS`/`EAGAIN`, loopback ring full). Nothing was sent;
    /// the caller may drop the frame or try again next cycle.
    #[error("transmit queue full")]
    TxFull,
    /// The controller is bus-off and cannot send.
    #[error("controller is bus-off")]
    BusOff,
    /// The network interface is down (`ENETDOWN`).
    #[error("CAN interface is down")]
    InterfaceDown,
    /// The other end of the transport is gone (loopback peer dropped, socket peer closed).
    #[error("the other end of the bus is closed")]
    Closed,
    /// Any other OS error, by errno.
    #[error("CAN I/O error: errno {0}")]
    Os(i32),
}

/// A CAN transport. Implementations are non-blocking except [`CanBus::wait_rx`] (meant for non-RT callers).
pub trait CanBus: Send {
    /// Queue `frame` for transmission without blocking.
    ///
    /// # Errors
    /// [`BusError::TxFull`] when the queue is full; others as the transport reports them.
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError>;

    /// Transmit what [`CanBus::send`] queued, without blocking. Transports that put each frame on the
    /// wire in `send` (SocketCAN, loopback) do nothing: the default. A batching transport
    /// ([`udp::UdpBus`] with [`udp::Batching::UntilFlush`]) sends its datagram. A caller that sends a
    /// burst per cycle calls it once after the burst; the daemon after each cycle's sends. Wrappers
    /// that forward `CanBus` must forward this too, or batched frames wait until the transport sends
    /// them by itself (for [`udp::UdpBus`]: when the datagram is full or before `wait_rx` waits).
    ///
    /// # Errors
    /// [`BusError::TxFull`] when the transport cannot take the batch now (it stays queued); others as
    /// the transport reports them.
    fn flush(&mut self) -> Result<(), BusError> {
        Ok(())
    }

    /// The next received event, or `None` if nothing is pending. Never blocks. A bus does not receive
    /// its own transmissions.
    ///
    /// # Errors
    /// As the transport reports them; an error does not consume a pending frame.
    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError>;

    /// Block until an event is pending or `timeout` passed: `Ok(true)` if [`CanBus::try_recv`] will
    /// return an event, `Ok(false)` on timeout (which may also be an early return on a signal; callers
    /// loop on their own deadline). `Duration::ZERO` only checks.
    ///
    /// # Errors
    /// As the transport reports them.
    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError>;

    /// The descriptor that becomes readable (`POLLIN`) when [`CanBus::try_recv`] may have an event, for a
    /// caller that waits on several buses in one `poll(2)`/`ppoll(2)`; `None` for a transport without one
    /// (the in-process simulated bus, whose events are pending at once or not at
    /// all, so a caller drains them and does not wait for them). Events may also be pending while it is not
    /// readable (a datagram holds several frames): drain with `try_recv` before waiting. No default: a
    /// wrapper that forgot to forward it would make the RT loop stop waiting for its bus.
    fn poll_fd(&self) -> Option<BorrowedFd<'_>>;

    /// A human-readable name of the bus (interface name, or a label), for logs and statistics.
    fn name(&self) -> &str;
}

impl<B: CanBus + ?Sized> CanBus for Box<B> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        (**self).send(frame)
    }
    fn flush(&mut self) -> Result<(), BusError> {
        (**self).flush()
    }
    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        (**self).try_recv()
    }
    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        (**self).wait_rx(timeout)
    }
    fn poll_fd(&self) -> Option<BorrowedFd<'_>> {
        (**self).poll_fd()
    }
    fn name(&self) -> &str {
        (**self).name()
    }
}
