//! `rtd --sim --sim-protocol cia402`: the embedded simulated wrist on a simulated CiA 402 drive (CST) instead of
//! its two boards. The daemon boots the drive, enables it over iceoryx2 and moves it to 3π/2 rad (±0.5 %) without
//! a fault; `--sim-protocol` without `--sim`, or an unknown protocol, is a usage error (exit 2).

mod daemon_support;

use std::f64::consts::PI;
use std::time::Duration;

use daemon_support::{Daemon, collect, command_ok, rtd};
use nix::sys::signal::Signal;
use rtd_ipc_types::{FaultBits, JointCommand, JointMode, MoveTarget};

const TARGET: f64 = 1.5 * PI;

#[test]
fn the_sim_arm_runs_on_a_cia402_drive() {
    let mut d = Daemon::spawn("simcia402", &["--sim", "--sim-protocol", "cia402"], &[]);
    let client = d.client(Duration::from_secs(20));
    let sub = client.subscribe_state().unwrap();
    command_ok(&client, JointCommand::set_zero(0.0));
    command_ok(&client, JointCommand::enable());
    let enabled = collect(&sub, Duration::from_millis(200));
    let s = enabled.last().expect("states").joints()[0];
    assert_eq!(s.mode(), Ok(JointMode::Enabled), "{}", s.faults);
    command_ok(
        &client,
        JointCommand::move_to(MoveTarget::Absolute(TARGET), 0.0, 0.0),
    );
    let samples = collect(&sub, Duration::from_millis(2500));
    let mut faults = FaultBits::empty();
    for s in &samples {
        faults.insert(s.joints()[0].faults);
    }
    let last = samples.last().expect("states").joints()[0];
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
    let stderr = d.stderr();
    assert!(stderr.contains("1 CiA 402 drive(s) booted"), "{stderr}");
    assert!(faults.is_empty(), "{faults}");
    assert!(
        (last.position_rad - TARGET).abs() <= 0.005 * TARGET,
        "at {} rad",
        last.position_rad
    );
}

#[test]
fn sim_protocol_is_a_usage_error_without_sim_or_unknown() {
    let out = rtd(&["--sim", "--sim-protocol", "canopen"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("boards, cia402"), "{err}");
    let out = rtd(&["--config", "x.toml", "--sim-protocol", "cia402"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--sim"), "{err}");
}
