//! The bridge's loop: the daemon's state, stats and info out onto Zenoh, and remote commands, stops and
//! setpoints in, one thread, never waiting on the network.
//!
//! Why the daemon is never slowed by the network: the daemon publishes on iceoryx2 with safe overflow and
//! does not know the bridge is there; the bridge's Zenoh publishers use `CongestionControl::Drop`, so a slow
//! or absent topside makes Zenoh drop states (the topside sees `bridge_seq` gaps) instead of holding the
//! bridge, let alone the daemon. A put never blocks; the one wait in the loop is a command's reply from the
//! daemon (≤ [`COMMAND_TIMEOUT`], answered within a cycle or two), during which states queue in the
//! subscriber's buffer (256 samples) and are sent after.
//!
//! Setpoints are passed on once, as they arrive, never repeated: a topside that goes quiet (a cut link)
//! leaves the daemon without samples, and the daemon's stream timeout brings the joint to rest. A sample
//! answering a state older than `setpoint_max_age` (a backlog flushed when a link comes back) is dropped
//! and counted (`setpoints_stale`).
//!
//! What it does not do: decide anything about control (the daemon replies and refuses), or authorize
//! (Zenoh's authentication and ACL do, before a query or a put reaches the bridge: `config/zenoh/`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc::IpcConfig;
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

use crate::counters::BridgeCounters;
use crate::daemon::DaemonLink;
use crate::keys::Keys;
use crate::rate::{Gate, Rate};
use crate::wire;

/// The longest the bridge waits for the daemon's reply to one command.
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(500);
/// How often the bridge publishes its own counters.
pub const BRIDGE_STATS_PERIOD: Duration = Duration::from_millis(500);
/// No state for this long: the daemon is taken as gone and looked for again.
pub const DAEMON_SILENCE: Duration = Duration::from_secs(1);
/// How often a missing daemon is looked for.
pub const RECONNECT_PERIOD: Duration = Duration::from_millis(500);
/// Sleep of an idle loop pass.
const IDLE: Duration = Duration::from_micros(200);

/// What the bridge is told at start.
#[derive(Clone, Debug)]
pub struct BridgeOptions {
    /// The daemon's instance (also the key space's).
    pub instance: String,
    /// Which states cross.
    pub rate: Rate,
    /// A setpoint answering a state older than this is dropped.
    pub setpoint_max_age: Duration,
}

type Pub = zenoh::pubsub::Publisher<'static>;
type Q = zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>;
type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// The Zenoh side: every declaration of the key space.
struct Tether {
    state: Pub,
    stats: Pub,
    info: Pub,
    bridge_stats: Pub,
    info_q: Q,
    stats_q: Q,
    command_q: Q,
    stop_q: Q,
    setpoints: Sub,
    _alive: zenoh::liveliness::LivelinessToken,
}

fn zerr(what: &str) -> impl FnOnce(zenoh::Error) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("zenoh {what}: {e}")
}

impl Tether {
    fn declare(session: &zenoh::Session, keys: &Keys) -> anyhow::Result<Self> {
        let publisher = |key: String, priority: Priority| {
            session
                .declare_publisher(key)
                .congestion_control(CongestionControl::Drop)
                .priority(priority)
                .express(false)
                .wait()
                .map_err(zerr("publisher"))
        };
        Ok(Self {
            // Not express: a state waits in a batch rather than taking one of its own, so a queue of Zenoh's
            // default two batches holds hundreds of states through a scheduling stall instead of two (with
            // express, a 1 ms stall of the sending task on this 2-core machine dropped 14 states on loopback).
            state: publisher(keys.state(), Priority::DataHigh)?,
            stats: publisher(keys.stats(), Priority::Data)?,
            info: publisher(keys.info(), Priority::Data)?,
            bridge_stats: publisher(keys.bridge_stats(), Priority::Data)?,
            info_q: session
                .declare_queryable(keys.info())
                .wait()
                .map_err(zerr("queryable"))?,
            stats_q: session
                .declare_queryable(keys.stats())
                .wait()
                .map_err(zerr("queryable"))?,
            command_q: session
                .declare_queryable(keys.command())
                .wait()
                .map_err(zerr("queryable"))?,
            stop_q: session
                .declare_queryable(keys.stop())
                .wait()
                .map_err(zerr("queryable"))?,
            setpoints: session
                .declare_subscriber(keys.setpoint())
                .wait()
                .map_err(zerr("subscriber"))?,
            _alive: session
                .liveliness()
                .declare_token(keys.alive())
                .wait()
                .map_err(zerr("liveliness"))?,
        })
    }
}

fn put(p: &Pub, buf: &[u8], errors: &mut u64) {
    if p.put(buf.to_vec()).wait().is_err() {
        *errors += 1;
    }
}

fn payload(q: &zenoh::query::Query) -> Vec<u8> {
    q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default()
}

fn reply_err(q: &zenoh::query::Query, message: &str) {
    // A topside that went away meanwhile gets nothing; there is nobody to tell.
    let _ = q.reply_err(message.to_owned()).wait();
}

/// The bridge: a Zenoh session's declarations and, while the daemon runs, its link.
pub struct Bridge {
    opts: BridgeOptions,
    ipc: IpcConfig,
    tether: Tether,
    daemon: Option<DaemonLink>,
    gate: Gate,
    counters: BridgeCounters,
    buf: Vec<u8>,
    info_buf: Vec<u8>,
    stats_buf: Vec<u8>,
    latest_seq: u64,
    last_state: Instant,
    last_connect_try: Option<Instant>,
    last_bridge_stats: Instant,
}

impl core::fmt::Debug for Bridge {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Bridge")
            .field("opts", &self.opts)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl Bridge {
    /// Declare the key space of `opts.instance` on `session`. The daemon need not run yet.
    ///
    /// # Errors
    /// A bad instance name; a declaration Zenoh refuses.
    pub fn new(session: &zenoh::Session, opts: BridgeOptions) -> anyhow::Result<Self> {
        let ipc = IpcConfig::new(&opts.instance)?;
        let keys = Keys::new(&opts.instance);
        Ok(Self {
            tether: Tether::declare(session, &keys)?,
            gate: Gate::new(opts.rate),
            opts,
            ipc,
            daemon: None,
            counters: BridgeCounters::default(),
            buf: Vec::with_capacity(8192),
            info_buf: Vec::new(),
            stats_buf: Vec::new(),
            latest_seq: 0,
            last_state: Instant::now(),
            last_connect_try: None,
            last_bridge_stats: Instant::now(),
        })
    }

    /// The counters so far.
    pub fn counters(&self) -> BridgeCounters {
        self.counters
    }

    /// Run until `stop` is set.
    pub fn run(&mut self, stop: &AtomicBool) {
        while !stop.load(Ordering::Relaxed) {
            if !self.step(Instant::now()) {
                std::thread::sleep(IDLE);
            }
        }
    }

    /// One pass over every source; true if anything was done.
    pub fn step(&mut self, now: Instant) -> bool {
        self.keep_daemon(now);
        let mut busy = self.forward_states(now);
        busy |= self.forward_stats();
        busy |= self.serve_info();
        busy |= self.serve_commands();
        busy |= self.serve_stops();
        busy |= self.forward_setpoints();
        if now.duration_since(self.last_bridge_stats) >= BRIDGE_STATS_PERIOD {
            self.last_bridge_stats = now;
            self.counters.remote_clients = self.daemon.as_ref().map_or(0, |d| d.remote_clients() as u64);
            if let Some(d) = self.daemon.as_mut() {
                d.expire_idle(now);
            }
            self.counters.encode(&mut self.buf);
            put(
                &self.tether.bridge_stats,
                &self.buf,
                &mut self.counters.publish_errors,
            );
        }
        busy
    }

    /// Look for the daemon while there is none; drop a link that went silent.
    fn keep_daemon(&mut self, now: Instant) {
        if self.daemon.is_some() {
            if now.duration_since(self.last_state) > DAEMON_SILENCE {
                tracing::warn!(
                    "no state from daemon '{}' for {DAEMON_SILENCE:?}: looking for it again",
                    self.opts.instance
                );
                self.daemon = None;
            }
            return;
        }
        if self
            .last_connect_try
            .is_some_and(|t| now.duration_since(t) < RECONNECT_PERIOD)
        {
            return;
        }
        self.last_connect_try = Some(now);
        match DaemonLink::connect(&self.ipc, Duration::from_secs(1)) {
            Ok(link) => {
                tracing::info!(
                    "connected to daemon '{}' (pid {})",
                    self.opts.instance,
                    link.info.pid
                );
                wire::encode_info(&link.info, &mut self.info_buf);
                put(
                    &self.tether.info,
                    &self.info_buf,
                    &mut self.counters.publish_errors,
                );
                self.counters.daemon_connects += 1;
                self.last_state = now;
                self.daemon = Some(link);
            }
            Err(e) => tracing::debug!("daemon '{}' not there: {e}", self.opts.instance),
        }
    }

    fn forward_states(&mut self, now: Instant) -> bool {
        let Some(d) = self.daemon.as_ref() else {
            return false;
        };
        let mut any = false;
        // At most a buffer's worth per pass, so a flood cannot starve the command queue.
        for _ in 0..256 {
            let Ok(Some(s)) = d.states.try_recv() else { break };
            any = true;
            self.counters.states_in += 1;
            self.latest_seq = s.seq;
            self.last_state = now;
            if self.gate.admit(&s, now) {
                self.counters.states_published += 1;
                wire::encode_state(self.counters.states_published, &s, &mut self.buf);
                put(&self.tether.state, &self.buf, &mut self.counters.publish_errors);
            } else {
                self.counters.states_skipped += 1;
            }
        }
        any
    }

    fn forward_stats(&mut self) -> bool {
        let Some(d) = self.daemon.as_ref() else {
            return false;
        };
        let Ok(Some(s)) = d.stats.latest() else {
            return false;
        };
        wire::encode_stats(&s, &mut self.stats_buf);
        put(
            &self.tether.stats,
            &self.stats_buf,
            &mut self.counters.publish_errors,
        );
        self.counters.stats_published += 1;
        true
    }

    /// The latest info and statistics to whoever asks (a topside that just connected).
    fn serve_info(&mut self) -> bool {
        let mut any = false;
        for (q, buf) in [
            (&self.tether.info_q, &self.info_buf),
            (&self.tether.stats_q, &self.stats_buf),
        ] {
            let Ok(Some(q)) = q.try_recv() else { continue };
            any = true;
            if self.daemon.is_none() || buf.is_empty() {
                reply_err(
                    &q,
                    &format!("rtd-bridge: daemon '{}' is not running", self.opts.instance),
                );
            } else {
                let _ = q.reply(q.key_expr().clone(), buf.clone()).wait();
            }
        }
        any
    }

    fn serve_commands(&mut self) -> bool {
        let Ok(Some(q)) = self.tether.command_q.try_recv() else {
            return false;
        };
        let cmd = match wire::decode_command(&payload(&q)) {
            Ok(c) => c,
            Err(e) => {
                self.counters.malformed_commands += 1;
                reply_err(&q, &format!("rtd-bridge: malformed command: {e}"));
                return true;
            }
        };
        let Some(d) = self.daemon.as_mut() else {
            self.counters.commands_refused += 1;
            reply_err(
                &q,
                &format!("rtd-bridge: daemon '{}' is not running", self.opts.instance),
            );
            return true;
        };
        match d.command(cmd.remote_id, cmd.joint, cmd.command, COMMAND_TIMEOUT) {
            Ok(reply) => {
                self.counters.commands += 1;
                wire::encode_reply(&reply, &mut self.buf);
                let _ = q.reply(q.key_expr().clone(), self.buf.clone()).wait();
            }
            Err(why) => {
                self.counters.commands_refused += 1;
                reply_err(&q, &format!("rtd-bridge: {why}"));
            }
        }
        true
    }

    fn serve_stops(&mut self) -> bool {
        let Ok(Some(q)) = self.tether.stop_q.try_recv() else {
            return false;
        };
        let stop = match wire::decode_stop(&payload(&q)) {
            Ok(s) => s,
            Err(e) => {
                self.counters.malformed_stops += 1;
                reply_err(&q, &format!("rtd-bridge: malformed stop: {e}"));
                return true;
            }
        };
        match self.daemon.as_ref().map(|d| d.viewer.send_stop(stop)) {
            Some(Ok(_)) => {
                self.counters.stops += 1;
                let _ = q.reply(q.key_expr().clone(), Vec::<u8>::new()).wait();
            }
            Some(Err(e)) => reply_err(&q, &format!("rtd-bridge: stop not sent: {e}")),
            None => reply_err(
                &q,
                &format!("rtd-bridge: daemon '{}' is not running", self.opts.instance),
            ),
        }
        true
    }

    fn forward_setpoints(&mut self) -> bool {
        let mut any = false;
        for _ in 0..64 {
            let Ok(Some(sample)) = self.tether.setpoints.try_recv() else {
                break;
            };
            any = true;
            let sp = match wire::decode_setpoint(&sample.payload().to_bytes()) {
                Ok(sp) => sp,
                Err(e) => {
                    self.counters.malformed_setpoints += 1;
                    tracing::debug!("malformed setpoint: {e}");
                    continue;
                }
            };
            let Some(d) = self.daemon.as_mut() else {
                self.counters.setpoints_refused += 1;
                continue;
            };
            let period_ns = d.info.period_ns.max(1);
            let max_age_cycles = (self.opts.setpoint_max_age.as_nanos() as u64 / period_ns).max(1);
            if self.latest_seq > sp.sample.answers_seq.saturating_add(max_age_cycles) {
                self.counters.setpoints_stale += 1;
                continue;
            }
            match d.setpoint(sp.remote_id, &sp.sample) {
                Ok(()) => self.counters.setpoints_forwarded += 1,
                Err(why) => {
                    self.counters.setpoints_refused += 1;
                    tracing::debug!("setpoint of remote {:#x} not passed on: {why}", sp.remote_id);
                }
            }
        }
        any
    }
}
