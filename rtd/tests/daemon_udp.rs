//! The two-process loopback test of CAN over UDP (issue 5): `joint-sim` plays the wrist joint's boards
//! over UDP on 127.0.0.1 (cannelloni's datagram format, rtd-can's `UdpBus` on both ends) and
//! `rtd --config` drives them from another process. A move commanded over iceoryx2 with the repo's
//! client completes; then the simulator's replies are lost (joint-sim goes silent at run time, so the
//! plant and its position are kept) and the daemon must latch the feedback faults and command zero
//! current, and still stop cleanly.
//!
//! The daemon's config key is `transport = { kind = "udp", bind = "IP:PORT", remote = "IP:PORT",
//! batching = "per-frame" | "until-flush" }` (batching optional). The config is checked first with a
//! SocketCAN transport in its place (so a broken file is told apart from a refused transport), then as it
//! is: a daemon that refuses the UDP transport fails the tests (they once skipped then, from before the
//! daemon knew the kind).
//!
//! The `joint-sim` binary is taken from next to `rtd` (same target dir and profile); if it is not
//! there it is built with the same cargo (`cargo build -p rtd-joint-sim --bin joint-sim`).

mod daemon_support;

use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use daemon_support::{Daemon, collect, command_ok, joint_sim_binary, rtd, temp_dir, write_config};
use nix::sys::signal::Signal;
use rtd_ipc_types::{FaultBits, JointCommand, JointMode, JointState, MoveTarget};

/// Target of the move, rad (joint side).
const TARGET_RAD: f64 = 1.0;
/// "Completed": within this of the target, at rest, no fault.
const DONE_BAND_RAD: f64 = 0.005;
/// Feedback timeout of the test's config, ms.
const FEEDBACK_TIMEOUT_MS: f64 = 50.0;

/// A 500 Hz wrist joint (the paper's K_r and feedforward, Tustin at 2 ms) on one UDP bus. The period
/// and the timeouts leave room for two debug-build processes on a shared 2-CPU machine: this test
/// proves the path, not the paper's timing (`daemon_move` does that in-process).
fn config_text(transport: &str) -> String {
    format!(
        r#"period_us = 2000
rx_window_us = 1200

[rt]
priority = 50
cpu_affinity = []
strictness = "warn"
lock_memory = false

[[bus]]
name = "udp0"
bitrate_bit_s = 1000000
transport = {transport}

[[joint]]
name = "wrist"
bus = "udp0"
resolver_node = 1
motor_node = 2
gear_ratio = 80.0
resolver_offset_rad = 0.0
watchdog_ms = 100
feedback_timeout_ms = {FEEDBACK_TIMEOUT_MS:.1}
command_timeout_ms = 500.0
saturation_timeout_ms = 2000.0

[joint.limits]
position_min_rad = -10.0
position_max_rad = 10.0
max_velocity_rad_s = 2.0
max_acceleration_rad_s2 = 10.0
max_current_a = 10.0

[joint.following_error]
floor_rad = 0.2
per_speed_s = 0.1

[joint.controller]
numerator = [173.7, 362.6, 95.88]
denominator = [1.0, 61.22, 2430.0, 2.414]

[joint.feedforward]
enabled = true
inertia_kgm2 = 9.6e-6
torque_constant_nm_per_a = 0.132
viscous_damping_nms_per_rad = 2e-5
oil_damping_nms_per_rad = 0.0

[joint.profile]
shape = "trapezoid"
"#
    )
}

fn udp_transport(bind: SocketAddr, remote: SocketAddr) -> String {
    format!(r#"{{ kind = "udp", bind = "{bind}", remote = "{remote}", batching = "until-flush" }}"#)
}

/// A free UDP port on 127.0.0.1 (bound, read, released).
fn free_addr() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

/// Panics unless `rtd --check-config` accepts the test's config, first with a SocketCAN transport (the
/// rest of the file), then with its UDP transport.
fn check_config_accepts_udp(dir: &Path) {
    let socketcan = dir.join("socketcan.toml");
    std::fs::write(
        &socketcan,
        config_text(r#"{ kind = "socketcan", interface = "can0" }"#),
    )
    .unwrap();
    let out = rtd(&["--check-config", socketcan.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "the test's config is invalid apart from its transport:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let udp = dir.join("udp.toml");
    std::fs::write(&udp, config_text(&udp_transport(free_addr(), free_addr()))).unwrap();
    let out = rtd(&["--check-config", udp.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "`rtd --check-config` rejects transport kind \"udp\":\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// True if `chrt -f 40` can run a program here (root, or `CAP_SYS_NICE` with an RT limit, and util-linux's
/// chrt installed), as `JointSim::spawn`'s `--fifo` needs; otherwise the test skips, and fails under CI
/// (rtd-test-support), which runs as root.
fn chrt_fifo_or_skip(test: &str) -> bool {
    match Command::new("chrt").args(["-f", "40", "true"]).output() {
        Ok(o) if o.status.success() => true,
        Ok(o) => {
            rtd_test_support::skip(
                test,
                &format!(
                    "`chrt -f 40` is refused (needs root or CAP_SYS_NICE): {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                ),
            );
            false
        }
        Err(e) => {
            rtd_test_support::skip(test, &format!("chrt (util-linux) cannot run: {e}"));
            false
        }
    }
}

/// `joint-sim` over UDP with run-time control on its stdin; killed on drop.
struct JointSim {
    child: Child,
    log: PathBuf,
}

impl JointSim {
    fn spawn(dir: &Path, bind: SocketAddr, remote: SocketAddr, extra: &[&str]) -> JointSim {
        let log = dir.join("joint-sim.log");
        // `--fifo` (this file's, not joint-sim's): the boards run under SCHED_FIFO 40 (below the daemon's
        // 50) via chrt, so that on a loaded machine the measurement sees the gateway's buffer and not a
        // starved simulator; without root chrt fails and the test says so.
        let fifo = extra.first() == Some(&"--fifo");
        let extra = if fifo { &extra[1..] } else { extra };
        let mut cmd = if fifo {
            let mut c = Command::new("chrt");
            c.args(["-f", "40"]).arg(joint_sim_binary());
            c
        } else {
            Command::new(joint_sim_binary())
        };
        let child = cmd
            .args([
                "--udp-bind",
                &bind.to_string(),
                "--udp-remote",
                &remote.to_string(),
            ])
            .args([
                "--udp-batching",
                "until-flush",
                "--joints",
                "1",
                "--seed",
                "7",
                "--control-stdin",
            ])
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(&log).unwrap()))
            .spawn()
            .unwrap();
        JointSim { child, log }
    }

    fn control(&mut self, line: &str) {
        let stdin = self.child.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn assert_running(&mut self) {
        if let Ok(Some(status)) = self.child.try_wait() {
            panic!("joint-sim exited with {status}:\n{}", self.log());
        }
    }
}

impl Drop for JointSim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Polls the state stream until `done` holds for joint 0 or `timeout` passes; the last sample seen.
fn wait_for(
    sub: &rtd_ipc::Subscription<rtd_ipc_types::StateSample>,
    timeout: Duration,
    done: impl Fn(&JointState) -> bool,
) -> (bool, Option<JointState>) {
    let end = Instant::now() + timeout;
    let mut last = None;
    while Instant::now() < end {
        while let Some(s) = sub.try_recv().unwrap() {
            let j = s.joints()[0];
            last = Some(j);
            if done(&j) {
                return (true, last);
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    (false, last)
}

/// Both processes, connected, the joint homed at 0 and enabled.
struct Rig {
    sim: JointSim,
    d: Daemon,
    client: rtd_ipc::Client,
    sub: rtd_ipc::Subscription<rtd_ipc_types::StateSample>,
}

impl Rig {
    /// Both processes, the link healthy, the joint homed at 0 and enabled.
    fn start(tag: &str) -> Rig {
        Rig::start_with(tag, &[])
    }

    /// [`Rig::start`] with extra `joint-sim` arguments.
    fn start_with(tag: &str, sim_args: &[&str]) -> Rig {
        let rig = Rig::connect(tag, sim_args);
        // The link works before anything moves: feedback arrives, no fault.
        let (alive, last) = wait_for(&rig.sub, Duration::from_secs(5), |j| {
            j.mode() == Ok(JointMode::Disabled) && j.faults.is_empty()
        });
        assert!(alive, "no healthy state over UDP: {last:?}\n{}", rig.logs());
        command_ok(&rig.client, JointCommand::set_zero(0.0));
        command_ok(&rig.client, JointCommand::enable());
        rig
    }

    /// Both processes started and the daemon's IPC up; nothing checked or commanded yet.
    fn connect(tag: &str, sim_args: &[&str]) -> Rig {
        let dir = temp_dir(tag);
        check_config_accepts_udp(&dir);
        let daemon_addr = free_addr();
        let sim_addr = loop {
            // Both ports are released before use; make sure they are not the same one.
            let a = free_addr();
            if a != daemon_addr {
                break a;
            }
        };
        let sim = JointSim::spawn(&dir, sim_addr, daemon_addr, sim_args);
        let config = write_config(&dir, &config_text(&udp_transport(daemon_addr, sim_addr)));
        let mut d = Daemon::spawn_in(tag, dir.clone(), &["--config", config.to_str().unwrap()], &[]);
        let client = d.client(Duration::from_secs(20));
        let sub = client.subscribe_state().unwrap();
        Rig { sim, d, client, sub }
    }

    fn logs(&self) -> String {
        format!(
            "--- rtd:\n{}\n--- joint-sim:\n{}",
            self.d.stderr(),
            self.sim.log()
        )
    }

    /// Moves to `target` and waits until it is there at rest, fault-free; seconds it took (daemon time).
    fn move_to(&mut self, target: f64) -> f64 {
        let start = self.sub.latest().unwrap().map_or(0, |s| s.t_ns);
        command_ok(
            &self.client,
            JointCommand::move_to(MoveTarget::Absolute(target), 0.0, 0.0),
        );
        let (moved, last) = wait_for(&self.sub, Duration::from_secs(10), |j| {
            (j.position_rad - target).abs() < DONE_BAND_RAD
                && (j.setpoint_position_rad - target).abs() < 1e-9
                && j.velocity_rad_s.abs() < 0.01
        });
        assert!(
            moved,
            "the move to {target} rad over UDP did not complete: {last:?}\n{}",
            self.logs()
        );
        let held = collect(&self.sub, Duration::from_millis(200));
        for s in &held {
            let j = s.joints()[0];
            assert_eq!(j.mode(), Ok(JointMode::Enabled), "{j:?}");
            assert!(
                j.faults.is_empty(),
                "fault latched: {}\n{}",
                j.faults,
                self.logs()
            );
        }
        self.sim.assert_running();
        last.map_or(0, |j| j.t_ns).saturating_sub(start) as f64 * 1e-9
    }

    fn stats(&self) -> rtd_ipc_types::DaemonStats {
        let sub = self.client.subscribe_stats().unwrap();
        sub.recv_timeout(Duration::from_secs(3)).unwrap()
    }

    fn stop(mut self) {
        self.d.signal(Signal::SIGTERM);
        assert_eq!(
            self.d.wait(Duration::from_secs(5)).code(),
            Some(0),
            "{}",
            self.logs()
        );
        assert!(!self.d.stderr().contains("panicked"), "{}", self.logs());
    }
}

/// Completes a move, then sends `loss` to joint-sim and expects the daemon to latch the feedback fault
/// with zero current, and to stop cleanly.
fn move_then_lose_feedback(tag: &str, loss: &str) {
    let mut rig = Rig::start(tag);
    let move_s = rig.move_to(TARGET_RAD);
    let before_loss = rig.sub.latest().unwrap().map_or(0, |s| s.t_ns);
    rig.sim.control(loss);
    let lost = FaultBits::RESOLVER_FEEDBACK_LOST;
    let (faulted, last) = wait_for(&rig.sub, Duration::from_secs(2), |j| j.faults.contains(lost));
    assert!(
        faulted,
        "no feedback fault after `{loss}`: {last:?}\n{}",
        rig.logs()
    );
    let j = last.unwrap();
    eprintln!(
        "daemon_udp {tag}: move of {TARGET_RAD} rad done (±{DONE_BAND_RAD} rad, at rest) {move_s:.3} s after the command; \
         `{loss}` -> feedback fault {:.1} ms (daemon time) after the last sample before it, faults {}",
        j.t_ns.saturating_sub(before_loss) as f64 * 1e-6,
        j.faults
    );
    assert_eq!(j.mode(), Ok(JointMode::Fault), "{j:?}");
    assert_eq!(
        j.iq_command_a, 0.0,
        "current must be zero in the detecting cycle: {j:?}"
    );
    // It stays that way: latched, zero current.
    for s in collect(&rig.sub, Duration::from_millis(300)) {
        let j = s.joints()[0];
        assert_eq!(j.mode(), Ok(JointMode::Fault), "{j:?}");
        assert_eq!(j.iq_command_a, 0.0, "{j:?}");
    }
    rig.sim.assert_running();
    rig.stop();
}

/// The daemon and the test's joint-sim instances are serialized: two SCHED_FIFO daemons and two
/// simulators on a 2-CPU machine would starve each other and skip cycles.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn udp_move_completes_then_datagram_loss_latches_feedback_lost_with_zero_current() {
    let _serial = serial();
    // Every reply lost from now on (the boards still obey commands: the watchdog is the board's own).
    move_then_lose_feedback("udp-loss", "silent");
}

#[test]
fn udp_move_completes_then_reply_delay_beyond_the_timeout_latches_feedback_lost() {
    let _serial = serial();
    // 100 ms of delay (twice the feedback timeout): no reply arrives for 100 ms after the switch, and
    // the ones that do arrive later are stale; the transmit queue overflows and loses frames as well.
    move_then_lose_feedback("udp-delay", "reply-delay-us 100000");
}

#[test]
fn udp_partial_loss_and_corruption_are_counted_and_a_move_still_completes() {
    let _serial = serial();
    let mut rig = Rig::start("udp-partial");
    rig.move_to(TARGET_RAD);
    let before = rig.stats().joints()[0];
    // Every 5th reply frame lost, every 7th with a broken CRC: never two cycles without a sample, far
    // inside the 50 ms feedback timeout, so the daemon counts the damage and carries on.
    rig.sim.control("drop-every 5");
    rig.sim.control("corrupt-every 7");
    let back_s = rig.move_to(0.0);
    std::thread::sleep(Duration::from_millis(500));
    let after = rig.stats().joints()[0];
    let missed = after.missed - before.missed;
    let crc = after.crc_errors - before.crc_errors;
    eprintln!(
        "daemon_udp udp-partial: move back done {back_s:.3} s after the command under drop-every 5 + \
         corrupt-every 7; daemon counted {missed} missed frames, {crc} CRC errors, {} counter errors",
        after.counter_errors - before.counter_errors
    );
    assert!(missed > 0, "lost frames not counted: {before:?} -> {after:?}");
    assert!(crc > 0, "corrupted frames not counted: {before:?} -> {after:?}");
    let j = rig.sub.latest().unwrap().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Enabled), "{j:?}");
    assert!(j.faults.is_empty(), "partial loss latched {}", j.faults);
    rig.stop();
}

/// A gateway's send buffer in the boards' direction (cannelloni's `-t`), played by `joint-sim
/// --udp-buffer-us`. At cannelloni's default of 100 ms the replies arrive in bursts 100 ms apart (or
/// when a datagram fills, ~56 cycles), twice this config's 50 ms feedback timeout: the joint latches
/// feedback lost with zero current, without ever being enabled. At `-t 100` (0.1 ms, what
/// docs/socketcan.md gives) no reply waits more than 0.1 ms: a move completes and the joint holds
/// without a fault.
#[test]
fn udp_gateway_send_buffer_at_cannellonis_default_latches_feedback_lost_and_100_us_does_not() {
    if !chrt_fifo_or_skip(
        "udp_gateway_send_buffer_at_cannellonis_default_latches_feedback_lost_and_100_us_does_not",
    ) {
        return;
    }
    let _serial = serial();
    let rig = Rig::connect("udp-buffer-default", &["--fifo", "--udp-buffer-us", "100000"]);
    let lost = FaultBits::RESOLVER_FEEDBACK_LOST;
    let first = rig.sub.recv_timeout(Duration::from_secs(5)).unwrap().joints()[0];
    let (faulted, last) = wait_for(&rig.sub, Duration::from_secs(3), |j| j.faults.contains(lost));
    assert!(
        faulted,
        "a 100 ms send buffer latched no feedback fault: {last:?}\n{}",
        rig.logs()
    );
    let j = last.unwrap();
    assert_eq!(j.iq_command_a, 0.0, "{j:?}");
    eprintln!(
        "daemon_udp udp-buffer-default: -t 100000 -> faults {} latched {:.1} ms (daemon time) after the first \
         sample seen (mode {:?})",
        j.faults,
        j.t_ns.saturating_sub(first.t_ns) as f64 * 1e-6,
        j.mode()
    );
    rig.stop();

    let mut rig = Rig::start_with("udp-buffer-100us", &["--fifo", "--udp-buffer-us", "100"]);
    let move_s = rig.move_to(TARGET_RAD);
    let before = rig.stats().joints()[0];
    // As long a hold as the other tests here: on this shared VM a 2 s hold was seen to lose feedback for
    // 50 ms with no gateway buffer at all (a starved joint-sim), which is not what this test measures.
    let held = collect(&rig.sub, Duration::from_millis(500));
    assert!(held.len() > 125, "{} samples in 0.5 s", held.len());
    for s in &held {
        let j = s.joints()[0];
        assert!(
            j.faults.is_empty(),
            "fault latched under -t 100: {}\n{}",
            j.faults,
            rig.logs()
        );
    }
    let after = rig.stats().joints()[0];
    eprintln!(
        "daemon_udp udp-buffer-100us: -t 100 -> move of {TARGET_RAD} rad done in {move_s:.3} s, then {} samples \
         over 0.5 s without a fault, {} reply frames missed in them",
        held.len(),
        after.missed - before.missed
    );
    rig.stop();
}
