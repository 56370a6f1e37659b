//! `rtd --config config/wrist-and-drives.toml`: the daemon boots the two simulated CiA 402 drives of a sim bus
//! (rtd-joint-sim's SimDrive, beside the wrist's simulated boards), enables the three joints over iceoryx2 and
//! moves each to 3π/2 rad: every joint gets there (±0.5 %) without a fault. The paper's figure itself is the
//! deterministic engine test's (`engine_sim_drive.rs`); on this loaded VM the daemon may stall.

mod daemon_support;

use std::f64::consts::PI;
use std::time::Duration;

use daemon_support::{Daemon, collect};
use nix::sys::signal::Signal;
use rtd_ipc::Client;
use rtd_ipc_types::{CommandRequest, FaultBits, JointCommand, JointMode, MoveTarget};

const TARGET: f64 = 1.5 * PI;

fn ok(client: &Client, joint: u16, command: JointCommand) {
    let reply = client
        .command(&CommandRequest::new(joint, command), Duration::from_secs(2))
        .unwrap();
    assert!(
        reply.is_accepted(),
        "joint {joint}: {command:?} rejected: {:?}",
        reply.outcome()
    );
}

#[test]
fn the_daemon_boots_enables_and_moves_cia402_drives_beside_the_boards() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/wrist-and-drives.toml");
    let mut d = Daemon::spawn("cia402", &["--config", config], &[]);
    let client = d.client(Duration::from_secs(20));
    let sub = client.subscribe_state().unwrap();
    for j in 0..3 {
        // Home where each joint stands once its first feedback is in (the client may connect before it).
        let start = std::time::Instant::now();
        while !client
            .command(
                &CommandRequest::new(j, JointCommand::set_zero(0.0)),
                Duration::from_secs(2),
            )
            .unwrap()
            .is_accepted()
        {
            assert!(start.elapsed() < Duration::from_secs(5), "joint {j}: no position");
            std::thread::sleep(Duration::from_millis(20));
        }
        ok(&client, j, JointCommand::enable());
    }
    let settled = collect(&sub, Duration::from_millis(200));
    let last = settled.last().expect("states");
    for (j, s) in last.joints().iter().enumerate() {
        assert_eq!(s.mode(), Ok(JointMode::Enabled), "joint {j}: {}", s.faults);
    }
    for j in 0..3 {
        ok(
            &client,
            j,
            JointCommand::move_to(MoveTarget::Absolute(TARGET), 0.0, 0.0),
        );
    }
    let samples = collect(&sub, Duration::from_millis(2500));
    let mut faults = [FaultBits::empty(); 3];
    for s in &samples {
        for (j, js) in s.joints().iter().enumerate() {
            faults[j].insert(js.faults);
        }
    }
    let last = samples.last().expect("states");
    d.signal(Signal::SIGTERM);
    assert_eq!(d.wait(Duration::from_secs(5)).code(), Some(0), "{}", d.stderr());
    let stderr = d.stderr();
    assert!(stderr.contains("2 CiA 402 drive(s) booted"), "{stderr}");
    for (j, s) in last.joints().iter().enumerate() {
        eprintln!(
            "joint {j}: position {:.4} rad, faults {}",
            s.position_rad, faults[j]
        );
        assert!(faults[j].is_empty(), "joint {j}: {}", faults[j]);
        assert!(
            (s.position_rad - TARGET).abs() <= 0.005 * TARGET,
            "joint {j} at {} rad",
            s.position_rad
        );
    }
}
