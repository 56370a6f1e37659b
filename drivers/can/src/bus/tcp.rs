//! CAN over TCP in cannelloni's TCP mode: after connecting, each end sends the 12-byte banner
//! `CANNELLONIv1`; then both stream frames back to back, each `[u32 big-endian CAN id with the Linux
//! flags (bit 31 extended, 30 RTR, 29 error)][u8 length][data]`. This is what the `can-cannelloni`
//! python-can interface speaks (a TCP client), so python-can and python-canopen reach rtd without
//! SocketCAN; rtd's UDP datagram format ([`super::udp`]) is a different one.
//!
//! [`TcpBus::accept`] serves one client on a listener (rtd as cannelloni's server), [`TcpBus::connect`]
//! is the client side. After the handshake the socket is non-blocking; `send`/`try_recv`/`flush` move
//! bytes through fixed buffers and never allocate. Extended, remote and error frames are not rtd's
//! frames: they are counted ([`TcpBus::foreign`]) and dropped. A length byte above 8 means the stream
//! is out of step: the byte is skipped (as the python side does) and counted.
//!
//! A peer that goes away is [`BusError::Closed`] for every call until the connection is back: the bus then
//! accepts the next client (listening) or connects again (connecting), without blocking, with a backoff
//! between attempts from 10 ms doubling to 1 s ([`super::tcp_link`]); the frames of the outage are lost and
//! the buffers start empty. What it does not do: TLS, or cannelloni's UDP/SCTP framing.

use super::tcp_link::{Endpoint, Link};
use super::{BusError, BusEvent, CanBus};
use crate::frame::CanFrame;
use core::time::Duration;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::os::fd::{AsFd, BorrowedFd};
use std::time::Instant;

/// The banner both ends send first (defined with the link that exchanges it again after a loss).
pub use super::tcp_link::HANDSHAKE;
/// Bytes of one record's header (id + length).
const HEADER: usize = 5;
/// Receive buffer, bytes (hundreds of frames).
const RX_BUF: usize = 4096;
/// Transmit buffer, bytes.
const TX_BUF: usize = 4096;
const FLAGS: u32 = 0xE000_0000;

/// A CAN bus over one cannelloni TCP connection.
#[derive(Debug)]
pub struct TcpBus {
    /// The connection; `None` while it is being made again (`link`).
    stream: Option<TcpStream>,
    /// Where a new connection comes from, while up.
    endpoint: Option<Endpoint>,
    /// The connection being made again, while down.
    link: Option<Link>,
    reconnects: u64,
    name: String,
    rx: Box<[u8; RX_BUF]>,
    rx_len: usize,
    tx: Box<[u8; TX_BUF]>,
    tx_len: usize,
    foreign: u64,
}

/// One record at the front of a buffer.
#[derive(Debug, PartialEq, Eq)]
enum Record {
    /// Not all of it is in yet.
    Incomplete,
    /// A standard data frame, and the bytes it took.
    Frame(CanFrame, usize),
    /// Bytes to drop (a frame that is not rtd's, or one byte of a stream out of step).
    Skip(usize),
}

fn parse(buf: &[u8]) -> Record {
    let Some(&[a, b, c, d, len]) = buf.get(..HEADER).and_then(|h| <&[u8; 5]>::try_from(h).ok()) else {
        return Record::Incomplete;
    };
    let id = u32::from_be_bytes([a, b, c, d]);
    let len = usize::from(len & 0x7F);
    if len > 8 {
        return Record::Skip(1);
    }
    let Some(data) = buf.get(HEADER..HEADER + len) else {
        return Record::Incomplete;
    };
    if id & FLAGS != 0 || id > 0x7FF {
        return Record::Skip(HEADER + len);
    }
    // id <= 0x7FF and len <= 8: both constructors' conditions hold.
    #[allow(clippy::cast_possible_truncation)]
    match CanFrame::new(id as u16, data) {
        Ok(f) => Record::Frame(f, HEADER + len),
        Err(_) => Record::Skip(HEADER + len),
    }
}

fn os_error(e: &io::Error) -> BusError {
    match e.kind() {
        io::ErrorKind::WouldBlock => BusError::TxFull,
        io::ErrorKind::BrokenPipe | io::ErrorKind::ConnectionReset | io::ErrorKind::UnexpectedEof => {
            BusError::Closed
        }
        _ => BusError::Os(e.raw_os_error().unwrap_or(libc::EIO)),
    }
}

impl TcpBus {
    /// Waits up to `timeout` for one client on `listener`, then shakes hands with it.
    ///
    /// # Errors
    /// `TimedOut` when no client came or its banner did not arrive in time, `InvalidData` for a wrong
    /// banner, others as the socket reports them.
    pub fn accept(listener: &TcpListener, timeout: Duration) -> io::Result<TcpBus> {
        listener.set_nonblocking(true)?;
        // The bus keeps the listener (a duplicate of its descriptor) for the next client after a loss.
        let own = listener.try_clone()?;
        let start = Instant::now();
        let stream = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if start.elapsed() >= timeout {
                        return Err(io::Error::new(
                            io::ErrorKind::TimedOut,
                            "no cannelloni client connected",
                        ));
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(e),
            }
        };
        Self::handshake(stream, timeout, Endpoint::Listen(own))
    }

    /// Connects to a cannelloni TCP server at `addr` and shakes hands.
    ///
    /// # Errors
    /// As [`TcpBus::accept`].
    pub fn connect(addr: SocketAddr, timeout: Duration) -> io::Result<TcpBus> {
        Self::handshake(
            TcpStream::connect_timeout(&addr, timeout)?,
            timeout,
            Endpoint::Connect(addr),
        )
    }

    fn handshake(mut stream: TcpStream, timeout: Duration, endpoint: Endpoint) -> io::Result<TcpBus> {
        stream.set_nonblocking(false)?;
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        stream.write_all(HANDSHAKE)?;
        let mut banner = [0u8; 12];
        stream.read_exact(&mut banner).map_err(|e| match e.kind() {
            io::ErrorKind::WouldBlock => io::Error::new(io::ErrorKind::TimedOut, "no cannelloni banner"),
            _ => e,
        })?;
        if &banner != HANDSHAKE {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "the peer's banner is not CANNELLONIv1",
            ));
        }
        stream.set_read_timeout(None)?;
        stream.set_nonblocking(true)?;
        let name = stream
            .peer_addr()
            .map_or_else(|_| "tcp".to_owned(), |a| format!("cannelloni-tcp:{a}"));
        Ok(TcpBus {
            stream: Some(stream),
            endpoint: Some(endpoint),
            link: None,
            reconnects: 0,
            name,
            rx: Box::new([0; RX_BUF]),
            rx_len: 0,
            tx: Box::new([0; TX_BUF]),
            tx_len: 0,
            foreign: 0,
        })
    }

    /// Records dropped: extended, remote or error frames, and bytes skipped to get back in step.
    #[must_use]
    pub const fn foreign(&self) -> u64 {
        self.foreign
    }

    /// Connections made again after a loss so far.
    #[must_use]
    pub const fn reconnects(&self) -> u64 {
        self.reconnects
    }

    /// Whether the connection is up now (a lost one is tried again here, never blocking).
    pub fn is_up(&mut self) -> bool {
        if self.stream.is_some() {
            return true;
        }
        let Some(link) = self.link.as_mut() else {
            return false;
        };
        let Some(stream) = link.poll(Instant::now()) else {
            return false;
        };
        self.stream = Some(stream);
        self.endpoint = self.link.take().map(Link::into_endpoint);
        self.reconnects += 1;
        true
    }

    /// `r`, and a [`BusError::Closed`] in it drops the connection: the next calls make it again.
    fn watch<T>(&mut self, r: Result<T, BusError>) -> Result<T, BusError> {
        if matches!(r, Err(BusError::Closed)) && self.stream.take().is_some() {
            self.rx_len = 0;
            self.tx_len = 0;
            self.link = self.endpoint.take().map(|e| Link::lost(e, Instant::now()));
        }
        r
    }

    fn write_pending(&mut self) -> Result<(), BusError> {
        let r = self.write_some();
        self.watch(r)
    }

    fn write_some(&mut self) -> Result<(), BusError> {
        let Some(stream) = self.stream.as_mut() else {
            return Err(BusError::Closed);
        };
        while self.tx_len > 0 {
            let pending = self.tx.get(..self.tx_len).unwrap_or(&[]);
            match stream.write(pending) {
                Ok(0) => return Err(BusError::Closed),
                Ok(n) => {
                    self.tx.copy_within(n..self.tx_len, 0);
                    self.tx_len -= n;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) => return Err(os_error(&e)),
            }
        }
        Ok(())
    }

    /// The next frame already in the receive buffer.
    fn take_buffered(&mut self) -> Option<CanFrame> {
        loop {
            let buf = self.rx.get(..self.rx_len).unwrap_or(&[]);
            let (frame, used) = match parse(buf) {
                Record::Incomplete => return None,
                Record::Frame(f, n) => (Some(f), n),
                Record::Skip(n) => {
                    self.foreign += 1;
                    (None, n)
                }
            };
            self.rx.copy_within(used..self.rx_len, 0);
            self.rx_len -= used;
            if frame.is_some() {
                return frame;
            }
        }
    }

    /// Reads what the socket has into the buffer; `Ok(false)` if nothing was there.
    fn fill(&mut self) -> Result<bool, BusError> {
        let r = self.read_some();
        self.watch(r)
    }

    fn read_some(&mut self) -> Result<bool, BusError> {
        let Some(stream) = self.stream.as_mut() else {
            return Err(BusError::Closed);
        };
        let Some(free) = self.rx.get_mut(self.rx_len..) else {
            return Ok(false);
        };
        if free.is_empty() {
            return Ok(false);
        }
        match stream.read(free) {
            Ok(0) => Err(BusError::Closed),
            Ok(n) => {
                self.rx_len += n;
                Ok(true)
            }
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted) => Ok(false),
            Err(e) => Err(os_error(&e)),
        }
    }

    fn has_buffered_frame(&self) -> bool {
        let mut buf = self.rx.get(..self.rx_len).unwrap_or(&[]);
        loop {
            match parse(buf) {
                Record::Incomplete => return false,
                Record::Frame(..) => return true,
                Record::Skip(n) => buf = buf.get(n..).unwrap_or(&[]),
            }
        }
    }
}

impl CanBus for TcpBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        if !self.is_up() {
            return Err(BusError::Closed);
        }
        let len = frame.len();
        if self.tx_len + HEADER + len > TX_BUF {
            self.write_pending()?;
            if self.tx_len + HEADER + len > TX_BUF {
                return Err(BusError::TxFull);
            }
        }
        let [a, b, c, d] = u32::from(frame.id()).to_be_bytes();
        // len <= 8.
        #[allow(clippy::cast_possible_truncation)]
        let header = [a, b, c, d, len as u8];
        let start = self.tx_len;
        for (dst, src) in self
            .tx
            .iter_mut()
            .skip(start)
            .zip(header.iter().chain(frame.data()))
        {
            *dst = *src;
        }
        self.tx_len += HEADER + len;
        self.write_pending()
    }

    fn flush(&mut self) -> Result<(), BusError> {
        if !self.is_up() {
            return Err(BusError::Closed);
        }
        self.write_pending()
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        if !self.is_up() {
            return Err(BusError::Closed);
        }
        if let Some(f) = self.take_buffered() {
            return Ok(Some(BusEvent::Frame(f)));
        }
        while self.fill()? {
            if let Some(f) = self.take_buffered() {
                return Ok(Some(BusEvent::Frame(f)));
            }
        }
        Ok(None)
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
        if !self.is_up() {
            return Err(BusError::Closed);
        }
        self.write_pending()?;
        let start = Instant::now();
        loop {
            if self.has_buffered_frame() {
                return Ok(true);
            }
            while self.fill()? {
                if self.has_buffered_frame() {
                    return Ok(true);
                }
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Ok(false);
            }
            let ms = u16::try_from(left.as_millis().max(1)).unwrap_or(u16::MAX);
            let Some(stream) = self.stream.as_ref() else {
                return Err(BusError::Closed);
            };
            let mut fds = [PollFd::new(stream.as_fd(), PollFlags::POLLIN)];
            match poll(&mut fds, PollTimeout::from(ms)) {
                Ok(0) | Err(nix::errno::Errno::EINTR) => return Ok(false),
                Ok(_) => {}
                Err(e) => return Err(BusError::Os(e as i32)),
            }
        }
    }

    /// The connection's descriptor; while it is being made again, the link's (the listener, or the socket
    /// connecting), so the caller's poll wakes when it can progress.
    fn poll_fd(&self) -> Option<BorrowedFd<'_>> {
        match (&self.stream, &self.link) {
            (Some(s), _) => Some(s.as_fd()),
            (None, Some(link)) => link.poll_fd(),
            (None, None) => None,
        }
    }

    fn name(&self) -> &str {
        &self.name
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::conformance::{self, Backpressure};

    fn pair() -> (TcpBus, TcpBus) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let client = std::thread::spawn(move || TcpBus::connect(addr, Duration::from_secs(5)).unwrap());
        let server = TcpBus::accept(&listener, Duration::from_secs(5)).unwrap();
        (server, client.join().unwrap())
    }

    #[test]
    fn records_parse_and_skip_what_is_not_rtds() {
        let f = CanFrame::new(0x185, &[1, 2, 3]).unwrap();
        assert_eq!(parse(&[0, 0, 1, 0x85, 3, 1, 2, 3, 9]), Record::Frame(f, 8));
        assert_eq!(parse(&[0, 0, 1, 0x85, 3, 1, 2]), Record::Incomplete);
        assert_eq!(parse(&[0x80, 0, 1, 0x85, 0]), Record::Skip(5), "extended");
        assert_eq!(parse(&[0x40, 0, 1, 0x85, 0]), Record::Skip(5), "remote");
        assert_eq!(parse(&[0, 0, 1, 0x85, 9]), Record::Skip(1), "out of step");
        assert_eq!(parse(&[0, 0, 0x08, 0, 0]), Record::Skip(5), "id past 11 bits");
    }

    #[test]
    fn the_tcp_bus_passes_the_conformance_suite() {
        conformance::run_all(Backpressure::Lossless, pair);
    }

    #[test]
    fn a_wrong_banner_is_refused() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let client = std::thread::spawn(move || {
            let mut s = TcpStream::connect(addr).unwrap();
            s.write_all(b"NOTCANNELLON").unwrap();
            let mut b = [0u8; 12];
            let _ = s.read_exact(&mut b);
        });
        let e = TcpBus::accept(&listener, Duration::from_secs(5)).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        client.join().unwrap();
    }

    /// Calls `f` until it returns `Some`, at most 5 s.
    fn within<T>(mut f: impl FnMut() -> Option<T>) -> T {
        let start = Instant::now();
        loop {
            if let Some(x) = f() {
                return x;
            }
            assert!(start.elapsed() < Duration::from_secs(5), "timed out");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The frame `bus` receives next (5 s at most).
    fn next_frame(bus: &mut TcpBus) -> CanFrame {
        within(|| match bus.try_recv() {
            Ok(Some(BusEvent::Frame(f))) => Some(f),
            _ => None,
        })
    }

    #[test]
    fn a_peer_that_goes_away_and_comes_back_is_served_again_both_ways() {
        let f = CanFrame::new(0x185, &[1, 2, 3]).unwrap();
        // rtd listens: its client goes away; the bus is closed until the next client, then frames flow.
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let (mut server, client) = {
            let c = std::thread::spawn(move || TcpBus::connect(addr, Duration::from_secs(5)).unwrap());
            (
                TcpBus::accept(&listener, Duration::from_secs(5)).unwrap(),
                c.join().unwrap(),
            )
        };
        drop(client);
        within(|| server.try_recv().err());
        assert_eq!(
            server.try_recv(),
            Err(BusError::Closed),
            "closed until a client is back"
        );
        assert_eq!(server.send(&f), Err(BusError::Closed));
        assert!(
            server.poll_fd().is_some(),
            "the listener, to wake on the next client"
        );
        let connecting = std::thread::spawn(move || TcpBus::connect(addr, Duration::from_secs(5)).unwrap());
        within(|| server.is_up().then_some(()));
        let mut client = connecting.join().unwrap();
        assert_eq!(server.reconnects(), 1);
        server.send(&f).unwrap();
        assert_eq!(next_frame(&mut client), f);
        client.send(&f).unwrap();
        assert_eq!(next_frame(&mut server), f);

        // rtd connects: the server goes away and comes back on the same port; the bus connects again.
        drop(listener);
        drop(server);
        within(|| client.try_recv().err());
        let listener = TcpListener::bind(addr).unwrap();
        let accept = std::thread::spawn(move || TcpBus::accept(&listener, Duration::from_secs(5)).unwrap());
        within(|| client.is_up().then_some(()));
        let mut server = accept.join().unwrap();
        assert_eq!(client.reconnects(), 1);
        client.send(&f).unwrap();
        assert_eq!(next_frame(&mut server), f);
    }
}
