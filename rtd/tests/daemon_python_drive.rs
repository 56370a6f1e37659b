//! `rtd --config` with one CiA 402 joint on a `tcp` bus (cannelloni's TCP mode) against a drive rtd did not
//! write: python-canopen's LocalNode with `drivers/canopen/tests/peers/python_drive.py` (the CiA 402 state
//! machine, a first-order torque-to-motion model on the motor shaft). The daemon checks the drive's EDS, boots
//! it, enables it over iceoryx2, follows a move, latches the EMCY the drive reports with zero current, and a
//! clear plus an enable bring it back to operation enabled. Killed (SIGKILL) with the drive enabled, rtd's heartbeat
//! stops and the drive faults on its own (EMCY 0x8130), as rtd's boot told it to (0x1016, 0x6007).
//!
//! Needs python3 with `canopen` and `can-cannelloni` (PyPI; `.ci/run` installs them); skips without them, fails
//! under CI.

mod daemon_support;

use std::io::{BufRead, BufReader, Lines, Write};
use std::net::TcpListener;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use daemon_support::{Daemon, collect, home_once_positioned, temp_dir, write_config};
use nix::sys::signal::Signal;
use rtd_ipc::Client;
use rtd_ipc_types::{CommandRequest, FaultBits, JointCommand, JointMode, MoveTarget, StateSample};

const NODE: u8 = 7;
/// The move, joint rad (80 motor rad through the 80:1 gear).
const TARGET: f64 = 1.0;
/// Reached and held: within 1 % of the move for the last 300 ms of the hold. The python model is the paper's
/// rotor without friction, integrated once per SYNC on whatever the interpreter's thread gets; rtd's K_r has
/// integral action, so the residue is the drive's jitter, not a steady error. 1 % is 0.8 motor rad: two
/// orders of magnitude above the encoder's step (65536 counts per motor turn) and far below a move gone wrong.
const TOLERANCE_RAD: f64 = 0.01 * TARGET;

/// The python drive, killed on drop.
struct Peer {
    child: Child,
    events: Lines<BufReader<ChildStdout>>,
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Peer {
    /// Starts the drive against `addr` until it connects (the daemon listens once it has read its config):
    /// a refused connection ends the script before its `ready` line.
    fn connect(d: &mut Daemon, addr: &str, eds: &str, within: Duration) -> Peer {
        let script = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../drivers/canopen/tests/peers/python_drive.py"
        );
        let start = Instant::now();
        loop {
            let mut child = Command::new("python3")
                .args([script, addr, &NODE.to_string(), eds])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            let mut events = BufReader::new(child.stdout.take().unwrap()).lines();
            match events.next() {
                Some(Ok(line)) if line.contains("ready") => return Peer { child, events },
                _ => {
                    let _ = child.kill();
                    let _ = child.wait();
                    if let Ok(Some(status)) = d.child.try_wait() {
                        panic!("rtd ended ({status}) before the drive connected: {}", d.stderr());
                    }
                    assert!(
                        start.elapsed() < within,
                        "the python drive did not connect to {addr}"
                    );
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
    }

    fn say(&mut self, line: &str) {
        writeln!(self.child.stdin.as_mut().unwrap(), "{line}").unwrap();
    }

    /// The drive's events up to the first that contains `what`.
    fn until(&mut self, what: &str) -> String {
        for line in self.events.by_ref() {
            let line = line.unwrap();
            if line.contains(what) {
                return line;
            }
        }
        panic!("the python drive ended before {what}");
    }
}

fn ok(client: &Client, command: JointCommand) {
    let reply = client
        .command(&CommandRequest::new(0, command), Duration::from_secs(2))
        .unwrap();
    assert!(reply.is_accepted(), "{command:?} rejected: {:?}", reply.outcome());
}

fn config(port: u16, eds: &str) -> String {
    format!(
        r#"period_us = 5000
rx_window_us = 3500

[rt]
strictness = "warn"

[[bus]]
name = "py0"
transport = {{ kind = "tcp", listen = "127.0.0.1:{port}", timeout_ms = 30000 }}

[[joint]]
name = "pydrive"
bus = "py0"
gear_ratio = 80.0
feedback_timeout_ms = 100.0
# python-canopen's interpreter answers a SYNC within the window most cycles, not all: at 2 ms its TPDOs
# missed the window during the move (pdo-missing, measured), so 5 ms, five cycles' grace before pdo-missing,
# a heartbeat timeout of 10 producer periods, and 100 ms without feedback before feedback-lost (the default
# 10 ms, two periods, tripped once in three runs).
drive = {{ kind = "cia402", node = {NODE}, mode = "cst", eds = "{eds}", counts_per_turn = 65536, rated_torque_nm = 0.132, heartbeat_ms = 20, heartbeat_timeout_ms = 200, pdo_miss_cycles = 5, enable_timeout_ms = 1000 }}

[joint.limits]
position_min_rad = -10.0
position_max_rad = 10.0
max_velocity_rad_s = 3.0
max_acceleration_rad_s2 = 40.0
max_current_a = 10.0
"#
    )
}

fn faults_of(samples: &[StateSample]) -> FaultBits {
    let mut f = FaultBits::empty();
    for s in samples {
        f.insert(s.joints()[0].faults);
    }
    f
}

#[test]
fn the_daemon_boots_enables_moves_and_clears_a_python_canopen_drive_over_tcp() {
    if let Err(reason) = rtd_test_support::python::modules(
        &["canopen", "can", "can_cannelloni"],
        "pip install canopen can-cannelloni",
    ) {
        rtd_test_support::skip("daemon_python_drive", &reason);
        return;
    }
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let eds = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../drivers/canopen/eds/rtd-sim-drive.eds"
    );
    let dir = temp_dir("pydrive");
    let cfg = write_config(&dir, &config(port, eds));
    let mut d = Daemon::spawn_in("pydrive", dir, &["--config", cfg.to_str().unwrap()], &[]);
    let mut peer = Peer::connect(&mut d, &format!("127.0.0.1:{port}"), eds, Duration::from_secs(30));
    let client = d.client(Duration::from_secs(30));
    let operational = peer.until("\"operational\"");
    assert!(operational.contains("\"mode\": 10"), "CST: {operational}");
    assert!(
        operational.contains("\"master\": [127, 0.05]") && operational.contains("\"abort_connection\": 1"),
        "rtd's heartbeat watched, 50 ms, fault on its loss: {operational}"
    );
    let sub = client.subscribe_state().unwrap();

    // Home where the drive stands once its first TPDO is in, enable, then move and hold.
    home_once_positioned(&client);
    ok(&client, JointCommand::enable());
    let enabled = collect(&sub, Duration::from_millis(300));
    let s = enabled.last().expect("states").joints()[0];
    assert_eq!(s.mode(), Ok(JointMode::Enabled), "{}", s.faults);
    ok(
        &client,
        JointCommand::move_to(MoveTarget::Absolute(TARGET), 0.0, 0.0),
    );
    let moving = collect(&sub, Duration::from_millis(2500));
    assert!(faults_of(&moving).is_empty(), "{}", faults_of(&moving));
    let last = moving.last().unwrap().t_ns;
    let hold: Vec<f64> = moving
        .iter()
        .filter(|s| s.t_ns + 300_000_000 >= last)
        .map(|s| s.joints()[0].position_rad)
        .collect();
    let worst = hold.iter().map(|p| (p - TARGET).abs()).fold(0.0, f64::max);
    eprintln!(
        "held {} samples over the last 300 ms: worst |error| {worst:.5} rad (tolerance {TOLERANCE_RAD})",
        hold.len()
    );
    assert!(hold.len() >= 50, "{} samples in the hold", hold.len());
    assert!(worst <= TOLERANCE_RAD, "worst error {worst} rad");

    // The drive faults: its EMCY latches drive-emcy with its code and register, and the current is zero.
    peer.say("fault 0x2310");
    let faulted = collect(&sub, Duration::from_millis(500));
    let at = faulted
        .iter()
        .position(|s| s.joints()[0].faults.contains(FaultBits::DRIVE_EMCY))
        .expect("drive-emcy latched");
    for s in &faulted[at..] {
        let j = s.joints()[0];
        assert_eq!(j.mode(), Ok(JointMode::Fault));
        assert!(j.faults.contains(FaultBits::DRIVE_EMCY), "latched: {}", j.faults);
        assert_eq!(j.iq_command_a, 0.0, "zero current while latched");
        assert_eq!(j.drive_emcy(), Some((0x2310, 0x03)));
    }

    // Clear (rtd sends the fault reset) and enable: operation enabled again.
    ok(&client, JointCommand::clear_faults());
    let cleared = collect(&sub, Duration::from_millis(300));
    let j = cleared.last().unwrap().joints()[0];
    assert!(j.faults.is_empty(), "after the clear: {}", j.faults);
    assert_eq!(j.drive_emcy(), None);
    ok(&client, JointCommand::enable());
    let again = collect(&sub, Duration::from_millis(300));
    let j = again.last().unwrap().joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Enabled), "{}", j.faults);
    peer.until("\"operation enabled\"");
    let stderr = d.stderr();
    assert!(stderr.contains("1 CiA 402 drive(s) booted"), "{stderr}");

    // The daemon dies with the drive enabled: the python drive, told at boot to watch rtd's heartbeat (0x1016:01,
    // 50 ms) and to fault on its loss (0x6007 = 1), goes to fault with EMCY 0x8130 on its own. (A drive that
    // never does is ended after 5 s, so the wait below fails instead of hanging.)
    d.signal(Signal::SIGKILL);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), None, "killed");
    let python = nix::unistd::Pid::from_raw(i32::try_from(peer.child.id()).unwrap());
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let guard = {
        let done = done.clone();
        std::thread::spawn(move || {
            let end = Instant::now() + Duration::from_secs(5);
            while !done.load(std::sync::atomic::Ordering::Relaxed) && Instant::now() < end {
                std::thread::sleep(Duration::from_millis(20));
            }
            if !done.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = nix::sys::signal::kill(python, Signal::SIGKILL);
            }
        })
    };
    let fault = peer.until(&format!("\"error_code\": {}", 0x8130));
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    assert!(fault.contains("\"state\": \"fault\""), "{fault}");
    peer.say("quit");
    drop(peer);
    guard.join().unwrap();
}
