//! The topside peer of `rtd-bench topside`: a child process (`rtd-bench topside-peer`, hidden), started
//! in the topside's network namespace (or beside the vehicle, for loopback), that reads its [`Plan`] as
//! JSON on stdin and prints its [`PeerResult`] as JSON on stdout.
//!
//! It receives the vehicle's state on two paths at once, for the whole run: the bridge's Zenoh stream
//! (`rtd_bridge::Remote::subscribe_state`, what `jog --remote` uses) and the UDP relay's datagrams
//! (the same bytes, `rtd_bridge::wire::encode_state`). Each state's latency is `receive time − (t_ns +
//! busy_ns)` on `CLOCK_MONOTONIC` (one clock for every network namespace of the machine), as in
//! `rtd-bench e2e`; losses are gaps in `bridge_seq` (the relay numbers its datagrams the same way).
//!
//! Then it streams setpoints to the joint, first through the bridge (claim with take-over, the remote
//! setpoint publisher) for `duration`, then through the relay for `duration`: one every
//! [`SETPOINT_PERIOD`] (plus a random offset of up to a period, [`Dither`], so that the wait for the next
//! cycle start, 0 to 1 ms, is spread evenly and the same on both paths), each a position [`STEP`] beside the last (velocity 0, so the daemon's reference
//! in the cycle that applies it is that position, bit for bit), each sent position recorded with its send
//! time. Which cycle applied it is not judged here: the vehicle side reads every state from shared
//! memory and names the first cycle whose reference equals the position (see `super::applied`).
//!
//! What it does not do: start anything on the vehicle, or compute statistics (the parent does).

use std::io::Read as _;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use rtd::rt::monotonic_now;
use rtd_bridge::wire::{self, RemoteSetpoint, TetherState};
use rtd_bridge::{Remote, ZenohOpts};
use rtd_ipc_types::{JointCommand, JointMode, JointSetpoint, SetpointSample};
use serde::{Deserialize, Serialize};

/// States each path receives first and does not count (connection set-up, queued history).
const WARMUP: u64 = 20;
/// How long the peer waits for the bridge and the relay to deliver their first state.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(20);
/// One setpoint every this long (a tenth of the state rate: each is applied before the next is sent).
pub const SETPOINT_PERIOD: Duration = Duration::from_millis(10);
/// The send times' dither: one control period of `rtd --sim` (1 ms).
const DITHER: Duration = Duration::from_millis(1);
/// The distance between successive setpoints, rad: small enough for any joint to follow, and far above
/// an f64's resolution at a few rad.
pub const STEP: f64 = 1e-6;
/// The stream timeout the setpoints ask for, ms.
const STREAM_TIMEOUT_MS: u32 = 500;
/// The remote id of the UDP path's samples (the relay's own daemon client holds the stream).
const UDP_REMOTE_ID: u64 = 0x0bad_cafe;
/// How long a receiver waits for a state before it looks at its stop flag.
const POLL: Duration = Duration::from_millis(20);
/// The datagram that asks the relay to claim the joint's stream (before the first setpoint, and again after
/// a fault was cleared).
pub const CLAIM: &[u8] = b"claim";
/// How long the receivers keep listening after the last setpoint.
const DRAIN: Duration = Duration::from_millis(200);

/// What the parent tells the peer.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Plan {
    /// The daemon instance (the bridge's key space).
    pub instance: String,
    /// The bridge's Zenoh endpoint, e.g. `tcp/10.211.0.1:7447`.
    pub endpoint: String,
    /// Where the peer's UDP socket binds (port 0: any).
    pub udp_bind: SocketAddr,
    /// The relay's UDP address.
    pub relay: SocketAddr,
    /// The streamed joint.
    pub joint: u16,
    /// Seconds each setpoint side streams (the state paths run for both).
    pub duration_s: f64,
}

/// What one path (bridge or UDP) measured.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PathResult {
    /// State latencies, ns (after the warm-up).
    pub state_ns: Vec<u64>,
    /// States lost (`bridge_seq` gaps).
    pub state_lost: u64,
    /// Seconds over which states were received (first to last counted one).
    pub state_span_s: f64,
    /// Each setpoint sent: (position's bits, send time ns).
    pub sent: Vec<(u64, u64)>,
    /// Times the joint was found faulted and was cleared and enabled again while this side streamed.
    pub recoveries: u64,
    /// Every fault bit the joint showed in this path's states.
    pub faults: u32,
    /// Why this path has no figures, if it failed.
    pub error: Option<String>,
}

/// The bridge's own counters at the end of the run (`rtd/<instance>/bridge/stats`), the ones that say
/// where a state or setpoint of the bridge path went.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BridgeSeen {
    /// States it received from the daemon.
    pub states_in: u64,
    /// States it published.
    pub states_published: u64,
    /// Setpoints it passed to the daemon.
    pub setpoints_forwarded: u64,
    /// Setpoints it dropped as answering a state too old.
    pub setpoints_stale: u64,
    /// Setpoints it could not pass on.
    pub setpoints_refused: u64,
}

/// The peer's answer.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PeerResult {
    /// Through rtd-bridge (Zenoh).
    pub bridge: PathResult,
    /// Through the plain UDP relay.
    pub udp: PathResult,
    /// The bridge's counters, if one came.
    pub bridge_counters: Option<BridgeSeen>,
}

/// `rtd-bench topside-peer`: reads a [`Plan`] on stdin, measures, prints the [`PeerResult`] on stdout.
///
/// # Errors
/// A plan that does not parse; stdout closed.
pub fn serve_stdin() -> anyhow::Result<()> {
    let mut text = String::new();
    std::io::stdin().read_to_string(&mut text)?;
    let plan: Plan = serde_json::from_str(&text).context("topside-peer: the plan on stdin")?;
    let result = run(&plan);
    rtd_cli_support::outln!("{}", serde_json::to_string(&result)?)?;
    Ok(())
}

/// A state path's receiving end.
trait StateIn: Send {
    /// The next state, waiting up to `timeout`.
    fn recv(&mut self, timeout: Duration) -> anyhow::Result<Option<TetherState>>;
}

struct ZenohIn(rtd_bridge::RemoteStream<TetherState>);

impl StateIn for ZenohIn {
    fn recv(&mut self, timeout: Duration) -> anyhow::Result<Option<TetherState>> {
        Ok(self.0.recv_timeout(timeout))
    }
}

struct UdpIn {
    socket: UdpSocket,
    buf: Vec<u8>,
}

impl StateIn for UdpIn {
    /// Waits up to the socket's read timeout (set once, [`POLL`]).
    fn recv(&mut self, _timeout: Duration) -> anyhow::Result<Option<TetherState>> {
        match self.socket.recv(&mut self.buf) {
            Ok(n) => Ok(wire::decode_state(&self.buf[..n]).ok()),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(anyhow!("udp recv: {e}")),
        }
    }
}

/// What a receiver shares with the sender: the newest seq, the joint's reference in it, and whether the
/// joint is faulted or not enabled (the machine's RT stalls can trip the simulated board's watchdog).
#[derive(Default)]
struct Latest {
    seq: AtomicU64,
    setpoint_bits: AtomicU64,
    got: AtomicBool,
    down: AtomicBool,
    faults: AtomicU64,
}

/// Receives states until `stop`, then [`DRAIN`] more; returns (latencies, lost, span s).
fn receive(
    mut rx: impl StateIn,
    joint: u16,
    latest: &Latest,
    stop: &AtomicBool,
) -> anyhow::Result<(Vec<u64>, u64, f64)> {
    let (mut lat, mut lost, mut n) = (Vec::with_capacity(1 << 16), 0u64, 0u64);
    let (mut last, mut first_t, mut last_t) = (None::<u64>, None::<u64>, 0u64);
    let mut stop_at = None::<Instant>;
    loop {
        if stop.load(Ordering::Acquire)
            && *stop_at.get_or_insert_with(|| Instant::now() + DRAIN) < Instant::now()
        {
            break;
        }
        let Some(s) = rx.recv(POLL)? else { continue };
        let now = monotonic_now();
        let sample = &s.sample;
        n += 1;
        if n > WARMUP {
            lat.push(now.saturating_sub(sample.t_ns.saturating_add(sample.busy_ns)));
            if let Some(prev) = last {
                lost += s.bridge_seq.saturating_sub(prev + 1);
            }
            first_t.get_or_insert(sample.t_ns);
            last_t = sample.t_ns;
        }
        last = Some(s.bridge_seq);
        if let Some(j) = sample.joints().get(usize::from(joint)) {
            latest
                .setpoint_bits
                .store(j.setpoint_position_rad.to_bits(), Ordering::Release);
            let down = !j.faults.is_empty() || j.mode() != Ok(JointMode::Enabled);
            latest.down.store(down, Ordering::Release);
            latest
                .faults
                .fetch_or(u64::from(j.faults.bits()), Ordering::AcqRel);
        }
        latest.seq.store(sample.seq, Ordering::Release);
        latest.got.store(true, Ordering::Release);
    }
    let span = first_t.map_or(0.0, |f| last_t.saturating_sub(f) as f64 / 1e9);
    Ok((lat, lost, span))
}

/// The setpoints of one side: one every [`SETPOINT_PERIOD`] for `duration`, each [`STEP`] beside the
/// last; `send` puts one on the wire. While the joint is down (a fault), nothing is sent: `recover`
/// clears and enables it and claims the stream again, and the positions go on from its reference.
/// Returns (position bits, send time) per sample sent, and the recoveries.
fn stream(
    plan: &Plan,
    k: &mut u64,
    latest: &Latest,
    mut recover: impl FnMut() -> anyhow::Result<()>,
    mut send: impl FnMut(&SetpointSample) -> anyhow::Result<()>,
) -> anyhow::Result<(Vec<(u64, u64)>, u64)> {
    let mut recoveries = 0;
    let mut base = f64::from_bits(latest.setpoint_bits.load(Ordering::Acquire)) - STEP * (*k as f64);
    let duration = Duration::from_secs_f64(plan.duration_s);
    let mut sent =
        Vec::with_capacity((duration.as_millis() / SETPOINT_PERIOD.as_millis().max(1)) as usize + 8);
    let end = Instant::now() + duration;
    let mut next = Instant::now();
    let mut dither = Dither::new();
    while next < end {
        std::thread::sleep((next + dither.next()).saturating_duration_since(Instant::now()));
        next += SETPOINT_PERIOD;
        if latest.down.load(Ordering::Acquire) {
            recover()?;
            recoveries += 1;
            base = f64::from_bits(latest.setpoint_bits.load(Ordering::Acquire)) - STEP * (*k as f64);
            next = Instant::now() + SETPOINT_PERIOD;
            continue;
        }
        *k += 1;
        let position = base + STEP * (*k as f64);
        let mut s = SetpointSample::new(0, latest.seq.load(Ordering::Acquire));
        s.timeout_ms = STREAM_TIMEOUT_MS;
        s.joint_mask = 1 << plan.joint;
        s.joints[usize::from(plan.joint)] = JointSetpoint {
            position_rad: position,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: f64::NAN,
            torque_ff_nm: f64::NAN,
        };
        let t = monotonic_now();
        send(&s)?;
        sent.push((position.to_bits(), t));
    }
    Ok((sent, recoveries))
}

/// A send-time offset, uniform in [0, [`DITHER`]): setpoints sent at a fixed phase of the daemon's
/// cycle would all wait the same time for the next cycle start, and the figures would show that phase
/// instead of the path. A xorshift (the bench needs no cryptographic randomness).
struct Dither(u64);

impl Dither {
    fn new() -> Self {
        Self(monotonic_now() | 1)
    }

    fn next(&mut self) -> Duration {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        Duration::from_nanos(self.0 % DITHER.as_nanos() as u64)
    }
}

/// Clears the joint's faults and enables it through the bridge (the operator's part, not measured), then
/// waits until the states show it up again; `claim` then claims the stream again.
fn recover(
    remote: &Remote,
    plan: &Plan,
    latest: &Latest,
    claim: &mut dyn FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let until = Instant::now() + CONNECT_TIMEOUT;
    while latest.down.load(Ordering::Acquire) {
        if Instant::now() > until {
            bail!(
                "the joint stayed faulted (faults {:#x})",
                latest.faults.load(Ordering::Acquire)
            );
        }
        for cmd in [JointCommand::clear_faults(), JointCommand::enable()] {
            let _ = remote.command(plan.joint, cmd, Duration::from_secs(1))?;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    claim()
}

fn wait_first(latest: &[(&str, &Latest)]) -> anyhow::Result<()> {
    let until = Instant::now() + CONNECT_TIMEOUT;
    while let Some((name, _)) = latest.iter().find(|(_, l)| !l.got.load(Ordering::Acquire)) {
        if Instant::now() > until {
            bail!("no state through the {name} within {CONNECT_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// Runs the plan; a path that fails carries its error.
fn run(plan: &Plan) -> PeerResult {
    let mut out = PeerResult::default();
    if let Err(e) = run_into(plan, &mut out) {
        let msg = format!("{e:#}");
        for p in [&mut out.bridge, &mut out.udp] {
            p.error.get_or_insert_with(|| msg.clone());
        }
    }
    out
}

fn run_into(plan: &Plan, out: &mut PeerResult) -> anyhow::Result<()> {
    let opts = ZenohOpts {
        config: None,
        listen: Vec::new(),
        connect: vec![plan.endpoint.clone()],
    };
    let remote = Remote::open(&opts, &plan.instance)?;
    // A bridge still connecting to the daemon can leave the first queries unanswered past their timeout;
    // Zenoh then replies "Timeout", which `Remote::info` returns at once: ask again until the bound.
    let until = Instant::now() + CONNECT_TIMEOUT;
    loop {
        match remote.info(Duration::from_secs(2)) {
            Ok(_) => break,
            Err(e) if Instant::now() > until => {
                return Err(anyhow!("the bridge at {} did not answer: {e}", plan.endpoint));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
    let zin = ZenohIn(remote.subscribe_state()?);
    let bridge_stats = remote.subscribe_bridge_stats()?;
    let socket = UdpSocket::bind(plan.udp_bind).with_context(|| format!("udp bind {}", plan.udp_bind))?;
    socket.connect(plan.relay)?;
    let rx_socket = socket.try_clone()?;
    rx_socket.set_read_timeout(Some(POLL))?;
    let uin = UdpIn {
        socket: rx_socket,
        buf: vec![0; 65536],
    };
    let (zl, ul, stop) = (Latest::default(), Latest::default(), AtomicBool::new(false));
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let zrx = scope.spawn(|| receive(zin, plan.joint, &zl, &stop));
        let urx = scope.spawn(|| receive(uin, plan.joint, &ul, &stop));
        let streamed = (|| -> anyhow::Result<()> {
            // The relay learns where to send from the first datagram it gets.
            let until = Instant::now() + CONNECT_TIMEOUT;
            while !ul.got.load(Ordering::Acquire) && Instant::now() < until {
                socket.send(b"hello")?;
                std::thread::sleep(Duration::from_millis(50));
            }
            wait_first(&[("bridge", &zl), ("UDP relay", &ul)])?;
            let mut k = 0;
            let mut publisher = remote.setpoint_publisher()?;
            // Zenoh declares the publisher asynchronously; its first puts could otherwise go nowhere. The
            // claim comes after: an idle claim lapses after the joint's stream timeout (100 ms in --sim).
            std::thread::sleep(Duration::from_millis(300));
            let mut claim = || -> anyhow::Result<()> {
                let reply = remote.claim_stream(plan.joint, true, Duration::from_secs(2))?;
                reply
                    .outcome()
                    .map_err(|why| anyhow!("the bridge's stream claim was refused: {why:?}"))?;
                Ok(())
            };
            recover(&remote, plan, &zl, &mut claim)?;
            (out.bridge.sent, out.bridge.recoveries) = stream(
                plan,
                &mut k,
                &zl,
                || recover(&remote, plan, &zl, &mut claim),
                |s| Ok(publisher.publish(s)?),
            )?;
            let _ = remote.release_stream(plan.joint, Duration::from_secs(2));
            let mut claim = || -> anyhow::Result<()> {
                socket.send(CLAIM)?;
                // The relay claims on its own thread; give it a cycle or two before the first setpoint.
                std::thread::sleep(Duration::from_millis(20));
                Ok(())
            };
            recover(&remote, plan, &ul, &mut claim)?;
            let mut buf = Vec::new();
            (out.udp.sent, out.udp.recoveries) = stream(
                plan,
                &mut k,
                &ul,
                || recover(&remote, plan, &ul, &mut claim),
                |s| {
                    wire::encode_setpoint(
                        &RemoteSetpoint {
                            remote_id: UDP_REMOTE_ID,
                            sample: *s,
                        },
                        &mut buf,
                    );
                    socket.send(&buf)?;
                    Ok(())
                },
            )?;
            Ok(())
        })();
        stop.store(true, Ordering::Release);
        // The bridge publishes its counters every 500 ms: the first after the receivers' drain is recent.
        let _ = bridge_stats.latest();
        out.bridge_counters = bridge_stats
            .recv_timeout(Duration::from_secs(2))
            .map(|c| BridgeSeen {
                states_in: c.states_in,
                states_published: c.states_published,
                setpoints_forwarded: c.setpoints_forwarded,
                setpoints_stale: c.setpoints_stale,
                setpoints_refused: c.setpoints_refused,
            });
        out.bridge.faults = zl.faults.load(Ordering::Acquire) as u32;
        out.udp.faults = ul.faults.load(Ordering::Acquire) as u32;
        for (rx, p) in [(zrx, &mut out.bridge), (urx, &mut out.udp)] {
            match rx
                .join()
                .map_err(|_| anyhow!("a receiver panicked"))
                .and_then(|r| r)
            {
                Ok((lat, lost, span)) => {
                    p.state_ns = lat;
                    p.state_lost = lost;
                    p.state_span_s = span;
                }
                Err(e) => p.error = Some(format!("{e:#}")),
            }
        }
        streamed
    })
}

/// For the parent: the peer's plan as the JSON its stdin takes.
///
/// # Errors
/// Never in practice (serde_json of plain fields).
pub fn plan_json(plan: &Plan) -> anyhow::Result<String> {
    Ok(serde_json::to_string(plan)?)
}

/// For the parent: the peer's answer from its stdout.
///
/// # Errors
/// Not a [`PeerResult`].
pub fn parse_result(stdout: &[u8]) -> anyhow::Result<PeerResult> {
    serde_json::from_slice(stdout).context("the topside peer's answer")
}
