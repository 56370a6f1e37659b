//! The topside's client of a bridge: what `jog --remote`, `rtd-log record --remote` and planners use in
//! place of `rtd_ipc`'s viewer and client, with the same meanings (the daemon's info, the state and
//! statistics streams, commands with the daemon's typed replies, stops, setpoint streams).
//!
//! Every call that waits takes a timeout. A command that the bridge could not pass on, or that the topside's
//! Zenoh permissions kept from reaching the bridge, is a [`RemoteError`] that says which; a command the
//! daemon refused is an `Ok` reply with its `RejectReason`, exactly as locally.
//!
//! What it does not do: retry commands, or decide anything (the daemon does).

use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use rtd_ipc_types::{CommandReply, DaemonInfo, DaemonStats, JointCommand, SetpointSample, StopEvent};
use zenoh::Wait;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::qos::{CongestionControl, Priority};

use crate::counters::BridgeCounters;
use crate::keys::Keys;
use crate::wire::{self, RemoteCommand, RemoteSetpoint, TetherState, WireError};
use crate::zconf::{self, ZenohOpts};

/// Queue length of a remote subscription (4 s of state at 1 kHz).
pub const STREAM_QUEUE: usize = 4096;

/// Why a remote call got no answer from the daemon.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// Zenoh itself failed (session closed, bad key).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The bridge answered with an error (daemon not running, malformed request, no client slot).
    #[error("{0}")]
    Bridge(String),
    /// Nobody answered within the timeout: no bridge for the instance is reachable, or this peer may not
    /// send it (Zenoh's ACL drops a denied query without a reply).
    #[error(
        "no answer on {key} within {waited:?}: no bridge reachable for the instance, or this peer is not \
         authorized to command it (see docs/topside.md, Authorization)"
    )]
    NoAnswer {
        /// The key asked.
        key: String,
        /// How long it waited.
        waited: Duration,
    },
    /// The answer was no valid message.
    #[error("bad answer from the bridge: {0}")]
    Wire(#[from] WireError),
}

fn zerr(e: zenoh::Error) -> RemoteError {
    RemoteError::Zenoh(e.to_string())
}

/// A random non-zero id: 8 bytes of the kernel's randomness, else the process id and the clock mixed.
fn random_id() -> u64 {
    let mut b = [0u8; 8];
    let id = match std::fs::File::open("/dev/urandom")
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut b))
    {
        Ok(()) => u64::from_le_bytes(b),
        Err(_) => {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64);
            t ^ (u64::from(std::process::id()) << 32) ^ 0x9e37_79b9_7f4a_7c15
        }
    };
    id.max(1)
}

/// A connection to the bridge of one instance.
pub struct Remote {
    session: zenoh::Session,
    keys: Keys,
    instance: String,
    id: u64,
}

impl core::fmt::Debug for Remote {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Remote")
            .field("instance", &self.instance)
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

impl Remote {
    /// Open a Zenoh session by `opts` for the bridge of `instance`. Connects lazily: the first call that asks
    /// the bridge (e.g. [`Remote::info`]) waits for it.
    ///
    /// # Errors
    /// [`zconf::open`]'s.
    pub fn open(opts: &ZenohOpts, instance: &str) -> anyhow::Result<Self> {
        Ok(Self {
            session: zconf::open(opts)?,
            keys: Keys::new(instance),
            instance: instance.to_owned(),
            id: random_id(),
        })
    }

    /// The instance.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// This client's remote id (what the daemon's replies name a stream holder by, through the bridge).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The Zenoh session (for a layer beside this one).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Ask `key` with `payload`, waiting up to `timeout` for the first answer; asks again every 200 ms
    /// meanwhile (a session that is still connecting gets no answer to its first query).
    fn ask(
        &self,
        key: &str,
        payload: Option<Vec<u8>>,
        timeout: Duration,
        once: bool,
    ) -> Result<Vec<u8>, RemoteError> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let wait = if once {
                left
            } else {
                left.min(Duration::from_millis(200))
            };
            let mut get = self.session.get(key).timeout(wait.max(Duration::from_millis(1)));
            if let Some(p) = &payload {
                get = get.payload(p.clone());
            }
            let replies = get.wait().map_err(zerr)?;
            let end = Instant::now() + wait;
            // Err: the query is over (every replier answered, or none is there).
            if let Ok(Some(reply)) = replies.recv_deadline(end) {
                return match reply.result() {
                    Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
                    Err(e) => Err(RemoteError::Bridge(
                        String::from_utf8_lossy(&e.payload().to_bytes()).into_owned(),
                    )),
                };
            }
            if once || Instant::now() >= deadline {
                return Err(RemoteError::NoAnswer {
                    key: key.to_owned(),
                    waited: timeout,
                });
            }
            std::thread::sleep(end.saturating_duration_since(Instant::now()));
        }
    }

    /// The daemon's info, waiting up to `timeout` for the bridge.
    ///
    /// # Errors
    /// [`RemoteError`].
    pub fn info(&self, timeout: Duration) -> Result<DaemonInfo, RemoteError> {
        Ok(wire::decode_info(&self.ask(
            &self.keys.info(),
            None,
            timeout,
            false,
        )?)?)
    }

    /// Send `command` to joint `joint` and wait up to `timeout` for the daemon's reply. Not repeated: a
    /// command is sent once.
    ///
    /// # Errors
    /// [`RemoteError`]; a rejection by the daemon is `Ok` (look at `CommandReply::outcome`).
    pub fn command(
        &self,
        joint: u16,
        command: JointCommand,
        timeout: Duration,
    ) -> Result<CommandReply, RemoteError> {
        let mut buf = Vec::new();
        wire::encode_command(
            &RemoteCommand {
                remote_id: self.id,
                joint,
                command,
            },
            &mut buf,
        );
        Ok(wire::decode_reply(&self.ask(
            &self.keys.command(),
            Some(buf),
            timeout,
            true,
        )?)?)
    }

    /// Claim joint `joint`'s setpoint stream (as `rtd_ipc::Client::claim_stream`).
    ///
    /// # Errors
    /// As [`Remote::command`].
    pub fn claim_stream(
        &self,
        joint: u16,
        take_over: bool,
        timeout: Duration,
    ) -> Result<CommandReply, RemoteError> {
        self.command(joint, JointCommand::stream_claim(take_over), timeout)
    }

    /// Release joint `joint`'s setpoint stream.
    ///
    /// # Errors
    /// As [`Remote::command`].
    pub fn release_stream(&self, joint: u16, timeout: Duration) -> Result<CommandReply, RemoteError> {
        self.command(joint, JointCommand::stream_release(), timeout)
    }

    /// Send a stop event (quick-stop or disable) and wait up to `timeout` for the bridge to pass it on.
    ///
    /// # Errors
    /// [`RemoteError`].
    pub fn send_stop(&self, stop: StopEvent, timeout: Duration) -> Result<(), RemoteError> {
        let mut buf = Vec::new();
        wire::encode_stop(&stop, &mut buf);
        self.ask(&self.keys.stop(), Some(buf), timeout, true).map(|_| ())
    }

    fn subscribe<T>(
        &self,
        key: String,
        decode: fn(&[u8]) -> Result<T, WireError>,
    ) -> Result<RemoteStream<T>, RemoteError> {
        let sub = self
            .session
            .declare_subscriber(key)
            .with(FifoChannel::new(STREAM_QUEUE))
            .wait()
            .map_err(zerr)?;
        Ok(RemoteStream {
            sub,
            decode,
            malformed: Cell::new(0),
            primed: RefCell::new(None),
        })
    }

    /// The state stream (what the bridge's rate policy sends).
    ///
    /// # Errors
    /// [`RemoteError::Zenoh`].
    pub fn subscribe_state(&self) -> Result<RemoteStream<TetherState>, RemoteError> {
        self.subscribe(self.keys.state(), wire::decode_state)
    }

    /// The daemon's statistics.
    ///
    /// # Errors
    /// [`RemoteError::Zenoh`].
    pub fn subscribe_stats(&self) -> Result<RemoteStream<DaemonStats>, RemoteError> {
        let stream = self.subscribe(self.keys.stats(), wire::decode_stats)?;
        // The bridge's latest, so that a topside that just connected need not wait for the next (a few Hz).
        if let Ok(bytes) = self.ask(&self.keys.stats(), None, Duration::from_millis(500), true) {
            *stream.primed.borrow_mut() = wire::decode_stats(&bytes).ok();
        }
        Ok(stream)
    }

    /// The bridge's counters (every 500 ms).
    ///
    /// # Errors
    /// [`RemoteError::Zenoh`].
    pub fn subscribe_bridge_stats(&self) -> Result<RemoteStream<BridgeCounters>, RemoteError> {
        self.subscribe(self.keys.bridge_stats(), BridgeCounters::decode)
    }

    /// A setpoint publisher that names this client.
    ///
    /// # Errors
    /// [`RemoteError::Zenoh`].
    pub fn setpoint_publisher(&self) -> Result<RemoteSetpointPublisher, RemoteError> {
        let publisher = self
            .session
            .declare_publisher(self.keys.setpoint())
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::DataHigh)
            .express(true)
            .wait()
            .map_err(zerr)?;
        Ok(RemoteSetpointPublisher {
            publisher,
            id: self.id,
            published: 0,
            buf: Vec::new(),
        })
    }
}

/// A remote subscription; payloads that are no valid message are skipped and counted.
pub struct RemoteStream<T> {
    sub: zenoh::pubsub::Subscriber<FifoChannelHandler<zenoh::sample::Sample>>,
    decode: fn(&[u8]) -> Result<T, WireError>,
    malformed: Cell<u64>,
    primed: RefCell<Option<T>>,
}

impl<T> core::fmt::Debug for RemoteStream<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RemoteStream")
            .field("key", &self.sub.key_expr().as_str())
            .field("malformed", &self.malformed.get())
            .finish_non_exhaustive()
    }
}

impl<T> RemoteStream<T> {
    fn decode(&self, s: &zenoh::sample::Sample) -> Option<T> {
        match (self.decode)(&s.payload().to_bytes()) {
            Ok(v) => Some(v),
            Err(_) => {
                self.malformed.set(self.malformed.get() + 1);
                None
            }
        }
    }

    /// The next queued message, if any.
    pub fn try_recv(&self) -> Option<T> {
        if let Some(v) = self.primed.borrow_mut().take() {
            return Some(v);
        }
        while let Ok(Some(s)) = self.sub.try_recv() {
            if let Some(v) = self.decode(&s) {
                return Some(v);
            }
        }
        None
    }

    /// Drain the queue; the newest message, if any.
    pub fn latest(&self) -> Option<T> {
        let mut last = None;
        while let Some(v) = self.try_recv() {
            last = Some(v);
        }
        last
    }

    /// The next message, waiting up to `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<T> {
        if let Some(v) = self.primed.borrow_mut().take() {
            return Some(v);
        }
        let deadline = Instant::now() + timeout;
        loop {
            match self.sub.recv_deadline(deadline) {
                Ok(Some(s)) => {
                    if let Some(v) = self.decode(&s) {
                        return Some(v);
                    }
                }
                _ => return None,
            }
        }
    }

    /// Payloads skipped as malformed so far.
    pub fn malformed(&self) -> u64 {
        self.malformed.get()
    }
}

/// A remote planner's setpoint port.
pub struct RemoteSetpointPublisher {
    publisher: zenoh::pubsub::Publisher<'static>,
    id: u64,
    published: u64,
    buf: Vec<u8>,
}

impl core::fmt::Debug for RemoteSetpointPublisher {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RemoteSetpointPublisher")
            .field("id", &self.id)
            .field("published", &self.published)
            .finish_non_exhaustive()
    }
}

impl RemoteSetpointPublisher {
    /// Publish one sample (never waits: a congested link drops it).
    ///
    /// # Errors
    /// [`RemoteError::Zenoh`].
    pub fn publish(&mut self, sample: &SetpointSample) -> Result<(), RemoteError> {
        wire::encode_setpoint(
            &RemoteSetpoint {
                remote_id: self.id,
                sample: *sample,
            },
            &mut self.buf,
        );
        self.publisher.put(self.buf.clone()).wait().map_err(zerr)?;
        self.published += 1;
        Ok(())
    }

    /// Samples published so far.
    pub fn published(&self) -> u64 {
        self.published
    }
}
