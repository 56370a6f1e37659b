//! Authorization with the shipped configuration (config/zenoh/vehicle-bridge.json5, certificates made by
//! config/zenoh/make-certs.sh): a peer on the plain TCP listener watches (info, states, statistics) but every
//! command, stop and setpoint of it is refused before it reaches the bridge; the operator on the mutual-TLS
//! listener with the CN=rtd-operator certificate commands. On loopback, with `rtd --sim`.
//!
//! Needs openssl (to make the certificates); without it the test says why and passes, except under CI.

mod support;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use rtd_bridge::{BridgeCounters, Remote, RemoteError, ZenohOpts};
use rtd_ipc_types::{JointCommand, JointSetpoint, SetpointSample, StopAction, StopEvent, StopTarget};
use support::{BRIDGE, Sim, free_port};

const CONFIG_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/zenoh");
const T: Duration = Duration::from_secs(2);

/// A shipped configuration with its certificate directory and listeners moved for the test.
fn config(name: &str, certs: &Path, tcp: u16, tls: u16) -> std::path::PathBuf {
    let text = std::fs::read_to_string(Path::new(CONFIG_DIR).join(name)).unwrap();
    let text = text
        .replace("/etc/rtd/zenoh", certs.to_str().unwrap())
        .replace("tcp/0.0.0.0:7447", &format!("tcp/127.0.0.1:{tcp}"))
        .replace("tls/0.0.0.0:7448", &format!("tls/127.0.0.1:{tls}"));
    let path = certs.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn counters(r: &Remote) -> BridgeCounters {
    r.subscribe_bridge_stats()
        .unwrap()
        .recv_timeout(Duration::from_secs(3))
        .expect("the bridge's counters reach a watcher")
}

#[test]
fn a_watcher_watches_and_is_refused_every_command_and_the_operator_commands() {
    let test = "acl::a_watcher_watches_and_is_refused_every_command";
    if Command::new("openssl").arg("version").output().is_err() {
        rtd_test_support::skip(test, "openssl is needed to make the test's certificates");
        return;
    }
    let sim = Sim::start("acl");
    let certs = sim.dir.join("zenoh");
    let made = Command::new("sh")
        .arg(Path::new(CONFIG_DIR).join("make-certs.sh"))
        .arg(&certs)
        .arg("127.0.0.1")
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "make-certs.sh: {}",
        String::from_utf8_lossy(&made.stderr)
    );
    let (tcp, tls) = (free_port(), free_port());
    let vehicle = config("vehicle-bridge.json5", &certs, tcp, tls);
    let operator_config = config("topside-operator.json5", &certs, tcp, tls);
    let bridge =
        support::BridgeProc::start_with(&sim.instance, &["--zenoh-config", vehicle.to_str().unwrap()]);
    let _ = BRIDGE;

    // The watcher: plain TCP, no credentials.
    let watcher = Remote::open(
        &ZenohOpts {
            connect: vec![format!("tcp/127.0.0.1:{tcp}")],
            ..ZenohOpts::default()
        },
        &sim.instance,
    )
    .unwrap();
    let info = watcher
        .info(Duration::from_secs(10))
        .unwrap_or_else(|e| panic!("the watcher reads the info: {e}\n{}", bridge.log()));
    assert_eq!(info.joints().len(), 1);
    let states = watcher.subscribe_state().unwrap();
    assert!(
        states.recv_timeout(Duration::from_secs(3)).is_some(),
        "the watcher gets states"
    );

    let started = Instant::now();
    let refused = watcher.command(0, JointCommand::enable(), T);
    let what = format!("{refused:?}");
    eprintln!(
        "an unauthenticated command is answered after {:?} with: {what}",
        started.elapsed()
    );
    assert!(
        matches!(
            refused,
            Err(RemoteError::NoAnswer { .. } | RemoteError::Bridge(_))
        ),
        "{what}"
    );
    let stop = watcher.send_stop(
        StopEvent {
            target: StopTarget::All,
            action: StopAction::Disable,
        },
        T,
    );
    assert!(stop.is_err(), "a stop from the watcher: {stop:?}");
    let mut publisher = watcher.setpoint_publisher().unwrap();
    let mut sample = SetpointSample::new(0, 1);
    sample.set(0, JointSetpoint::new(0.0, 0.0));
    for _ in 0..10 {
        publisher.publish(&sample).unwrap();
    }

    // The operator: mutual TLS with the CN=rtd-operator certificate.
    let operator = Remote::open(
        &ZenohOpts {
            config: Some(operator_config),
            connect: vec![format!("tls/127.0.0.1:{tls}")],
            ..ZenohOpts::default()
        },
        &sim.instance,
    )
    .unwrap();
    operator
        .info(Duration::from_secs(10))
        .unwrap_or_else(|e| panic!("the operator reads the info: {e}\n{}", bridge.log()));
    let reply = operator
        .command(0, JointCommand::enable(), T)
        .expect("the operator's command reaches the daemon");
    assert_eq!(reply.outcome(), Ok(()));

    // Nothing of the watcher's reached the bridge: only the operator's one command did.
    std::thread::sleep(Duration::from_millis(600));
    let c = counters(&watcher);
    assert_eq!(
        (
            c.commands,
            c.stops,
            c.setpoints_forwarded,
            c.setpoints_refused,
            c.setpoints_stale,
            c.malformed_setpoints
        ),
        (1, 0, 0, 0, 0, 0),
        "{c:?}"
    );
}
