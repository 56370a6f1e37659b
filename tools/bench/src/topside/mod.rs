//! `rtd-bench topside`: rtd-bridge's two paths across a network, beside the plain UDP socket a user would
//! hand-roll, in the same run, as ratios.
//!
//! Starts `rtd --sim` (a unique instance, its homing file in a temporary directory), enables and homes
//! its joint, then for each placement ([`PLACEMENTS`]: loopback; two network namespaces joined by a veth
//! pair, [`netns`]; a tether shaped by `tc netem` when the kernel has it) starts on the vehicle side
//! `rtd-bridge` (a process, `ip netns exec` into the vehicle namespace), the UDP relay ([`relay`], a
//! thread that enters the vehicle namespace) and the applied-cycle log ([`applied`], shared memory), and
//! on the topside the peer ([`peer`], a child process in the topside namespace) that measures:
//! - **state, vehicle → topside**: receive time − (`t_ns` + `busy_ns`) of each state, both paths at once
//!   for the whole run (the definition of `rtd-bench e2e`'s state path); loss = `bridge_seq` gaps;
//! - **setpoint, topside → applied cycle**: the applying cycle's `t_ns` − the send time, the bridge path
//!   and then the UDP path streaming to the joint (one holds a joint's stream at a time).
//!
//! Each row holds the UDP baseline and the bridge with its ratio per percentile. A placement that cannot
//! run (no root for the namespaces, no `sch_netem` for the tether) says why in the report instead.
//!
//! What it does not do: judge the figures (no thresholds), or shape a tether in user space (an honest
//! stand-in for netem would be a second measurement of something else).

pub mod netns;
pub mod peer;
pub mod relay;

use std::fmt::Write as _;
use std::io::Write as _;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use serde::Serialize;

use crate::e2e::{Compared, Daemon, Side, SideResult, applied, locate};
use crate::hist::{Samples, ratios};
use netns::{Netns, TOPSIDE_IP, VEHICLE_IP};

/// The streamed joint (`rtd --sim` has one).
const JOINT: u16 = 0;
/// The tether conditions of the third placement (issue 15's example): 10 Mbit/s, 5 ms, 1 % loss.
pub const TETHER_NETEM: [&str; 6] = ["rate", "10mbit", "delay", "5ms", "loss", "1%"];
/// The bridge's Zenoh port in the namespaces.
const ZENOH_PORT: u16 = 7447;
/// The relay's UDP port in the namespaces.
const RELAY_PORT: u16 = 7448;
/// How long the bridge may take to stop after SIGINT.
const STOP_TIMEOUT: Duration = Duration::from_secs(5);

/// Where the two sides run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Placement {
    /// Everything in this network namespace, over `127.0.0.1`.
    Loopback,
    /// Vehicle and topside namespaces, a veth pair between them.
    Netns,
    /// As `Netns`, with [`TETHER_NETEM`] on both veth ends.
    Tether,
}

/// The placements, in report order.
pub const PLACEMENTS: [Placement; 3] = [Placement::Loopback, Placement::Netns, Placement::Tether];

impl Placement {
    fn label(self) -> String {
        match self {
            Self::Loopback => "loopback (127.0.0.1)".to_owned(),
            Self::Netns => format!("two network namespaces, veth ({VEHICLE_IP} → {TOPSIDE_IP})"),
            Self::Tether => format!("veth with tc netem {}", TETHER_NETEM.join(" ")),
        }
    }
}

/// One path in one placement: the UDP baseline and the bridge.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The path.
    pub path: String,
    /// The plain UDP relay (the baseline).
    pub udp: Side,
    /// rtd-bridge, with its ratios to the baseline.
    pub bridge: Compared,
    /// States per second received (state path), UDP then bridge.
    pub rate_hz: Option<(f64, f64)>,
    /// Setpoints whose applying cycle could not be told exactly (the log missed the cycle before), UDP
    /// then bridge; left out of the figures.
    pub inexact: Option<(u64, u64)>,
}

/// One placement's rows, or why it was not measured.
#[derive(Clone, Debug, Serialize)]
pub struct PlacementReport {
    /// Which.
    pub placement: Placement,
    /// Its description.
    pub label: String,
    /// The rows (empty when not measured).
    pub rows: Vec<Row>,
    /// Why it was not measured, or what failed.
    pub error: Option<String>,
    /// The daemon's setpoint counters of the joint over the placement (both setpoint sides).
    pub daemon: Option<applied::SetpointCounters>,
    /// Every fault bit the joint showed meanwhile (0: none).
    pub faults: u32,
    /// Times the peer found the joint faulted and cleared and enabled it again before streaming on.
    pub recoveries: u64,
    /// The bridge's own counters at the end.
    pub bridge_counters: Option<peer::BridgeSeen>,
    /// Setpoints sent through the bridge (to set beside its counters).
    pub bridge_setpoints_sent: u64,
}

/// The topside measurement's result.
#[derive(Clone, Debug, Serialize)]
pub struct TopsideReport {
    /// The daemon binary.
    pub rtd: PathBuf,
    /// The bridge binary.
    pub bridge: PathBuf,
    /// The instance.
    pub instance: String,
    /// Seconds each setpoint side streamed (the state paths ran for both).
    pub duration_s: f64,
    /// Milliseconds between setpoints.
    pub setpoint_period_ms: u64,
    /// The placements.
    pub placements: Vec<PlacementReport>,
}

/// `rtd-bridge` beside the daemon binary, or `RTD_BRIDGE_BIN`.
fn bridge_binary(rtd: &Path) -> anyhow::Result<PathBuf> {
    if let Some(p) = std::env::var_os("RTD_BRIDGE_BIN") {
        return Ok(PathBuf::from(p));
    }
    let p = rtd.with_file_name("rtd-bridge");
    if p.is_file() {
        Ok(p)
    } else {
        Err(anyhow!(
            "no rtd-bridge beside {}: build it (`cargo build --release -p rtd-bridge`) or set RTD_BRIDGE_BIN",
            rtd.display()
        ))
    }
}

/// A child process stopped with SIGINT (SIGKILL after [`STOP_TIMEOUT`]) on drop.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(pid) = i32::try_from(self.0.id()) {
            let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGINT);
        }
        let until = Instant::now() + STOP_TIMEOUT;
        while Instant::now() < until {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the daemon and measures every placement of [`PLACEMENTS`].
///
/// # Errors
/// The binaries could not be found, or the daemon could not be started or prepared (a placement that
/// fails is reported in its entry instead).
pub fn measure(rtd: Option<&Path>, duration: Duration) -> anyhow::Result<TopsideReport> {
    let rtd = locate(rtd)?;
    let bridge = bridge_binary(&rtd)?;
    let instance = format!("bench-topside-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("rtd-bench-{instance}"));
    std::fs::create_dir_all(&dir)?;
    let state_file = dir.join("homing.toml");
    let result = (|| -> anyhow::Result<Vec<PlacementReport>> {
        eprintln!(
            "rtd-bench: topside: starting {} --sim --instance {instance}…",
            rtd.display()
        );
        let daemon = Daemon::start_with(
            &rtd,
            &instance,
            &["--state-file".as_ref(), state_file.as_os_str()],
        )?;
        let mut placements = Vec::new();
        for p in PLACEMENTS {
            eprintln!("rtd-bench: topside: {}…", p.label());
            daemon.prepare(JOINT, placements.is_empty())?;
            let mut report = PlacementReport {
                placement: p,
                label: p.label(),
                rows: Vec::new(),
                error: None,
                daemon: None,
                faults: 0,
                recoveries: 0,
                bridge_counters: None,
                bridge_setpoints_sent: 0,
            };
            match placement(p, &daemon, &bridge, &dir, duration) {
                Ok((rows, c, peer)) => {
                    report.rows = rows;
                    report.daemon = Some(c);
                    report.faults = peer.bridge.faults | peer.udp.faults;
                    report.recoveries = peer.bridge.recoveries + peer.udp.recoveries;
                    report.bridge_counters = peer.bridge_counters;
                    report.bridge_setpoints_sent = peer.bridge_sent;
                }
                Err(e) => report.error = Some(format!("{e:#}")),
            }
            placements.push(report);
        }
        Ok(placements)
    })();
    let _ = std::fs::remove_dir_all(&dir);
    Ok(TopsideReport {
        rtd,
        bridge,
        instance,
        duration_s: duration.as_secs_f64(),
        setpoint_period_ms: u64::try_from(peer::SETPOINT_PERIOD.as_millis())?,
        placements: result?,
    })
}

/// What a placement keeps of the peer's answer besides the rows.
struct PeerSummary {
    bridge_sent: u64,
    bridge_counters: Option<peer::BridgeSeen>,
    bridge: Faulted,
    udp: Faulted,
}

/// A path's recoveries and fault bits.
struct Faulted {
    recoveries: u64,
    faults: u32,
}

/// A free TCP port on loopback (bound and let go: another process could take it meanwhile, which the
/// bridge's start would then report).
fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

fn placement(
    p: Placement,
    daemon: &Daemon,
    bridge: &Path,
    dir: &Path,
    duration: Duration,
) -> anyhow::Result<(Vec<Row>, applied::SetpointCounters, PeerSummary)> {
    // Field order is drop order: the processes and the relay before the namespaces.
    let ns = match p {
        Placement::Loopback => None,
        Placement::Netns | Placement::Tether => Some(Netns::create()?),
    };
    if let (Placement::Tether, Some(ns)) = (p, &ns) {
        ns.netem(&TETHER_NETEM)
            .map_err(|e| e.context("this kernel has no sch_netem (it needs CONFIG_NET_SCH_NETEM=y or m)"))?;
    }
    let (vehicle_ip, topside_ip, port) = match &ns {
        None => ("127.0.0.1", "127.0.0.1", free_port()?),
        Some(_) => (VEHICLE_IP, TOPSIDE_IP, ZENOH_PORT),
    };
    let endpoint = format!("tcp/{vehicle_ip}:{port}");
    let instance = daemon.config.instance().to_owned();
    let in_vehicle = |prog: &Path| match &ns {
        Some(ns) => Netns::exec(&ns.vehicle, prog),
        None => Command::new(prog),
    };
    let bridge_log = dir.join("bridge.log");
    let _bridge = Proc(
        in_vehicle(bridge)
            .args(["--instance", &instance, "--listen", &endpoint])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(&bridge_log)?))
            .spawn()
            .with_context(|| format!("starting {}", bridge.display()))?,
    );
    let relay_port = if ns.is_some() { RELAY_PORT } else { 0 };
    let relay_bind: SocketAddr = format!("{vehicle_ip}:{relay_port}").parse()?;
    let relay = relay::Relay::start(
        &daemon.config,
        JOINT,
        relay_bind,
        ns.as_ref().map(Netns::vehicle_path),
    )?;
    let (log_stop, log) = applied::start(&daemon.config, JOINT);
    let plan = peer::Plan {
        instance,
        endpoint,
        udp_bind: format!("{topside_ip}:0").parse()?,
        relay: relay.addr,
        joint: JOINT,
        duration_s: duration.as_secs_f64(),
    };
    let exe = std::env::current_exe()?;
    let mut cmd = match &ns {
        Some(ns) => Netns::exec(&ns.topside, &exe),
        None => Command::new(&exe),
    };
    let mut child = cmd
        .arg("topside-peer")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("starting the topside peer")?;
    if let Some(mut stdin) = child.stdin.take() {
        stdin.write_all(peer::plan_json(&plan)?.as_bytes())?;
    }
    let out = child.wait_with_output()?;
    log_stop.store(true, std::sync::atomic::Ordering::Release);
    let log = log
        .join()
        .map_err(|_| anyhow!("the applied-cycle log panicked"))?;
    let counters = relay.stop();
    if !out.status.success() {
        anyhow::bail!(
            "the topside peer failed ({}); bridge log: {}",
            out.status,
            std::fs::read_to_string(&bridge_log).unwrap_or_default().trim()
        );
    }
    let result = peer::parse_result(&out.stdout)?;
    let log = log?;
    counters?;
    let rows = rows(&result, &log);
    // The latencies are in the rows; what the report keeps of the rest is small.
    let summary = PeerSummary {
        bridge_sent: result.bridge.sent.len() as u64,
        bridge_counters: result.bridge_counters,
        bridge: Faulted {
            recoveries: result.bridge.recoveries,
            faults: result.bridge.faults,
        },
        udp: Faulted {
            recoveries: result.udp.recoveries,
            faults: result.udp.faults,
        },
    };
    Ok((rows, log.counters, summary))
}

fn samples(v: &[u64]) -> Samples {
    let mut s = Samples::with_capacity(v.len());
    for &x in v {
        s.push(x);
    }
    s
}

fn side(name: &str, error: Option<&String>, lat: &[u64], lost: u64) -> Side {
    Side::from_result(
        name,
        match error {
            Some(e) => Err(anyhow!("{e}")),
            None => Ok(SideResult {
                lat: samples(lat),
                lost,
                sched: None,
            }),
        },
    )
}

fn compared(side: Side, baseline: &Side) -> Compared {
    let ratios = match (&side.latency, &baseline.latency) {
        (Some(a), Some(b)) => ratios(a, b).into_iter().map(|(p, r)| (p.to_owned(), r)).collect(),
        _ => Vec::new(),
    };
    Compared { side, ratios }
}

fn rows(r: &peer::PeerResult, log: &applied::AppliedLog) -> Vec<Row> {
    let rate = |p: &peer::PathResult| {
        if p.state_span_s > 0.0 {
            p.state_ns.len() as f64 / p.state_span_s
        } else {
            0.0
        }
    };
    let udp = side(
        "UDP relay",
        r.udp.error.as_ref(),
        &r.udp.state_ns,
        r.udp.state_lost,
    );
    let bridge = side(
        "rtd-bridge",
        r.bridge.error.as_ref(),
        &r.bridge.state_ns,
        r.bridge.state_lost,
    );
    let state = Row {
        path: "state: cycle end → topside".to_owned(),
        bridge: compared(bridge, &udp),
        udp,
        rate_hz: Some((rate(&r.udp), rate(&r.bridge))),
        inexact: None,
    };
    let (ul, ulost, uinexact) = applied::latencies(log, &r.udp.sent);
    let (bl, blost, binexact) = applied::latencies(log, &r.bridge.sent);
    let udp = side("UDP relay", r.udp.error.as_ref(), &ul, ulost);
    let bridge = side("rtd-bridge", r.bridge.error.as_ref(), &bl, blost);
    let setpoint = Row {
        path: "setpoint: topside send → applying cycle".to_owned(),
        bridge: compared(bridge, &udp),
        udp,
        rate_hz: None,
        inexact: Some((uinexact, binexact)),
    };
    vec![state, setpoint]
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1000.0)
}

/// The markdown of a topside report.
pub fn markdown(o: &mut String, r: &TopsideReport) {
    let _ = writeln!(
        o,
        "## Topside: rtd-bridge (Zenoh) beside a plain UDP relay\n\n`{} --sim --instance {}` with `{}`; \
         each setpoint side streams {} s (one setpoint every {} ms), the state paths run through both. \
         Ratio = rtd-bridge / UDP relay at the same percentile, same run. Lost: state `bridge_seq` gaps; \
         setpoints sent that no cycle applied.\n",
        r.rtd.display(),
        r.instance,
        r.bridge.display(),
        r.duration_s,
        r.setpoint_period_ms
    );
    for p in &r.placements {
        let _ = writeln!(o, "### {}\n", p.label);
        if let Some(e) = &p.error {
            let _ = writeln!(o, "Not measured: {e}\n");
            continue;
        }
        let _ = writeln!(
            o,
            "| path | side | p50 µs | p90 µs | p99 µs | p99.9 µs | max µs | count | lost | rate /s | ratio p50 | ratio p90 | ratio p99 | ratio p99.9 | ratio max |"
        );
        let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for row in &p.rows {
            let (ur, br) = row.rate_hz.map_or((None, None), |(u, b)| (Some(u), Some(b)));
            line(o, &row.path, &row.udp, ur, &[]);
            line(o, "", &row.bridge.side, br, &row.bridge.ratios);
            if let Some((u, b)) = row.inexact.filter(|(u, b)| u + b > 0) {
                let _ = writeln!(
                    o,
                    "| | ({u} UDP and {b} bridge setpoints left out: the log missed the cycle before) | | | | | | | | | | | | | |"
                );
            }
        }
        if let Some(c) = p.daemon {
            let _ = writeln!(
                o,
                "\nThe daemon's setpoint counters of the joint meanwhile: {} applied, {} refused, {} passed over, {} late.",
                c.applied, c.refused, c.superseded, c.late
            );
        }
        if let Some(b) = p.bridge_counters {
            let _ = writeln!(
                o,
                "\nrtd-bridge's counters: {} states in, {} published; of {} setpoints sent through it, {} passed to the daemon, \
                 {} dropped as stale, {} not passed on.",
                b.states_in,
                b.states_published,
                p.bridge_setpoints_sent,
                b.setpoints_forwarded,
                b.setpoints_stale,
                b.setpoints_refused
            );
        }
        if p.faults != 0 {
            let _ = writeln!(
                o,
                "\nThe joint faulted meanwhile ({}: an RT stall of this machine trips the simulated board's watchdog); \
                 the peer cleared and enabled it {} time(s) and streamed on: setpoints sent into the fault count as lost.",
                rtd_ipc_types::FaultBits::from_bits_retain(p.faults),
                p.recoveries
            );
        }
        o.push('\n');
    }
}

fn line(o: &mut String, path: &str, side: &Side, rate: Option<f64>, ratios: &[(String, Option<f64>)]) {
    let _ = write!(o, "| {path} | {} |", side.name);
    match &side.latency {
        Some(s) => {
            for v in [s.p50_ns, s.p90_ns, s.p99_ns, s.p999_ns, s.max_ns] {
                let _ = write!(o, " {} |", us(v));
            }
            let rate = rate.map_or_else(String::new, |r| format!("{r:.0}"));
            let _ = write!(o, " {} | {} | {rate} |", s.count, side.lost);
        }
        None => {
            let _ = write!(
                o,
                " {} | | | | | | | |",
                side.error.as_deref().unwrap_or("no figures")
            );
        }
    }
    for p in ["p50", "p90", "p99", "p99.9", "max"] {
        let v = ratios.iter().find(|(q, _)| q == p).and_then(|(_, r)| *r);
        let _ = write!(
            o,
            " {} |",
            v.map_or_else(|| "–".to_owned(), |x| format!("**{x:.2}×**"))
        );
    }
    o.push('\n');
}
