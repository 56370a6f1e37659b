//! The daemon's bus, captured and decoded by a third party: a tap between `rtd` and `joint-sim --protocol
//! cia402` on CAN over UDP (cannelloni's datagrams), which forwards every datagram unchanged both ways and
//! records each frame in it with the time it passed, and a SocketCAN pcap of the record that Wireshark's
//! CANopen dissector (`tshark`) decodes.
//!
//! The tap is the bus: nothing reaches the drive or the daemon except through it, so the record is every
//! frame either side sent, in the order it went. What it does not do: judge the frames (the tests do), or
//! touch the datagrams' sequence numbers (each side's loss counters see what they would see without it).
#![allow(dead_code)] // each test file uses a different subset

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU16, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rtd_can::CanFrame;
use rtd_joint_sim::SimDriveConfig;

/// The drive's node id (joint-sim's first drive).
pub const NODE: u8 = 5;
/// The joint's gear ratio (the paper's).
pub const GEAR: f64 = 80.0;
/// The feedforward's torque constant, N·m/A (the paper's).
pub const KT: f64 = 0.132;
use rtd_can::bus::udp::wire::{self, Record, Records};

/// One frame on the bus: when the tap passed it on (since the tap started), who sent it.
#[derive(Clone, Copy, Debug)]
pub struct Captured {
    /// Time since the tap started.
    pub at: Duration,
    /// Sent by the daemon (else by the drive, or injected by the test: see [`Captured::injected`]).
    pub from_rtd: bool,
    /// Sent by the test through [`Tap::inject`].
    pub injected: bool,
    /// The frame.
    pub frame: CanFrame,
}

/// The tap: `rtd_side` faces the daemon, `sim_side` the drive.
pub struct Tap {
    /// The address the daemon's `remote` is set to.
    pub rtd_side: SocketAddr,
    /// The address joint-sim's `--udp-remote` is set to.
    pub sim_side: SocketAddr,
    sim_socket: UdpSocket,
    sim_addr: SocketAddr,
    start: Instant,
    seq: Arc<AtomicU8>,
    /// A CAN id of the daemon's that the tap does not pass on (0: none), as a lossy cable would.
    drop_id: Arc<AtomicU16>,
    stop: Arc<AtomicBool>,
    frames: Arc<Mutex<Vec<Captured>>>,
    /// Datagrams that did not parse (a malformed datagram is not forwarded).
    pub malformed: Arc<Mutex<u64>>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

/// Runs the calling thread under SCHED_FIFO `priority` if it may (root), so that a loaded machine does not
/// starve the bus (the daemon runs at 50, joint-sim at 40); else it stays at normal priority.
pub fn fifo(priority: u8) {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    if let Ok(value) = ThreadPriorityValue::try_from(priority) {
        let _ = set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(value),
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
        );
    }
}

/// A free loopback address (bound and released: a race with another test is possible, not likely).
pub fn free_addr() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

impl Tap {
    /// A tap between the daemon bound at `rtd_addr` and joint-sim bound at `sim_addr`.
    pub fn start(rtd_addr: SocketAddr, sim_addr: SocketAddr) -> Tap {
        let to_rtd = UdpSocket::bind("127.0.0.1:0").unwrap();
        let to_sim = UdpSocket::bind("127.0.0.1:0").unwrap();
        let start = Instant::now();
        let stop = Arc::new(AtomicBool::new(false));
        let frames = Arc::new(Mutex::new(Vec::new()));
        let malformed = Arc::new(Mutex::new(0));
        let seq = Arc::new(AtomicU8::new(0));
        let drop_id = Arc::new(AtomicU16::new(0));
        let mut threads = vec![];
        for (from_rtd, rx, tx, dest) in [
            (
                true,
                to_rtd.try_clone().unwrap(),
                to_sim.try_clone().unwrap(),
                sim_addr,
            ),
            (
                false,
                to_sim.try_clone().unwrap(),
                to_rtd.try_clone().unwrap(),
                rtd_addr,
            ),
        ] {
            let (stop, frames, malformed, seq, drop_id) = (
                stop.clone(),
                frames.clone(),
                malformed.clone(),
                seq.clone(),
                drop_id.clone(),
            );
            threads.push(std::thread::spawn(move || {
                fifo(45);
                rx.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::Relaxed) {
                    let Ok((n, _)) = rx.recv_from(&mut buf) else {
                        continue;
                    };
                    let at = start.elapsed();
                    let mut datagram = buf[..n].to_vec();
                    match Records::new(&buf[..n]) {
                        Ok((summary, records)) => {
                            if from_rtd {
                                seq.store(summary.header.seq, Ordering::Relaxed);
                            }
                            let drop = if from_rtd {
                                drop_id.load(Ordering::Relaxed)
                            } else {
                                0
                            };
                            let mut f = frames.lock().unwrap();
                            let mut kept = vec![];
                            for r in records {
                                if let Record::Data(frame) = r {
                                    if drop != 0 && frame.id() == drop {
                                        continue;
                                    }
                                    kept.push(frame);
                                    f.push(Captured {
                                        at,
                                        from_rtd,
                                        injected: false,
                                        frame,
                                    });
                                }
                            }
                            if drop != 0 {
                                let mut out = [0u8; 2048];
                                let n = wire::encode_datagram(summary.header.seq, &kept, &mut out).unwrap();
                                datagram = out[..n].to_vec();
                            }
                        }
                        Err(_) => *malformed.lock().unwrap() += 1,
                    }
                    let _ = tx.send_to(&datagram, dest);
                }
            }));
        }
        Tap {
            rtd_side: to_rtd.local_addr().unwrap(),
            sim_side: to_sim.local_addr().unwrap(),
            sim_socket: to_sim,
            sim_addr,
            start,
            seq,
            drop_id,
            stop,
            frames,
            malformed,
            threads,
        }
    }

    /// The tap's clock: time since it started (the [`Captured::at`] scale).
    pub fn now(&self) -> Duration {
        self.start.elapsed()
    }

    /// From now on, frames of the daemon's with CAN id `id` do not reach the drive (0: all do again).
    pub fn drop_from_rtd(&self, id: u16) {
        self.drop_id.store(id, Ordering::Relaxed);
    }

    /// The frames so far.
    pub fn frames(&self) -> Vec<Captured> {
        self.frames.lock().unwrap().clone()
    }

    /// Sends `frames` to the drive as a master would (after the daemon is gone), recorded as injected.
    pub fn inject(&self, frames: &[CanFrame]) {
        let seq = self.seq.fetch_add(1, Ordering::Relaxed).wrapping_add(1);
        let mut out = [0u8; 256];
        let n = wire::encode_datagram(seq, frames, &mut out).unwrap();
        let at = self.start.elapsed();
        {
            let mut f = self.frames.lock().unwrap();
            for frame in frames {
                f.push(Captured {
                    at,
                    from_rtd: false,
                    injected: true,
                    frame: *frame,
                });
            }
        }
        self.sim_socket.send_to(&out[..n], self.sim_addr).unwrap();
    }

    /// Stops forwarding; the frames stay.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for Tap {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The joint-sim child, killed on drop.
pub struct Sim(pub std::process::Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The daemon's configuration: one CST joint (the paper's wrist, K_r alone) on drive node [`NODE`] over CAN over
/// UDP, bound at `bind`, sending to `remote` (the tap), at `period_us`, the drive's heartbeat every `heartbeat_ms`.
pub fn config(bind: SocketAddr, remote: SocketAddr, period_us: u32, heartbeat_ms: u16) -> String {
    let d = SimDriveConfig::default();
    format!(
        r#"period_us = {period_us}
rx_window_us = 1000

[rt]
strictness = "warn"

[[bus]]
name = "udp0"
transport = {{ kind = "udp", bind = "{bind}", remote = "{remote}", batching = "until-flush" }}

[[joint]]
name = "wrist"
bus = "udp0"
gear_ratio = {GEAR}
feedback_timeout_ms = 50.0
drive = {{ kind = "cia402", node = {NODE}, mode = "cst", counts_per_turn = {cpt}, rated_torque_nm = {rated}, heartbeat_ms = {heartbeat_ms}, pdo_miss_cycles = 5 }}

[joint.limits]
position_min_rad = -10.0
position_max_rad = 10.0
max_velocity_rad_s = 8.0
max_acceleration_rad_s2 = 200.0
max_current_a = 10.0

[joint.following_error]
floor_rad = 0.05
per_speed_s = 0.1

[joint.feedforward]
enabled = true
inertia_kgm2 = 9.6e-6
torque_constant_nm_per_a = {KT}
viscous_damping_nms_per_rad = 2e-5
oil_damping_nms_per_rad = 0.0

# K_r alone: the paper's loop. (With the disturbance observer at its default 800 rad/s, above 1/period at
# 500 Hz, one run in four lost the move to a following error over UDP: not this test's subject.)
[joint.observer]
enabled = false
"#,
        cpt = d.increments_per_motor_rev,
        rated = f64::from(d.rated_torque_mnm) / 1000.0,
    )
}

/// `joint-sim --protocol cia402` (drive node 5) bound at `bind`, sending to `remote` (the tap), under SCHED_FIFO 40
/// (below the daemon's 50) when chrt may (root), so that a loaded machine does not starve the drive past the
/// receive window; else at normal priority.
pub fn spawn_joint_sim(bind: SocketAddr, remote: SocketAddr) -> Sim {
    let binary = crate::daemon_support::joint_sim_binary();
    let fifo = std::process::Command::new("chrt")
        .args(["-f", "40", "true"])
        .status()
        .is_ok_and(|s| s.success());
    let mut cmd = if fifo {
        let mut c = std::process::Command::new("chrt");
        c.args(["-f", "40"]).arg(binary);
        c
    } else {
        std::process::Command::new(binary)
    };
    let child = cmd
        .args(["--protocol", "cia402", "--udp-bind", &bind.to_string()])
        .args(["--udp-remote", &remote.to_string()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    Sim(child)
}

/// Writes `frames` as a pcap, LINKTYPE_CAN_SOCKETCAN (227): one 16-byte SocketCAN frame per packet, stamped
/// with the time the tap passed it.
pub fn write_pcap(path: &Path, frames: &[Captured]) {
    let mut pcap = vec![];
    for w in [
        0xa1b2_c3d4u32.to_le_bytes().to_vec(),
        vec![2, 0, 4, 0],
        vec![0; 8],
        65535u32.to_le_bytes().to_vec(),
        227u32.to_le_bytes().to_vec(),
    ] {
        pcap.extend(w);
    }
    for c in frames {
        let f = c.frame;
        let mut pkt = u32::from(f.id()).to_be_bytes().to_vec();
        pkt.extend([f.len() as u8, 0, 0, 0]);
        pkt.extend(f.raw_data());
        let us = u64::try_from(c.at.as_micros()).unwrap();
        let (sec, usec) = (u32::try_from(us / 1_000_000).unwrap(), (us % 1_000_000) as u32);
        for v in [sec, usec, 16, 16] {
            pcap.extend(v.to_le_bytes());
        }
        pcap.extend(pkt);
    }
    std::fs::write(path, pcap).unwrap();
}

/// One frame as tshark's CANopen dissector decoded it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Decoded {
    /// CANopen function code (0 NMT, 1 SYNC/EMCY, 3..=10 PDOs, 11 SDO tx, 12 SDO rx, 14 NMT error control).
    pub function: u8,
    /// The node id of the COB-ID (0 for NMT and SYNC).
    pub node: u8,
    /// NMT: the command specifier and the target node.
    pub nmt: Option<(u8, u8)>,
    /// Heartbeat: the state byte.
    pub state: Option<u8>,
    /// SDO: index and subindex.
    pub sdo: Option<(u16, u8)>,
    /// EMCY: error code and register.
    pub emcy: Option<(u16, u8)>,
    /// PDO: the data bytes, hex.
    pub pdo: Option<String>,
    /// Wireshark flagged the packet: malformed, or an expert item of warning or error severity.
    pub flagged: Option<String>,
}

/// Runs tshark's CANopen dissector over the pcap at `path`: one [`Decoded`] per packet, in order.
///
/// # Panics
/// If tshark fails.
pub fn tshark(path: &Path) -> Vec<Decoded> {
    let fields = [
        "canopen.function_code",
        "canopen.node_id",
        "canopen.nmt_ctrl.cd",
        "canopen.nmt_ctrl.node_id",
        "canopen.nmt_guard.state",
        "canopen.sdo.main_idx",
        "canopen.sdo.sub_idx",
        "canopen.em.err_code",
        "canopen.em.err_reg",
        "canopen.pdo.data.bytes",
        "_ws.malformed",
        "_ws.expert.severity",
        "_ws.expert.message",
    ];
    let mut cmd = std::process::Command::new("tshark");
    cmd.arg("-r").arg(path).args([
        "-d",
        "can.subdissector,canopen",
        "-T",
        "fields",
        "-E",
        "separator=|",
        "-E",
        "occurrence=f",
    ]);
    for f in fields {
        cmd.args(["-e", f]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "tshark: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split('|').collect();
            let s = |i: usize| c.get(i).copied().unwrap_or("");
            let hex = |i: usize| u32::from_str_radix(s(i).trim_start_matches("0x"), 16).ok();
            let dec = |i: usize| s(i).parse::<u32>().ok().or_else(|| hex(i));
            // Expert severities: 0x00400000 warning, 0x00800000 error (comment, chat and note are not flags).
            let severe = dec(11).is_some_and(|v| v >= 0x0040_0000);
            let flagged = (!s(10).is_empty() || severe).then(|| format!("{} {} {}", s(10), s(11), s(12)));
            Decoded {
                function: u8::try_from(hex(0).unwrap_or(0xFF)).unwrap_or(0xFF),
                node: u8::try_from(hex(1).unwrap_or(0xFF)).unwrap_or(0xFF),
                nmt: hex(2).map(|cd| (cd as u8, hex(3).unwrap_or(0) as u8)),
                state: hex(4).map(|v| v as u8),
                sdo: hex(5).map(|i| (i as u16, hex(6).unwrap_or(0) as u8)),
                emcy: hex(7).map(|e| (e as u16, hex(8).unwrap_or(0) as u8)),
                pdo: (!s(9).is_empty()).then(|| s(9).replace(':', "")),
                flagged,
            }
        })
        .collect()
}

/// Whether tshark is installed; under CI its absence is a failure, else the test skips.
pub fn have_tshark(test: &str) -> bool {
    if std::process::Command::new("tshark")
        .arg("--version")
        .output()
        .is_ok()
    {
        return true;
    }
    rtd_test_support::skip(test, "tshark is not installed (apt-get install tshark)");
    false
}

/// Median and 99th percentile of `xs` (sorted here), nearest rank.
pub fn median_p99(xs: &mut [f64]) -> (f64, f64) {
    xs.sort_by(f64::total_cmp);
    let at = |q: f64| xs[((q * xs.len() as f64).ceil() as usize).clamp(1, xs.len()) - 1];
    (at(0.5), at(0.99))
}
