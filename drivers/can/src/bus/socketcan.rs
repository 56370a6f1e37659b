//! [`SocketCanBus`]: a Linux SocketCAN raw socket (the `socketcan` crate) as a [`CanBus`].
//!
//! Opened by interface name (`can0`, `vcan0`), non-blocking, with every error class enabled
//! (`CAN_RAW_ERR_FILTER` = all) and without receiving its own frames. Error frames become
//! [`BusEvent::Error`] (bus-off, error-passive, restarted, ...); foreign frames (29-bit ids, remote
//! frames) are counted and skipped. `ENOBUFS` on send (the interface's tx queue is full) is
//! [`BusError::TxFull`]. Error frames are decoded from the raw `can_frame` here rather than through
//! `socketcan::CanError`, whose cause list lives on the heap.
//!
//! On a kernel without SocketCAN (no `CONFIG_CAN`: `socket(AF_CAN)` fails with `EAFNOSUPPORT`, and a
//! missing interface with `ENODEV`), [`SocketCanBus::open`] returns [`OpenBusError::NoSocketCan`],
//! whose message says so and names the ways out. Nothing here panics.

use super::{BusError, BusErrorEvent, BusEvent, CanBus};
use crate::frame::{CanFrame, MAX_STANDARD_ID};
use core::fmt;
use core::time::Duration;
use socketcan::{CanSocket, EmbeddedFrame, Socket, SocketOptions, StandardId};
use std::io;
use std::os::fd::AsFd;

/// Linux `IFNAMSIZ` minus the terminating NUL: the longest interface name.
pub const MAX_IFACE_NAME_LEN: usize = 15;

/// Most foreign frames skipped in one `try_recv` before it returns `None` (bounds the call's work).
const MAX_SKIPPED_PER_RECV: usize = 64;

/// A network interface name (at most 15 bytes), stored inline so errors can carry it without
/// allocating.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct IfaceName {
    bytes: [u8; MAX_IFACE_NAME_LEN],
    len: u8,
}

impl IfaceName {
    /// `Some` if `name` is a plausible interface name: 1..=15 bytes, no NUL, `/` or whitespace.
    #[must_use]
    pub fn new(name: &str) -> Option<IfaceName> {
        let ok_chars = name
            .bytes()
            .all(|b| b != 0 && b != b'/' && !b.is_ascii_whitespace());
        if name.is_empty() || name.len() > MAX_IFACE_NAME_LEN || !ok_chars {
            return None;
        }
        let mut bytes = [0u8; MAX_IFACE_NAME_LEN];
        bytes.get_mut(..name.len())?.copy_from_slice(name.as_bytes());
        // len <= 15: lossless.
        #[allow(clippy::cast_possible_truncation)]
        Some(IfaceName {
            bytes,
            len: name.len() as u8,
        })
    }

    /// The name.
    #[must_use]
    pub fn as_str(&self) -> &str {
        // Built from a &str, so valid UTF-8; the fallback is unreachable.
        self.bytes
            .get(..usize::from(self.len))
            .and_then(|b| core::str::from_utf8(b).ok())
            .unwrap_or("")
    }
}

impl fmt::Debug for IfaceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl fmt::Display for IfaceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The ways out named when this machine cannot do SocketCAN.
const WAYS_OUT: &str = "ways out: run without hardware with `rtd --sim`; use a machine or VM whose kernel has \
     SocketCAN (`modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0`, see docs/); \
     or reach the bus through a CAN-over-UDP gateway";

/// Why [`SocketCanBus::open`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum OpenBusError {
    /// The name cannot be a network interface (empty, longer than 15 bytes, or with NUL, `/` or
    /// whitespace). Carries the name's length in bytes.
    #[error(
        "a CAN interface name of {len} bytes is not a valid network interface name \
         (1 to 15 bytes, no '/', NUL or whitespace)"
    )]
    InvalidName {
        /// Length of the rejected name, bytes.
        len: usize,
    },
    /// The kernel has no SocketCAN (`socket(AF_CAN)` fails with `EAFNOSUPPORT`).
    #[error(
        "cannot open CAN interface \"{iface}\": this kernel has no SocketCAN support (errno {errno}: {}; \
         socket(AF_CAN) is not supported); {WAYS_OUT}",
        errno_name(*errno)
    )]
    NoSocketCan {
        /// The interface asked for.
        iface: IfaceName,
        /// The errno of the failed call (`ENODEV` for a missing interface, `EAFNOSUPPORT` otherwise).
        errno: i32,
    },
    /// SocketCAN works, but there is no CAN interface of that name (`ENODEV`).
    #[error(
        "no CAN network interface named \"{iface}\" (ENODEV); check `ip -details link show type can` \
         (or `type vcan`), or bring one up; without hardware run `rtd --sim`"
    )]
    NoSuchInterface {
        /// The interface asked for.
        iface: IfaceName,
    },
    /// The process may not open or configure the socket (`EPERM`/`EACCES`).
    #[error("permission denied opening CAN interface \"{iface}\" (errno {errno})")]
    PermissionDenied {
        /// The interface asked for.
        iface: IfaceName,
        /// `EPERM` or `EACCES`.
        errno: i32,
    },
    /// Any other failure of `socket`, `bind` or a socket option.
    #[error("cannot open CAN interface \"{iface}\": {step} failed with errno {errno}")]
    Os {
        /// The interface asked for.
        iface: IfaceName,
        /// The step that failed.
        step: OpenStep,
        /// The OS error number (`EIO` if the OS gave none).
        errno: i32,
    },
}

/// The setup step an [`OpenBusError::Os`] happened in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum OpenStep {
    /// Creating and binding the socket.
    Open,
    /// Enabling error frames (`CAN_RAW_ERR_FILTER`).
    ErrorFilter,
    /// Disabling reception of own frames (`CAN_RAW_RECV_OWN_MSGS`).
    RecvOwnMsgs,
    /// Switching to non-blocking mode.
    NonBlocking,
}

impl fmt::Display for OpenStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            OpenStep::Open => "opening the socket",
            OpenStep::ErrorFilter => "enabling error frames",
            OpenStep::RecvOwnMsgs => "disabling own-frame reception",
            OpenStep::NonBlocking => "setting non-blocking mode",
        })
    }
}

fn errno_name(errno: i32) -> &'static str {
    match errno {
        libc::ENODEV => "ENODEV",
        libc::EAFNOSUPPORT => "EAFNOSUPPORT",
        _ => "unexpected errno",
    }
}

fn errno_of(e: &io::Error) -> i32 {
    e.raw_os_error().unwrap_or(libc::EIO)
}

/// Map the errno of a failed `CanSocket::open` to the error, given whether the kernel has `AF_CAN`.
fn classify_open_error(iface: IfaceName, errno: i32, kernel_has_af_can: bool) -> OpenBusError {
    match errno {
        libc::EAFNOSUPPORT => OpenBusError::NoSocketCan { iface, errno },
        libc::ENODEV if !kernel_has_af_can => OpenBusError::NoSocketCan { iface, errno },
        libc::ENODEV => OpenBusError::NoSuchInterface { iface },
        libc::EPERM | libc::EACCES => OpenBusError::PermissionDenied { iface, errno },
        _ => OpenBusError::Os {
            iface,
            step: OpenStep::Open,
            errno,
        },
    }
}

/// Whether `socket(AF_CAN, SOCK_RAW, CAN_RAW)` works on this kernel (bound to "any interface").
fn kernel_has_af_can() -> bool {
    match CanSocket::open_iface(0) {
        Ok(_) => true,
        Err(e) => e.raw_os_error() != Some(libc::EAFNOSUPPORT),
    }
}

/// A SocketCAN raw socket as a [`CanBus`].
#[derive(Debug)]
pub struct SocketCanBus {
    sock: CanSocket,
    name: IfaceName,
    foreign_frames: u64,
}

impl SocketCanBus {
    /// Open interface `iface` (e.g. `"can0"`), enable all error frames, disable own-frame reception and
    /// switch to non-blocking mode. Setup only: allocates nothing per frame later.
    ///
    /// # Errors
    /// [`OpenBusError::NoSocketCan`] on a kernel without SocketCAN, [`OpenBusError::NoSuchInterface`]
    /// if the interface does not exist, and the other variants as their docs say.
    pub fn open(iface: &str) -> Result<SocketCanBus, OpenBusError> {
        let name = IfaceName::new(iface).ok_or(OpenBusError::InvalidName { len: iface.len() })?;
        let sock = CanSocket::open(iface).map_err(|e| {
            let errno = errno_of(&e);
            let has_af_can = errno != libc::ENODEV || kernel_has_af_can();
            classify_open_error(name, errno, has_af_can)
        })?;
        let os = |step: OpenStep| {
            move |e: io::Error| OpenBusError::Os {
                iface: name,
                step,
                errno: errno_of(&e),
            }
        };
        sock.set_error_filter_accept_all()
            .map_err(os(OpenStep::ErrorFilter))?;
        sock.set_recv_own_msgs(false).map_err(os(OpenStep::RecvOwnMsgs))?;
        SocketCanBus::from_socket(sock, name)
    }

    /// Wrap an already opened and configured socket (custom filters, a socket pair in tests). Only
    /// switches it to non-blocking mode; error frames and own-frame reception are left as they are.
    ///
    /// # Errors
    /// [`OpenBusError::Os`] with [`OpenStep::NonBlocking`] if the mode cannot be set.
    pub fn from_socket(sock: CanSocket, name: IfaceName) -> Result<SocketCanBus, OpenBusError> {
        sock.set_nonblocking(true).map_err(|e| OpenBusError::Os {
            iface: name,
            step: OpenStep::NonBlocking,
            errno: errno_of(&e),
        })?;
        Ok(SocketCanBus {
            sock,
            name,
            foreign_frames: 0,
        })
    }

    /// Frames received and skipped because they are not classic 11-bit data frames (29-bit ids,
    /// remote frames), since open.
    #[must_use]
    pub fn foreign_frames(&self) -> u64 {
        self.foreign_frames
    }

    /// The interface name.
    #[must_use]
    pub fn iface(&self) -> IfaceName {
        self.name
    }
}

fn map_io(e: &io::Error) -> BusError {
    match e.raw_os_error() {
        Some(libc::ENOBUFS | libc::EAGAIN) => BusError::TxFull,
        Some(libc::ENETDOWN) => BusError::InterfaceDown,
        Some(libc::EPIPE | libc::ECONNRESET | libc::ENOTCONN) => BusError::Closed,
        Some(errno) => BusError::Os(errno),
        None if e.kind() == io::ErrorKind::UnexpectedEof => BusError::Closed,
        None if e.kind() == io::ErrorKind::WouldBlock => BusError::TxFull,
        None => BusError::Os(libc::EIO),
    }
}

// Linux `linux/can/error.h`: error class (in can_id) and controller status (data[1]) bits.
const ERR_CRTL_RX_OVERFLOW: u8 = 0x01;
const ERR_CRTL_RX_WARNING: u8 = 0x04;
const ERR_CRTL_TX_WARNING: u8 = 0x08;
const ERR_CRTL_RX_PASSIVE: u8 = 0x10;
const ERR_CRTL_TX_PASSIVE: u8 = 0x20;
const ERR_CRTL_ACTIVE: u8 = 0x40;

/// The most severe condition an error frame reports (see [`BusErrorEvent`] for the order).
#[must_use]
pub fn classify_error_frame(can_id: u32, data: &[u8; 8]) -> BusErrorEvent {
    let class = can_id & libc::CAN_ERR_MASK;
    let has = |bit: u32| class & bit != 0;
    if has(libc::CAN_ERR_BUSOFF) {
        return BusErrorEvent::BusOff;
    }
    if has(libc::CAN_ERR_RESTARTED) {
        return BusErrorEvent::Restarted;
    }
    if has(libc::CAN_ERR_CRTL) {
        let ctrl = data[1];
        if ctrl & (ERR_CRTL_RX_PASSIVE | ERR_CRTL_TX_PASSIVE) != 0 {
            return BusErrorEvent::ErrorPassive;
        }
        if ctrl & (ERR_CRTL_RX_WARNING | ERR_CRTL_TX_WARNING) != 0 {
            return BusErrorEvent::ErrorWarning;
        }
        if ctrl & ERR_CRTL_ACTIVE != 0 {
            return BusErrorEvent::ErrorActive;
        }
        if ctrl & ERR_CRTL_RX_OVERFLOW != 0 {
            return BusErrorEvent::RxOverflow;
        }
    }
    if has(libc::CAN_ERR_ACK) {
        BusErrorEvent::NoAck
    } else if has(libc::CAN_ERR_PROT) || has(libc::CAN_ERR_BUSERROR) {
        BusErrorEvent::Protocol
    } else if has(libc::CAN_ERR_TRX) {
        BusErrorEvent::Transceiver
    } else if has(libc::CAN_ERR_TX_TIMEOUT) {
        BusErrorEvent::TxTimeout
    } else if has(libc::CAN_ERR_LOSTARB) {
        BusErrorEvent::LostArbitration
    } else {
        BusErrorEvent::Other
    }
}

impl CanBus for SocketCanBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        // CanFrame guarantees id <= 0x7FF and len <= 8, so both conversions succeed.
        let id = StandardId::new(frame.id() & MAX_STANDARD_ID).unwrap_or(StandardId::ZERO);
        let out = socketcan::CanDataFrame::new(id, frame.data()).ok_or(BusError::Os(libc::EINVAL))?;
        self.sock.write_frame(&out).map_err(|e| map_io(&e))
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        for _ in 0..MAX_SKIPPED_PER_RECV {
            let raw = match self.sock.read_raw_frame() {
                Ok(raw) => raw,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) => return Err(map_io(&e)),
            };
            if raw.can_id & libc::CAN_ERR_FLAG != 0 {
                return Ok(Some(BusEvent::Error(classify_error_frame(raw.can_id, &raw.data))));
            }
            if raw.can_id & (libc::CAN_EFF_FLAG | libc::CAN_RTR_FLAG) != 0 {
                self.foreign_frames = self.foreign_frames.saturating_add(1);
                continue;
            }
            // 11-bit id after the flag checks; the mask makes the cast lossless.
            #[allow(clippy::cast_possible_truncation)]
            let id = (raw.can_id & u32::from(MAX_STANDARD_ID)) as u16;
            let len = usize::from(raw.can_dlc).min(8);
            return Ok(Some(BusEvent::Frame(CanFrame::from_parts(id, raw.data, len))));
        }
        Ok(None)
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        use nix::poll::{PollFd, PollFlags, ppoll};
        let mut fds = [PollFd::new(self.sock.as_fd(), PollFlags::POLLIN)];
        let ts = nix::sys::time::TimeSpec::from_duration(timeout);
        match ppoll(&mut fds, Some(ts), None) {
            Ok(0) | Err(nix::errno::Errno::EINTR) => Ok(false),
            Ok(_) => {
                let revents = fds[0].revents().unwrap_or(PollFlags::empty());
                if revents.contains(PollFlags::POLLIN) {
                    Ok(true)
                } else if revents.intersects(PollFlags::POLLHUP) {
                    Err(BusError::Closed)
                } else if revents.intersects(PollFlags::POLLERR | PollFlags::POLLNVAL) {
                    Err(BusError::Os(libc::EIO))
                } else {
                    Ok(false)
                }
            }
            Err(errno) => Err(BusError::Os(errno as i32)),
        }
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        Some(self.sock.as_fd())
    }

    fn name(&self) -> &str {
        self.name.as_str()
    }
}

#[cfg(test)]
#[path = "socketcan_tests.rs"]
mod tests;
