//! `rtd --sim` end to end: no config file, state at 1 kHz without gaps, SIGTERM → zero current and exit 0,
//! systemd notifications, homing persisted across a restart.

mod daemon_support;

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use daemon_support::{Daemon, collect, command_ok};
use nix::sys::signal::Signal;
use rtd_ipc_types::{JointCommand, JointMode};

const START: Duration = Duration::from_secs(20);

#[test]
fn sim_publishes_state_at_1_khz_without_gaps() {
    let mut d = Daemon::spawn("rate", &["--sim"], &[]);
    let client = d.client(START);
    let info = client.info(Duration::from_secs(1)).unwrap();
    assert_eq!(info.period_ns, 1_000_000);
    assert_eq!(info.joint_index("wrist"), Some(0));
    let sub = client.subscribe_state().unwrap();
    let samples = collect(&sub, Duration::from_millis(1500));
    // Use the daemon's own timestamps: one second of its time.
    let first = samples.first().unwrap().t_ns;
    let in_one_second: Vec<_> = samples
        .iter()
        .filter(|s| s.t_ns < first + 1_000_000_000)
        .collect();
    let n = in_one_second.len();
    // 1000 cycles in a second; overruns on this shared 2-CPU machine skip whole periods (counted), so
    // allow a few percent, but no more.
    let overruns = in_one_second.last().unwrap().overruns - in_one_second[0].overruns;
    assert!(n >= 950, "{n} samples in one second ({overruns} overruns)");
    assert!(n <= 1001, "{n} samples in one second");
    let s = samples.last().unwrap();
    assert_eq!(s.joint_count, 1);
    assert_eq!(s.joints()[0].mode(), Ok(JointMode::Disabled));
    assert!(s.joints()[0].position_rad.is_finite());
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
}

#[test]
fn sigterm_zeroes_current_disables_and_exits_0() {
    let mut d = Daemon::spawn("sigterm", &["--sim"], &[]);
    let client = d.client(START);
    let sub = client.subscribe_state().unwrap();
    command_ok(&client, JointCommand::enable());
    command_ok(&client, JointCommand::jog(1.0, 20.0, 5_000));
    // Let current flow.
    let running = collect(&sub, Duration::from_millis(300));
    let s = running.last().unwrap().joints()[0];
    assert_eq!(s.mode(), Ok(JointMode::Enabled));
    assert!(s.iq_command_a.abs() > 1e-6, "jogging should draw current: {s:?}");

    d.signal(Signal::SIGTERM);
    let status = d.wait(Duration::from_secs(5));
    assert_eq!(status.code(), Some(0), "{}", d.stderr());
    // The last sample the daemon published shows the joint disabled with zero current commanded.
    let mut last = None;
    while let Ok(Some(s)) = sub.try_recv() {
        last = Some(s);
    }
    let last = last.expect("a final state sample");
    let j = last.joints()[0];
    assert_eq!(j.mode(), Ok(JointMode::Disabled), "{j:?}");
    assert_eq!(j.iq_command_a, 0.0, "{j:?}");
    assert!(
        d.stderr().contains("joints disabled, current zeroed"),
        "{}",
        d.stderr()
    );
}

#[test]
fn sigint_stops_cleanly_too() {
    let mut d = Daemon::spawn("sigint", &["--sim"], &[]);
    let _client = d.client(START);
    d.signal(Signal::SIGINT);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
}

#[test]
fn duration_stops_cleanly() {
    let mut d = Daemon::spawn("duration", &["--sim", "--duration", "0.5"], &[]);
    assert_eq!(d.wait(START).code(), Some(0), "{}", d.stderr());
}

#[test]
fn systemd_gets_ready_watchdog_and_stopping() {
    let dir = daemon_support::temp_dir("notify-sock");
    let path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&path).unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut d = Daemon::spawn(
        "notify",
        &["--sim"],
        &[
            ("NOTIFY_SOCKET", path.to_str().unwrap()),
            ("WATCHDOG_USEC", "200000"),
        ],
    );
    let mut buf = [0u8; 512];
    let recv = |buf: &mut [u8]| {
        let n = sock.recv(buf).unwrap();
        String::from_utf8_lossy(&buf[..n]).into_owned()
    };
    let first = recv(&mut buf);
    assert!(
        first.starts_with("READY=1\nSTATUS=controlling 1 joint(s)"),
        "{first}"
    );
    // While the loop runs, the watchdog is fed every 100 ms (half of WATCHDOG_USEC).
    let t = Instant::now();
    let mut watchdogs = 0;
    while watchdogs < 3 {
        assert_eq!(recv(&mut buf), "WATCHDOG=1");
        watchdogs += 1;
    }
    assert!(t.elapsed() < Duration::from_secs(5));
    d.signal(Signal::SIGTERM);
    let mut saw_stopping = false;
    for _ in 0..20 {
        match sock.recv(&mut buf) {
            Ok(n) if &buf[..n] == b"STOPPING=1" => {
                saw_stopping = true;
                break;
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    assert!(saw_stopping);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
}

#[test]
fn homing_is_persisted_and_restored_on_restart() {
    let mut d = Daemon::spawn("homing", &["--sim"], &[]);
    let client = d.client(START);
    let sub = client.subscribe_state().unwrap();
    assert!(!collect(&sub, Duration::from_millis(100)).last().unwrap().joints()[0].homed());
    command_ok(&client, JointCommand::set_zero(1.25));
    let after = collect(&sub, Duration::from_millis(300));
    let j = after.last().unwrap().joints()[0];
    assert!(j.homed());
    assert!((j.position_rad - 1.25).abs() < 1e-3, "{j:?}");
    drop(client);
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
    let text = std::fs::read_to_string(d.state_file()).unwrap();
    assert!(text.contains("[joint.wrist]"), "{text}");

    // Same state file, same (simulated, resting) motor angle: the joint comes back homed.
    let dir = d.dir.clone();
    drop(d);
    let mut d = Daemon::spawn_in("homing", dir, &["--sim"], &[]);
    let client = d.client(START);
    let sub = client.subscribe_state().unwrap();
    let j = collect(&sub, Duration::from_millis(300)).last().unwrap().joints()[0];
    assert!(j.homed(), "{j:?}\n{}", d.stderr());
    assert!((j.position_rad - 1.25).abs() < 1e-3, "{j:?}");
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0));
}
