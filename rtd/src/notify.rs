//! systemd readiness and watchdog notifications (`sd_notify(3)` without libsystemd).
//!
//! A notification is one datagram of `KEY=VALUE` lines sent to the Unix socket named by
//! `$NOTIFY_SOCKET` (a path, or an abstract name written with a leading `@`). Without that variable
//! (not started by systemd with `Type=notify`) every call is a no-op. `READY=1` is sent after RT setup,
//! `STOPPING=1` at shutdown, and `WATCHDOG=1` only from [`spawn_watchdog`]'s non-RT thread and only
//! while the RT thread's cycle counter advances: a stuck control loop makes systemd restart the daemon.

use std::ffi::OsString;
use std::io;
use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// Why a notification could not be sent.
#[derive(Debug, thiserror::Error)]
pub enum NotifyError {
    /// `$NOTIFY_SOCKET` names something that is not a usable socket address.
    #[error("NOTIFY_SOCKET={0:?} is not a valid socket address")]
    BadAddress(OsString),
    /// Socket creation or sending failed.
    #[error("sd_notify: {0}")]
    Io(#[from] io::Error),
}

/// A handle to the service manager's notification socket (or nothing outside systemd).
#[derive(Debug)]
pub struct Notifier {
    target: Option<(UnixDatagram, SocketAddr)>,
}

impl Notifier {
    /// A notifier that sends nothing (not started by systemd).
    #[must_use]
    pub fn disabled() -> Self {
        Self { target: None }
    }

    /// From `$NOTIFY_SOCKET`; a no-op notifier when it is unset or empty.
    ///
    /// # Errors
    /// [`NotifyError::BadAddress`] or the socket could not be created.
    pub fn from_env() -> Result<Self, NotifyError> {
        Self::from_socket_var(std::env::var_os("NOTIFY_SOCKET"))
    }

    /// From the value `$NOTIFY_SOCKET` would have.
    ///
    /// # Errors
    /// As [`Notifier::from_env`].
    pub fn from_socket_var(var: Option<OsString>) -> Result<Self, NotifyError> {
        let Some(var) = var.filter(|v| !v.is_empty()) else {
            return Ok(Self::disabled());
        };
        let addr = socket_addr(&var).ok_or_else(|| NotifyError::BadAddress(var.clone()))?;
        Ok(Self {
            target: Some((UnixDatagram::unbound()?, addr)),
        })
    }

    /// Whether notifications go anywhere.
    #[must_use]
    pub fn is_active(&self) -> bool {
        self.target.is_some()
    }

    /// Sends `state` (newline-separated `KEY=VALUE` lines) as one datagram.
    ///
    /// # Errors
    /// The send failed.
    pub fn notify(&self, state: &str) -> Result<(), NotifyError> {
        if let Some((sock, addr)) = &self.target {
            sock.send_to_addr(state.as_bytes(), addr)?;
        }
        Ok(())
    }

    /// `READY=1` with a status line.
    ///
    /// # Errors
    /// The send failed.
    pub fn ready(&self, status: &str) -> Result<(), NotifyError> {
        self.notify(&format!("READY=1\nSTATUS={status}"))
    }

    /// `STOPPING=1`.
    ///
    /// # Errors
    /// The send failed.
    pub fn stopping(&self) -> Result<(), NotifyError> {
        self.notify("STOPPING=1")
    }

    /// `WATCHDOG=1`.
    ///
    /// # Errors
    /// The send failed.
    pub fn watchdog(&self) -> Result<(), NotifyError> {
        self.notify("WATCHDOG=1")
    }
}

fn socket_addr(var: &OsString) -> Option<SocketAddr> {
    use std::os::unix::ffi::OsStrExt;
    let bytes = var.as_bytes();
    match bytes.split_first() {
        Some((b'@', name)) => {
            use std::os::linux::net::SocketAddrExt;
            SocketAddr::from_abstract_name(name).ok()
        }
        Some((b'/', _)) => SocketAddr::from_pathname(std::path::Path::new(var)).ok(),
        _ => None,
    }
}

/// How often to send `WATCHDOG=1`: half of `$WATCHDOG_USEC`, if it is set and meant for this process
/// (`$WATCHDOG_PID` unset or equal to our pid).
#[must_use]
pub fn watchdog_interval(usec: Option<OsString>, pid: Option<OsString>) -> Option<Duration> {
    let usec: u64 = usec?.to_str()?.parse().ok()?;
    if let Some(pid) = pid
        && pid.to_str()?.parse::<u32>().ok()? != std::process::id()
    {
        return None;
    }
    (usec > 0).then(|| Duration::from_micros(usec / 2))
}

/// Spawns the watchdog thread: every `interval` it sends `WATCHDOG=1` if `heartbeat` (the RT cycle
/// counter) advanced since the last check, and stays silent otherwise, until `stop` is set.
///
/// # Errors
/// The thread could not be spawned.
pub fn spawn_watchdog(
    notifier: Arc<Notifier>,
    heartbeat: Arc<AtomicU64>,
    interval: Duration,
    stop: Arc<AtomicBool>,
) -> io::Result<JoinHandle<u64>> {
    std::thread::Builder::new()
        .name("rtd-watchdog".into())
        .stack_size(256 * 1024)
        .spawn(move || {
            let mut last = heartbeat.load(Ordering::Acquire);
            let mut sent = 0u64;
            // Sleep in short slices so that a stop request is honoured quickly.
            let slice = interval.min(Duration::from_millis(50));
            let mut waited = Duration::ZERO;
            while !stop.load(Ordering::Acquire) {
                std::thread::sleep(slice);
                waited += slice;
                if waited < interval {
                    continue;
                }
                waited = Duration::ZERO;
                let now = heartbeat.load(Ordering::Acquire);
                if now != last && notifier.watchdog().is_ok() {
                    sent += 1;
                }
                last = now;
            }
            sent
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bound_socket() -> (UnixDatagram, std::path::PathBuf) {
        let dir = std::env::temp_dir().join(format!(
            "rtd-notify-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let _ = std::fs::remove_file(&path);
        let sock = UnixDatagram::bind(&path).unwrap();
        sock.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        (sock, path)
    }

    fn recv(sock: &UnixDatagram) -> String {
        let mut buf = [0u8; 256];
        let n = sock.recv(&mut buf).unwrap();
        String::from_utf8(buf[..n].to_vec()).unwrap()
    }

    #[test]
    fn without_notify_socket_everything_is_a_no_op() {
        let n = Notifier::from_socket_var(None).unwrap();
        assert!(!n.is_active());
        n.ready("x").unwrap();
        assert!(!Notifier::from_socket_var(Some("".into())).unwrap().is_active());
    }

    #[test]
    fn ready_and_stopping_reach_the_socket() {
        let (sock, path) = bound_socket();
        let n = Notifier::from_socket_var(Some(path.into_os_string())).unwrap();
        n.ready("running").unwrap();
        assert_eq!(recv(&sock), "READY=1\nSTATUS=running");
        n.stopping().unwrap();
        assert_eq!(recv(&sock), "STOPPING=1");
    }

    #[test]
    fn abstract_addresses_work() {
        let name = format!("rtd-notify-test-{}", std::process::id());
        use std::os::linux::net::SocketAddrExt;
        let sock =
            UnixDatagram::bind_addr(&SocketAddr::from_abstract_name(name.as_bytes()).unwrap()).unwrap();
        sock.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let n = Notifier::from_socket_var(Some(format!("@{name}").into())).unwrap();
        n.watchdog().unwrap();
        assert_eq!(recv(&sock), "WATCHDOG=1");
    }

    #[test]
    fn a_relative_address_is_rejected() {
        assert!(matches!(
            Notifier::from_socket_var(Some("notify.sock".into())),
            Err(NotifyError::BadAddress(_))
        ));
    }

    #[test]
    fn the_watchdog_interval_is_half_of_watchdog_usec_for_our_pid() {
        let me = std::process::id().to_string();
        assert_eq!(
            watchdog_interval(Some("2000000".into()), None),
            Some(Duration::from_secs(1))
        );
        assert_eq!(
            watchdog_interval(Some("2000000".into()), Some(me.into())),
            Some(Duration::from_secs(1))
        );
        assert_eq!(watchdog_interval(Some("2000000".into()), Some("1".into())), None);
        assert_eq!(watchdog_interval(None, None), None);
        assert_eq!(watchdog_interval(Some("0".into()), None), None);
    }

    #[test]
    fn the_watchdog_is_fed_only_while_the_heartbeat_advances() {
        let (sock, path) = bound_socket();
        sock.set_nonblocking(true).unwrap();
        let n = Arc::new(Notifier::from_socket_var(Some(path.into_os_string())).unwrap());
        let beat = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let h = spawn_watchdog(n, Arc::clone(&beat), Duration::from_millis(20), Arc::clone(&stop)).unwrap();
        // Stalled heartbeat: nothing is sent.
        std::thread::sleep(Duration::from_millis(120));
        let mut buf = [0u8; 64];
        assert!(
            sock.recv(&mut buf).is_err(),
            "watchdog fed while the RT loop was stalled"
        );
        // Advancing heartbeat: WATCHDOG=1 arrives.
        for i in 1..=10 {
            beat.store(i, Ordering::Release);
            std::thread::sleep(Duration::from_millis(20));
        }
        stop.store(true, Ordering::Release);
        let sent = h.join().unwrap();
        assert!(sent >= 1);
        let n = sock.recv(&mut buf).unwrap();
        assert_eq!(&buf[..n], b"WATCHDOG=1");
    }
}
