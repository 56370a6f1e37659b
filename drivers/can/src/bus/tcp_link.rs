//! Getting a [`super::tcp::TcpBus`] its connection back after the peer went away, without blocking and without
//! allocating, so the RT thread may drive it from its cycle: [`Link`] is the state machine (down → connecting →
//! handshake → up) with an exponential backoff between attempts.
//!
//! A listening bus accepts the next client on its listener (non-blocking); a connecting bus opens a non-blocking
//! socket and connects (nix's safe wrappers: `EINPROGRESS`, then `SO_ERROR` once the socket is writable). Either
//! way the banner (`CANNELLONIv1`) is exchanged a piece at a time. What it does not do: decide what the frames
//! lost meanwhile mean (the joints' feedback and heartbeat checks latch their faults), or log (the caller's).

use core::time::Duration;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::os::fd::{AsFd, AsRawFd, BorrowedFd};
use std::time::Instant;

/// The banner both ends send first (cannelloni's TCP mode).
pub const HANDSHAKE: &[u8; 12] = b"CANNELLONIv1";

/// The first wait after a loss, and after each failed attempt the wait doubles up to [`BACKOFF_MAX`].
pub const BACKOFF_MIN: Duration = Duration::from_millis(10);
/// The longest wait between attempts.
pub const BACKOFF_MAX: Duration = Duration::from_secs(1);

/// Where a new connection comes from.
#[derive(Debug)]
pub enum Endpoint {
    /// rtd is cannelloni's server: the next client on this listener.
    Listen(TcpListener),
    /// rtd is the client of the server at this address.
    Connect(SocketAddr),
}

#[derive(Debug)]
enum Phase {
    /// No connection; the next attempt at this time.
    Down { next_try: Instant },
    /// A non-blocking connect under way.
    Connecting(TcpStream),
    /// Connected; `sent` of our banner's bytes out, `got` of the peer's in.
    Handshake {
        stream: TcpStream,
        sent: usize,
        got: usize,
        banner: [u8; 12],
    },
}

/// A lost connection being made again.
#[derive(Debug)]
pub struct Link {
    endpoint: Endpoint,
    phase: Phase,
    backoff: Duration,
}

impl Link {
    /// A link that lost its connection just now: the first attempt after [`BACKOFF_MIN`].
    #[must_use]
    pub fn lost(endpoint: Endpoint, now: Instant) -> Self {
        Self {
            endpoint,
            phase: Phase::Down {
                next_try: now + BACKOFF_MIN,
            },
            backoff: BACKOFF_MIN,
        }
    }

    /// The descriptor to wait on while the link is down: the listener (a client arriving wakes the caller) or the
    /// socket being connected or shaken hands with; `None` while a connecting bus waits out its backoff.
    #[must_use]
    pub fn poll_fd(&self) -> Option<BorrowedFd<'_>> {
        match (&self.phase, &self.endpoint) {
            (Phase::Connecting(s) | Phase::Handshake { stream: s, .. }, _) => Some(s.as_fd()),
            (Phase::Down { .. }, Endpoint::Listen(l)) => Some(l.as_fd()),
            (Phase::Down { .. }, Endpoint::Connect(_)) => None,
        }
    }

    /// One step at `now`, never blocking: `Some(stream)` once the banners are exchanged (the stream is
    /// non-blocking, no delay); a failed attempt waits out the backoff, which doubles.
    pub fn poll(&mut self, now: Instant) -> Option<TcpStream> {
        let phase = core::mem::replace(&mut self.phase, Phase::Down { next_try: now });
        let (next, up) = match self.step(phase, now) {
            Ok(Step::Up(stream)) => {
                self.backoff = BACKOFF_MIN;
                (Phase::Down { next_try: now }, Some(stream))
            }
            Ok(Step::Stay(p)) => (p, None),
            Err(_) => {
                let wait = self.backoff;
                self.backoff = (self.backoff * 2).min(BACKOFF_MAX);
                (Phase::Down { next_try: now + wait }, None)
            }
        };
        self.phase = next;
        up
    }

    /// The endpoint, once the link is up again (the bus keeps it for the next loss).
    #[must_use]
    pub fn into_endpoint(self) -> Endpoint {
        self.endpoint
    }

    fn step(&self, phase: Phase, now: Instant) -> io::Result<Step> {
        match phase {
            // A connecting bus waits out its backoff; a listening one takes a waiting client at once (an accept
            // with nobody there costs one syscall, and a pending client would keep the caller's poll awake).
            Phase::Down { next_try } if now < next_try && matches!(self.endpoint, Endpoint::Connect(_)) => {
                Ok(Step::Stay(Phase::Down { next_try }))
            }
            Phase::Down { .. } => match &self.endpoint {
                Endpoint::Listen(l) => match l.accept() {
                    Ok((stream, _)) => Self::handshake(configure(stream)?, 0, 0, [0; 12]),
                    // Nobody yet: try again after the backoff (a client arriving wakes the caller's poll).
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => Err(e),
                    Err(e) => Err(e),
                },
                Endpoint::Connect(addr) => match start_connect(*addr) {
                    Ok(stream) => Ok(Step::Stay(Phase::Connecting(stream))),
                    Err(e) => Err(e),
                },
            },
            Phase::Connecting(stream) => {
                use nix::sys::socket::{getsockopt, sockopt::SocketError};
                let pending = getsockopt(&stream, SocketError).map_err(io::Error::from)?;
                if pending != 0 {
                    return Err(io::Error::from_raw_os_error(pending));
                }
                match stream.peer_addr() {
                    Ok(_) => Self::handshake(stream, 0, 0, [0; 12]),
                    // Not connected yet.
                    Err(e) if e.kind() == io::ErrorKind::NotConnected => {
                        Ok(Step::Stay(Phase::Connecting(stream)))
                    }
                    Err(e) => Err(e),
                }
            }
            Phase::Handshake {
                stream,
                sent,
                got,
                banner,
            } => Self::handshake(stream, sent, got, banner),
        }
    }

    fn handshake(
        mut stream: TcpStream,
        mut sent: usize,
        mut got: usize,
        mut banner: [u8; 12],
    ) -> io::Result<Step> {
        while sent < HANDSHAKE.len() {
            match stream.write(HANDSHAKE.get(sent..).unwrap_or(&[])) {
                Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
                Ok(n) => sent += n,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) => return Err(e),
            }
        }
        while got < banner.len() {
            match stream.read(banner.get_mut(got..).unwrap_or(&mut [])) {
                Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
                Ok(n) => got += n,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) => return Err(e),
            }
        }
        if sent == HANDSHAKE.len() && got == banner.len() {
            if &banner != HANDSHAKE {
                return Err(io::ErrorKind::InvalidData.into());
            }
            return Ok(Step::Up(stream));
        }
        Ok(Step::Stay(Phase::Handshake {
            stream,
            sent,
            got,
            banner,
        }))
    }
}

enum Step {
    Up(TcpStream),
    Stay(Phase),
}

fn configure(stream: TcpStream) -> io::Result<TcpStream> {
    stream.set_nonblocking(true)?;
    stream.set_nodelay(true)?;
    Ok(stream)
}

/// A non-blocking socket connecting to `addr` (`EINPROGRESS` is the normal answer).
fn start_connect(addr: SocketAddr) -> io::Result<TcpStream> {
    use nix::errno::Errno;
    use nix::sys::socket::{AddressFamily, SockFlag, SockType, SockaddrIn, SockaddrIn6, connect, socket};
    let family = if addr.is_ipv4() {
        AddressFamily::Inet
    } else {
        AddressFamily::Inet6
    };
    let fd = socket(
        family,
        SockType::Stream,
        SockFlag::SOCK_NONBLOCK | SockFlag::SOCK_CLOEXEC,
        None,
    )
    .map_err(io::Error::from)?;
    let result = match addr {
        SocketAddr::V4(a) => connect(fd.as_raw_fd(), &SockaddrIn::from(a)),
        SocketAddr::V6(a) => connect(fd.as_raw_fd(), &SockaddrIn6::from(a)),
    };
    match result {
        Ok(()) | Err(Errno::EINPROGRESS) => configure(TcpStream::from(fd)),
        Err(e) => Err(e.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn until_up(link: &mut Link, peer: impl Fn()) -> TcpStream {
        let start = Instant::now();
        loop {
            peer();
            if let Some(s) = link.poll(Instant::now()) {
                return s;
            }
            assert!(start.elapsed() < Duration::from_secs(5), "no connection");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn a_listening_link_takes_the_next_client_and_a_connecting_one_gets_through_with_backoff() {
        // Listen: a client comes after the loss.
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let addr = listener.local_addr().unwrap();
        let mut link = Link::lost(Endpoint::Listen(listener), Instant::now());
        assert!(
            link.poll(Instant::now()).is_none(),
            "nobody yet, and within the backoff"
        );
        let client = std::thread::spawn(move || {
            let mut s = TcpStream::connect(addr).unwrap();
            s.write_all(HANDSHAKE).unwrap();
            let mut b = [0u8; 12];
            s.read_exact(&mut b).unwrap();
            assert_eq!(&b, HANDSHAKE);
            s
        });
        let _up = until_up(&mut link, || {});
        let _client = client.join().unwrap();

        // Connect: refused while the server is away (the backoff doubles), then through once it listens.
        let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
        let mut link = Link::lost(Endpoint::Connect(port), Instant::now() - BACKOFF_MIN);
        for _ in 0..3 {
            assert!(link.poll(Instant::now() + Duration::from_secs(10)).is_none());
            // Let the refused connect show.
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(link.backoff > BACKOFF_MIN, "{:?}", link.backoff);
        let server = TcpListener::bind(port).unwrap();
        let serve = std::thread::spawn(move || {
            let (mut s, _) = server.accept().unwrap();
            s.write_all(HANDSHAKE).unwrap();
            let mut b = [0u8; 12];
            s.read_exact(&mut b).unwrap();
            s
        });
        let far = Instant::now() + Duration::from_secs(60);
        let start = Instant::now();
        let _up = loop {
            if let Some(s) = link.poll(far) {
                break s;
            }
            assert!(start.elapsed() < Duration::from_secs(5));
            std::thread::sleep(Duration::from_millis(1));
        };
        let _s = serve.join().unwrap();
        assert_eq!(link.backoff, BACKOFF_MIN, "reset once up");
    }
}
