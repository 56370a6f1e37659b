//! [`UdpBus`]: CAN frames carried in UDP datagrams in cannelloni's format, as a [`CanBus`].
//!
//! For `rtd` on a topside computer that reaches the vehicle's bus through cannelloni (the SocketCAN over
//! Ethernet tunnel, `github.com/mguentner/cannelloni`) or a gateway that speaks its UDP format, and for
//! `rtd` and `joint-sim` as two processes on a kernel without SocketCAN. The byte layout and where it is
//! stricter than cannelloni are in [`wire`]; the sequence-number checks in [`sequence`].
//!
//! # Sending and flushing
//! A datagram holds several frames. With [`Batching::UntilFlush`], [`CanBus::send`] appends the frame to
//! the datagram being built and the datagram goes out when
//! - the caller calls [`CanBus::flush`] — meant after each burst of sends (the daemon's engine flushes
//!   after the SYNC and after the cycle's commands, so both leave in this cycle),
//! - the next frame would not fit [`UdpOptions::max_datagram`] (default 1472 bytes, cannelloni's
//!   `UDP_PAYLOAD_SIZE`), or
//! - [`CanBus::wait_rx`] is about to wait: waiting for an answer to a request that is still queued is
//!   never meant. `try_recv` never sends; a caller that waits on [`CanBus::poll_fd`] itself flushes first.
//!
//! With [`Batching::PerFrame`] (the default, so a caller that never flushes is still correct) every
//! `send` is one datagram and `flush` does nothing. Sequence numbers start at 0, +1 per datagram sent.
//!
//! A datagram the socket refuses with `EAGAIN`/`ENOBUFS` stays queued ([`BusError::TxFull`]; nothing is
//! lost, the next flush or send retries it). On any other send error the datagram is dropped and counted
//! ([`UdpStats::tx_dropped_datagrams`]): retrying would not help. An ICMP "port unreachable" from an
//! earlier datagram (the peer is not listening yet: `ECONNREFUSED` on the connected socket) is counted in
//! [`UdpStats::peer_unreachable`] and the send is retried once.
//!
//! # Receiving
//! The socket is connected to the remote address, so the kernel drops datagrams from anyone else (the
//! check cannelloni does by hand). Each datagram is validated whole ([`wire::validate`]): a malformed one
//! is counted ([`UdpStats::malformed`], with the last reason) and ignored. A well-formed one passes the
//! [`sequence::SequenceTracker`]: duplicates are dropped; late (reordered) datagrams are delivered, as
//! CAN frames carry their own rolling counters for the daemon to judge. Its records are then delivered
//! one per `try_recv`: classic 11-bit data frames as [`BusEvent::Frame`], SocketCAN error frames as
//! [`BusEvent::Error`] (classified like [`super::socketcan`] does); extended, remote and CAN FD frames are
//! counted ([`UdpStats::foreign_frames`]) and skipped. `wait_rx` returns `true` only when a deliverable
//! event is pending (a readable socket holding a malformed datagram is not one).
//!
//! # What this does not do
//! No ACK/NACK op codes (cannelloni defines them; its UDP data path neither sends nor accepts them), no
//! timer-driven flushing (cannelloni flushes its buffer on a timer: here the caller's cycle is the timer),
//! no sorting by id, no CAN FD delivery, no retransmission. No allocation
//! after [`UdpBus::open`]: both datagram buffers are allocated there, the socket is non-blocking, and
//! `wait_rx` uses `ppoll(2)`.

pub mod sequence;
pub mod wire;

use super::{BusError, BusEvent, CanBus};
use crate::frame::CanFrame;
use core::fmt;
use core::time::Duration;
use rtd_time::{Clock, MonotonicClock, Nanos};
use sequence::{Arrival, SequenceCounters, SequenceTracker};
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsFd;
use wire::{HEADER_LEN, Header, MalformedDatagram, Record};

/// Receive buffer size: any UDP payload fits, so no datagram is silently truncated.
const RX_BUFFER_LEN: usize = 65_536;

/// Most datagrams read in one `try_recv` (or one round of `wait_rx`) without finding a deliverable
/// event (bounds the call's work under a flood of malformed or foreign traffic).
const MAX_DATAGRAMS_PER_CALL: usize = 64;

/// Smallest allowed [`UdpOptions::max_datagram`]: the header and one full classic frame.
pub const MIN_MAX_DATAGRAM: usize = HEADER_LEN + wire::MAX_CLASSIC_RECORD_LEN;

/// When queued frames leave as a datagram (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Batching {
    /// Every `send` is one datagram; `flush` does nothing.
    #[default]
    PerFrame,
    /// `send` queues; the datagram leaves on `flush`, when full, or before `wait_rx` waits.
    UntilFlush,
}

impl Batching {
    /// The mode's name in configuration files: `"per-frame"` or `"until-flush"`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Batching::PerFrame => "per-frame",
            Batching::UntilFlush => "until-flush",
        }
    }

    /// The mode named `name` (as [`Batching::name`] spells it).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Batching> {
        [Batching::PerFrame, Batching::UntilFlush]
            .into_iter()
            .find(|b| b.name() == name)
    }
}

/// Tunables of a [`UdpBus`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct UdpOptions {
    /// When queued frames are sent. Default [`Batching::PerFrame`].
    pub batching: Batching,
    /// Largest datagram sent, bytes, [`MIN_MAX_DATAGRAM`]..=[`wire::MAX_UDP_PAYLOAD`]. Default
    /// [`wire::CANNELLONI_PAYLOAD`] (1472: fits a 1500-byte Ethernet MTU). Received datagrams may be of
    /// any size.
    pub max_datagram: usize,
}

impl Default for UdpOptions {
    fn default() -> Self {
        UdpOptions {
            batching: Batching::PerFrame,
            max_datagram: wire::CANNELLONI_PAYLOAD,
        }
    }
}

/// Where a [`UdpBus`] listens and whom it talks to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct UdpConfig {
    /// Local address to bind (e.g. `127.0.0.1:20000`; port 0 picks a free one).
    pub bind: SocketAddr,
    /// The peer (cannelloni, a gateway, `joint-sim`): datagrams go there, and only its are received.
    pub remote: SocketAddr,
    /// Tunables.
    pub options: UdpOptions,
}

impl UdpConfig {
    /// `bind` and `remote` with default [`UdpOptions`].
    #[must_use]
    pub fn new(bind: SocketAddr, remote: SocketAddr) -> UdpConfig {
        UdpConfig {
            bind,
            remote,
            options: UdpOptions::default(),
        }
    }
}

/// Why [`UdpBus::open`] or [`UdpBus::from_socket`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum OpenUdpError {
    /// [`UdpOptions::max_datagram`] is outside [`MIN_MAX_DATAGRAM`]..=65 507.
    #[error("max_datagram of {0} bytes is outside 18..=65507")]
    MaxDatagramOutOfRange(usize),
    /// The local and remote addresses are of different families (IPv4 and IPv6).
    #[error("bind address {bind} and remote address {remote} are of different IP families")]
    MixedFamilies {
        /// The local address.
        bind: SocketAddr,
        /// The remote address.
        remote: SocketAddr,
    },
    /// The remote address is the socket's own: the bus would receive its own frames.
    #[error("the UDP remote address {0} is the bus's own address")]
    RemoteIsLocal(SocketAddr),
    /// Binding the local address failed (`EADDRINUSE`: another process has the port).
    #[error("cannot bind UDP {addr}: errno {errno}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The OS error number.
        errno: i32,
    },
    /// Connecting the socket to the remote address failed.
    #[error("cannot set the UDP peer to {remote}: errno {errno}")]
    Connect {
        /// The remote address.
        remote: SocketAddr,
        /// The OS error number.
        errno: i32,
    },
    /// Reading the socket's address or switching it to non-blocking mode failed.
    #[error("cannot configure the UDP socket: errno {0}")]
    Configure(i32),
}

/// Counters of a [`UdpBus`] since open. All saturate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct UdpStats {
    /// Datagrams sent.
    pub datagrams_sent: u64,
    /// Frames sent (in those datagrams).
    pub frames_sent: u64,
    /// Datagrams dropped on a send error other than a full queue.
    pub tx_dropped_datagrams: u64,
    /// Frames in those datagrams.
    pub tx_dropped_frames: u64,
    /// Well-formed datagrams received (duplicates included).
    pub datagrams_received: u64,
    /// Records in received, non-duplicate datagrams (every kind).
    pub records_received: u64,
    /// Malformed datagrams received and ignored.
    pub malformed: u64,
    /// Why the last malformed datagram was rejected.
    pub last_malformed: Option<MalformedDatagram>,
    /// Extended, remote and CAN FD frames received and skipped.
    pub foreign_frames: u64,
    /// Sequence-number findings (loss is [`SequenceCounters::lost`]).
    pub sequence: SequenceCounters,
    /// `ECONNREFUSED` seen: the peer's port was not open for an earlier datagram.
    pub peer_unreachable: u64,
}

/// CAN over UDP in cannelloni's format. See the module docs.
pub struct UdpBus {
    sock: UdpSocket,
    local: SocketAddr,
    remote: SocketAddr,
    name: String,
    options: UdpOptions,
    /// The datagram being built: header space, then `tx_count` records up to `tx_len`.
    tx: Box<[u8]>,
    tx_len: usize,
    tx_count: u16,
    tx_seq: u8,
    /// The datagram being delivered: `rx_left` records from `rx_pos` up to `rx_len`.
    rx: Box<[u8]>,
    rx_len: usize,
    rx_pos: usize,
    rx_index: u16,
    rx_left: u16,
    rx_deliverable: u16,
    sequence: SequenceTracker,
    stats: UdpStats,
}

impl fmt::Debug for UdpBus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("UdpBus")
            .field("local", &self.local)
            .field("remote", &self.remote)
            .field("options", &self.options)
            .field("queued_frames", &self.tx_count)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

fn errno_of(e: &io::Error) -> i32 {
    e.raw_os_error().unwrap_or(libc::EIO)
}

impl UdpBus {
    /// Bind `config.bind`, connect to `config.remote`, switch to non-blocking mode and allocate the
    /// datagram buffers (startup only).
    ///
    /// # Errors
    /// As [`OpenUdpError`] says.
    pub fn open(config: &UdpConfig) -> Result<UdpBus, OpenUdpError> {
        check_options(&config.options)?;
        if config.bind.is_ipv4() != config.remote.is_ipv4() {
            return Err(OpenUdpError::MixedFamilies {
                bind: config.bind,
                remote: config.remote,
            });
        }
        let sock = UdpSocket::bind(config.bind).map_err(|e| OpenUdpError::Bind {
            addr: config.bind,
            errno: errno_of(&e),
        })?;
        UdpBus::from_socket(sock, config.remote, config.options)
    }

    /// Use an already bound socket (e.g. one bound to port 0 whose address the peer needs first):
    /// connect it to `remote`, switch it to non-blocking mode and allocate the buffers.
    ///
    /// # Errors
    /// As [`OpenUdpError`] says.
    pub fn from_socket(
        sock: UdpSocket,
        remote: SocketAddr,
        options: UdpOptions,
    ) -> Result<UdpBus, OpenUdpError> {
        check_options(&options)?;
        let local = sock
            .local_addr()
            .map_err(|e| OpenUdpError::Configure(errno_of(&e)))?;
        if local.is_ipv4() != remote.is_ipv4() {
            return Err(OpenUdpError::MixedFamilies { bind: local, remote });
        }
        if local == remote {
            return Err(OpenUdpError::RemoteIsLocal(remote));
        }
        sock.connect(remote).map_err(|e| OpenUdpError::Connect {
            remote,
            errno: errno_of(&e),
        })?;
        sock.set_nonblocking(true)
            .map_err(|e| OpenUdpError::Configure(errno_of(&e)))?;
        Ok(UdpBus {
            sock,
            local,
            remote,
            name: format!("udp {local}->{remote}"),
            options,
            tx: vec![0u8; options.max_datagram].into_boxed_slice(),
            tx_len: HEADER_LEN,
            tx_count: 0,
            tx_seq: 0,
            rx: vec![0u8; RX_BUFFER_LEN].into_boxed_slice(),
            rx_len: 0,
            rx_pos: 0,
            rx_index: 0,
            rx_left: 0,
            rx_deliverable: 0,
            sequence: SequenceTracker::new(),
            stats: UdpStats::default(),
        })
    }

    /// The bound local address (with the port the OS picked for port 0).
    #[must_use]
    pub const fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The peer's address.
    #[must_use]
    pub const fn remote_addr(&self) -> SocketAddr {
        self.remote
    }

    /// The counters since open (a copy).
    #[must_use]
    pub fn stats(&self) -> UdpStats {
        let mut s = self.stats;
        s.sequence = self.sequence.counters();
        s
    }

    /// Frames queued for the next datagram (always 0 with [`Batching::PerFrame`]).
    #[must_use]
    pub const fn queued_frames(&self) -> u16 {
        self.tx_count
    }

    /// Send the queued datagram, if any.
    fn send_queued(&mut self) -> Result<(), BusError> {
        if self.tx_count == 0 {
            return Ok(());
        }
        let header = Header {
            seq: self.tx_seq,
            count: self.tx_count,
        };
        write_header(&mut self.tx, header);
        let result = send_datagram(
            &self.sock,
            self.tx.get(..self.tx_len).unwrap_or(&[]),
            &mut self.stats,
        );
        match result {
            Ok(()) => {
                self.tx_seq = self.tx_seq.wrapping_add(1);
                self.stats.datagrams_sent = self.stats.datagrams_sent.saturating_add(1);
                self.stats.frames_sent = self.stats.frames_sent.saturating_add(u64::from(self.tx_count));
            }
            Err(BusError::TxFull) => return Err(BusError::TxFull),
            Err(e) => {
                self.stats.tx_dropped_datagrams = self.stats.tx_dropped_datagrams.saturating_add(1);
                self.stats.tx_dropped_frames = self
                    .stats
                    .tx_dropped_frames
                    .saturating_add(u64::from(self.tx_count));
                self.clear_queue();
                return Err(e);
            }
        }
        self.clear_queue();
        Ok(())
    }

    fn clear_queue(&mut self) {
        self.tx_len = HEADER_LEN;
        self.tx_count = 0;
    }

    /// The next deliverable record of the current datagram.
    fn next_pending(&mut self) -> Option<BusEvent> {
        while self.rx_left > 0 {
            let bytes = self.rx.get(self.rx_pos..self.rx_len).unwrap_or(&[]);
            let Ok((record, used)) = wire::read_record(bytes, self.rx_index) else {
                // Unreachable after validation; drop the rest rather than loop.
                self.rx_left = 0;
                self.rx_deliverable = 0;
                return None;
            };
            self.rx_pos += used;
            self.rx_index = self.rx_index.wrapping_add(1);
            self.rx_left -= 1;
            let event = match record {
                Record::Data(frame) => BusEvent::Frame(frame),
                Record::Error(e) => BusEvent::Error(e),
                Record::Foreign(_) => continue,
            };
            self.rx_deliverable = self.rx_deliverable.saturating_sub(1);
            return Some(event);
        }
        None
    }

    /// Read one datagram, if one is waiting, and make it the current one if it is well-formed and new.
    /// `Ok(false)` when nothing is waiting. Only called when nothing deliverable is pending.
    fn fetch(&mut self) -> Result<bool, BusError> {
        let n = match self.sock.recv(&mut self.rx) {
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(false),
            Err(e) if e.raw_os_error() == Some(libc::ECONNREFUSED) => {
                self.stats.peer_unreachable = self.stats.peer_unreachable.saturating_add(1);
                return Ok(true);
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => return Ok(true),
            Err(e) => return Err(map_io(&e)),
        };
        self.rx_left = 0;
        self.rx_deliverable = 0;
        let summary = match wire::validate(self.rx.get(..n).unwrap_or(&[])) {
            Ok(s) => s,
            Err(why) => {
                self.stats.malformed = self.stats.malformed.saturating_add(1);
                self.stats.last_malformed = Some(why);
                return Ok(true);
            }
        };
        self.stats.datagrams_received = self.stats.datagrams_received.saturating_add(1);
        if self.sequence.observe(summary.header.seq) == Arrival::Duplicate {
            return Ok(true);
        }
        let records = u64::from(summary.header.count);
        self.stats.records_received = self.stats.records_received.saturating_add(records);
        self.stats.foreign_frames = self
            .stats
            .foreign_frames
            .saturating_add(u64::from(summary.foreign));
        self.rx_len = n;
        self.rx_pos = HEADER_LEN;
        self.rx_index = 0;
        self.rx_left = summary.header.count;
        self.rx_deliverable = summary.deliverable;
        Ok(true)
    }

    /// Read waiting datagrams until one has something deliverable (bounded); whether one has.
    fn fetch_deliverable(&mut self) -> Result<bool, BusError> {
        for _ in 0..MAX_DATAGRAMS_PER_CALL {
            if self.rx_deliverable > 0 {
                return Ok(true);
            }
            if !self.fetch()? {
                return Ok(false);
            }
        }
        Ok(self.rx_deliverable > 0)
    }
}

fn check_options(o: &UdpOptions) -> Result<(), OpenUdpError> {
    if (MIN_MAX_DATAGRAM..=wire::MAX_UDP_PAYLOAD).contains(&o.max_datagram) {
        Ok(())
    } else {
        Err(OpenUdpError::MaxDatagramOutOfRange(o.max_datagram))
    }
}

fn write_header(tx: &mut [u8], header: Header) {
    // `tx` is at least MIN_MAX_DATAGRAM long (checked at open), so the header fits.
    let _ = wire::write_header(tx, header);
}

fn map_io(e: &io::Error) -> BusError {
    match e.raw_os_error() {
        Some(libc::ENOBUFS | libc::EAGAIN) => BusError::TxFull,
        Some(libc::ENETDOWN | libc::ENETUNREACH | libc::EHOSTUNREACH) => BusError::InterfaceDown,
        Some(libc::ECONNREFUSED) => BusError::Closed,
        Some(errno) => BusError::Os(errno),
        None if e.kind() == io::ErrorKind::WouldBlock => BusError::TxFull,
        None => BusError::Os(libc::EIO),
    }
}

/// Send one datagram; an `ECONNREFUSED` left by an earlier datagram is counted and the send retried once.
fn send_datagram(sock: &UdpSocket, datagram: &[u8], stats: &mut UdpStats) -> Result<(), BusError> {
    for _ in 0..2 {
        match sock.send(datagram) {
            Ok(n) if n == datagram.len() => return Ok(()),
            Ok(_) => return Err(BusError::Os(libc::EMSGSIZE)),
            Err(e) if e.raw_os_error() == Some(libc::ECONNREFUSED) => {
                stats.peer_unreachable = stats.peer_unreachable.saturating_add(1);
            }
            Err(e) => return Err(map_io(&e)),
        }
    }
    Err(BusError::Closed)
}

impl CanBus for UdpBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let n = wire::record_len(frame);
        if self.tx_len + n > self.tx.len() || self.tx_count == u16::MAX {
            // Full: the queued datagram goes first; if it cannot, this frame is not accepted.
            self.send_queued()?;
        }
        let slot = self.tx.get_mut(self.tx_len..).unwrap_or(&mut []);
        let written = wire::write_record(slot, frame).ok_or(BusError::Os(libc::EMSGSIZE))?;
        self.tx_len += written;
        self.tx_count += 1;
        if self.options.batching == Batching::PerFrame
            && let Err(e) = self.send_queued()
        {
            if e == BusError::TxFull {
                // Not accepted: take it back out so nothing is sent twice or late.
                self.clear_queue();
            }
            return Err(e);
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), BusError> {
        self.send_queued()
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        if let Some(ev) = self.next_pending() {
            return Ok(Some(ev));
        }
        self.fetch_deliverable()?;
        Ok(self.next_pending())
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        use nix::poll::{PollFd, PollFlags, ppoll};
        // A request still queued must leave before its answer is awaited. A failure here leaves the frames
        // queued (TxFull) or counted as dropped; the caller's own flush reports it.
        let _ = self.send_queued();
        let clock = MonotonicClock;
        let deadline = clock.now().saturating_add_duration(timeout);
        loop {
            if self.fetch_deliverable()? {
                return Ok(true);
            }
            let left = deadline.saturating_sub(clock.now());
            if left == Nanos::ZERO {
                return Ok(false);
            }
            let mut fds = [PollFd::new(self.sock.as_fd(), PollFlags::POLLIN)];
            let ts = nix::sys::time::TimeSpec::from_duration(left.as_duration());
            match ppoll(&mut fds, Some(ts), None) {
                Ok(0) | Err(nix::errno::Errno::EINTR) => return Ok(false),
                Ok(_) => {
                    let revents = fds[0].revents().unwrap_or(PollFlags::empty());
                    if revents.intersects(PollFlags::POLLNVAL) {
                        return Err(BusError::Os(libc::EBADF));
                    }
                    // POLLIN or POLLERR (a pending ICMP error): the next fetch reads and accounts it.
                }
                Err(errno) => return Err(BusError::Os(errno as i32)),
            }
        }
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        Some(self.sock.as_fd())
    }

    fn name(&self) -> &str {
        &self.name
    }
}

#[cfg(test)]
#[path = "udp/tests.rs"]
mod tests;
