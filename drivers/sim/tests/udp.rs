//! `joint-sim` as a separate process over CAN-over-UDP (cannelloni format) on 127.0.0.1, driven by an
//! rtd-can `UdpBus` in the test the way the daemon drives it: SYNCs in, decoded replies out, rolling
//! counters advancing, a motor command obeyed, loss injected at start and at run time, and the exit
//! codes for addresses that cannot work.

use rtd_can::bus::udp::{Batching, UdpBus, UdpOptions};
use rtd_can::bus::{BusEvent, CanBus};
use rtd_can::protocol::{self, Message, MotorCommand, MotorState, NodeId};
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const JOINT_SIM: &str = env!("CARGO_BIN_EXE_joint-sim");

/// A free UDP port on 127.0.0.1 (bound, read, released: the OS does not hand it out again at once).
fn free_addr() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

/// A running `joint-sim`, killed on drop.
struct Sim {
    child: Child,
    addr: SocketAddr,
}

impl Sim {
    fn spawn(remote: SocketAddr, extra: &[&str]) -> Sim {
        let addr = free_addr();
        let child = Command::new(JOINT_SIM)
            .args([
                "--udp-bind",
                &addr.to_string(),
                "--udp-remote",
                &remote.to_string(),
            ])
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        Sim { child, addr }
    }

    fn control(&mut self, line: &str) {
        let stdin = self.child.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The controller side: a `UdpBus` on a port of its own, talking to one `joint-sim`.
struct Controller {
    bus: UdpBus,
    sync: u8,
}

impl Controller {
    fn bind() -> (UdpSocket, SocketAddr) {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let addr = sock.local_addr().unwrap();
        (sock, addr)
    }

    fn connect(sock: UdpSocket, sim: SocketAddr, batching: Batching) -> Controller {
        let options = UdpOptions {
            batching,
            ..UdpOptions::default()
        };
        Controller {
            bus: UdpBus::from_socket(sock, sim, options).unwrap(),
            sync: 0,
        }
    }

    /// Sends one SYNC and collects the replies for `window`.
    fn cycle(&mut self, window: Duration) -> Vec<Message> {
        let frame = protocol::Sync { counter: self.sync }.encode();
        self.sync = self.sync.wrapping_add(1);
        // Before joint-sim has bound its port the kernel answers "port unreachable": not an error here.
        let _ = self.bus.send(&frame);
        let _ = self.bus.flush();
        self.collect(window)
    }

    fn collect(&mut self, window: Duration) -> Vec<Message> {
        let end = Instant::now() + window;
        let mut out = Vec::new();
        loop {
            while let Some(ev) = self.bus.try_recv().unwrap() {
                if let BusEvent::Frame(f) = ev {
                    out.push(protocol::decode(&f).expect("joint-sim's frames decode"));
                }
            }
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return out;
            }
            self.bus.wait_rx(left).unwrap();
        }
    }

    /// SYNCs until the simulator answers (it may still be starting).
    fn until_answered(&mut self) {
        let deadline = Instant::now() + Duration::from_secs(20);
        while self.cycle(Duration::from_millis(50)).is_empty() {
            assert!(Instant::now() < deadline, "joint-sim never answered a SYNC");
        }
        // Replies to SYNCs that reached joint-sim while it was starting may still be on their way.
        self.collect(Duration::from_millis(100));
    }
}

fn start(batching: Batching, extra: &[&str]) -> (Sim, Controller) {
    let (sock, addr) = Controller::bind();
    let sim = Sim::spawn(addr, extra);
    let ctl = Controller::connect(sock, sim.addr, batching);
    (sim, ctl)
}

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}

#[test]
fn joint_sim_answers_syncs_over_udp_with_decodable_frames_and_advancing_counters() {
    let (_sim, mut ctl) = start(Batching::PerFrame, &["--udp-batching", "until-flush"]);
    ctl.until_answered();
    let before = ctl.bus.stats();
    let mut resolver_counters = Vec::new();
    let mut status_counters = Vec::new();
    for _ in 0..10 {
        for m in ctl.cycle(Duration::from_millis(30)) {
            match m {
                Message::ResolverSample(n, s) if n == node(1) => resolver_counters.push(s.counter),
                Message::MotorStatus(n, s) if n == node(2) => {
                    assert_eq!(s.state, MotorState::Disabled);
                    status_counters.push(s.counter);
                }
                Message::MotorHealth(n, h) if n == node(2) => assert!((h.vbus_v - 48.0).abs() < 0.1),
                other => panic!("unexpected frame {other:?}"),
            }
        }
    }
    assert_eq!(resolver_counters.len(), 10, "one resolver sample per SYNC");
    assert_eq!(status_counters.len(), 10, "one motor status per SYNC");
    for w in resolver_counters.windows(2).chain(status_counters.windows(2)) {
        assert_eq!(w[1], w[0].wrapping_add(1), "rolling counters advance by one");
    }
    // until-flush: the replies to one SYNC leave as one datagram, in sequence.
    let after = ctl.bus.stats();
    assert_eq!(after.datagrams_received - before.datagrams_received, 10);
    assert!(after.records_received - before.records_received >= 20);
    assert_eq!(after.sequence.lost(), 0);
    assert_eq!(after.malformed, 0);
}

#[test]
fn a_motor_command_over_udp_enables_the_board_and_drives_current() {
    let (_sim, mut ctl) = start(Batching::UntilFlush, &[]);
    ctl.until_answered();
    let mut seen = None;
    for counter in 0..40u8 {
        let cmd = MotorCommand {
            iq_a: 1.0,
            enable: true,
            clear_faults: false,
            watchdog_ms: 200,
            counter,
        };
        ctl.bus.send(&cmd.encode(node(2)).unwrap()).unwrap();
        for m in ctl.cycle(Duration::from_millis(10)) {
            if let Message::MotorStatus(_, s) = m {
                seen = Some(s);
            }
        }
    }
    let s = seen.expect("motor status");
    assert_eq!(s.state, MotorState::Enabled);
    assert!(
        (s.iq_a - 1.0).abs() < 0.05,
        "i_q followed the command: {}",
        s.iq_a
    );
}

/// Frames one joint (default node ids) generates for `n` SYNCs from counter `first` on: resolver
/// sample + motor status, and a health frame on the motor board's slot.
fn frames_generated(first: u8, n: u8) -> usize {
    (0..n)
        .map(|i| 2 + usize::from(protocol::health_due(first.wrapping_add(i), node(2))))
        .sum()
}

#[test]
fn drop_every_loses_every_nth_frame() {
    let (_sim, mut ctl) = start(Batching::PerFrame, &["--drop-every", "3"]);
    ctl.until_answered();
    let first = ctl.sync;
    let mut received = 0;
    for _ in 0..60 {
        received += ctl.cycle(Duration::from_millis(20)).len();
    }
    // The drop counter runs over every frame generated since start, so where the window starts in its
    // phase is unknown: a third of the window's frames are lost, give or take one at each end.
    let generated = frames_generated(first, 60);
    let kept = generated - generated / 3;
    assert!(
        received.abs_diff(kept) <= 2,
        "{received} frames received of {generated} generated; drop-every 3 keeps {kept}"
    );
    assert!(received < generated - 10, "frames were dropped");
}

#[test]
fn run_time_control_silences_the_boards_and_restores_them() {
    let (mut sim, mut ctl) = start(Batching::PerFrame, &["--control-stdin"]);
    ctl.until_answered();
    sim.control("silent");
    std::thread::sleep(Duration::from_millis(100));
    ctl.collect(Duration::from_millis(20));
    for _ in 0..5 {
        assert_eq!(
            ctl.cycle(Duration::from_millis(20)),
            Vec::new(),
            "silent boards send nothing"
        );
    }
    sim.control("normal");
    std::thread::sleep(Duration::from_millis(100));
    assert!(ctl.cycle(Duration::from_millis(50)).len() >= 2, "answers again");
    // A bad line is ignored and the simulator keeps serving.
    sim.control("explode");
    std::thread::sleep(Duration::from_millis(50));
    assert!(!ctl.cycle(Duration::from_millis(50)).is_empty());
}

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(JOINT_SIM).args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn unusable_udp_addresses_exit_2_and_a_taken_port_exits_1() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--udp-bind", "nonsense", "--udp-remote", "127.0.0.1:9"],
            "invalid socket address",
        ),
        (&["--udp-bind", "127.0.0.1:0"], "--udp-remote"),
        (&["--udp-remote", "127.0.0.1:9"], "--udp-bind"),
        (
            &[
                "--iface",
                "vcan0",
                "--udp-bind",
                "127.0.0.1:0",
                "--udp-remote",
                "127.0.0.1:9",
            ],
            "cannot be used with",
        ),
        (
            &[
                "--udp-bind",
                "127.0.0.1:0",
                "--udp-remote",
                "127.0.0.1:9",
                "--udp-batching",
                "often",
            ],
            "per-frame or until-flush",
        ),
        (
            &["--udp-bind", "127.0.0.1:0", "--udp-remote", "[::1]:9"],
            "different IP families",
        ),
        // TEST-NET-1 (RFC 5737) is never a local address.
        (
            &["--udp-bind", "192.0.2.1:20000", "--udp-remote", "127.0.0.1:9"],
            "bad UDP addresses",
        ),
        (
            &[
                "--udp-bind",
                "127.0.0.1:0",
                "--udp-remote",
                "127.0.0.1:9",
                "--drop-probability",
                "2",
            ],
            "drop probability",
        ),
    ];
    for (args, needle) in cases {
        let (code, stderr) = run(args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let (code, stderr) = run(&["--udp-bind", &addr, "--udp-remote", "127.0.0.1:9"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("cannot open the UDP bus"), "{stderr}");
    assert!(stderr.contains("in use"), "{stderr}");
}

#[test]
fn the_file_can_name_the_udp_bus_and_a_missing_bus_exits_2() {
    let (sock, addr) = Controller::bind();
    let sim_addr = free_addr();
    let dir = std::env::temp_dir().join(format!("joint-sim-udp-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sim.toml");
    std::fs::write(
        &file,
        format!(
            "transport = {{ kind = \"udp\", bind = \"{sim_addr}\", remote = \"{addr}\", batching = \"until-flush\" }}\n"
        ),
    )
    .unwrap();
    let child = Command::new(JOINT_SIM)
        .args(["--config", file.to_str().unwrap()])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let _sim = Sim {
        child,
        addr: sim_addr,
    };
    let mut ctl = Controller::connect(sock, sim_addr, Batching::PerFrame);
    ctl.until_answered();
    assert!(ctl.cycle(Duration::from_millis(50)).len() >= 2);

    let (code, stderr) = run(&[]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("no bus to serve"), "{stderr}");
    std::fs::write(
        &file,
        "transport = { kind = \"udp\", bind = \"127.0.0.1:0\", remote = \"127.0.0.1:9\", batching = \"often\" }\n",
    )
    .unwrap();
    let (code, stderr) = run(&["--config", file.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("per-frame or until-flush"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}
