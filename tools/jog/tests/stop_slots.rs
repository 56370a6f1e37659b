//! A stop gets through when every command slot is taken (issue 12): the real daemon (`rtd --sim`), 64
//! read-only viewers and every command slot held by this test; `jog stop` and `jog disable` then find no
//! slot, send their stop on the stop event service and read its effect from the state stream. The cycle
//! that shows the new mode is the one that received the stop (stops are taken first in a cycle), so the
//! current is zero in that very sample for a disable.
//!
//! Needs the daemon binary built (`cargo build -p rtd --bin rtd`, or `RTD_BIN`).

mod support;

use std::time::{Duration, Instant};

use rtd_ipc::{Client, ClientError, IpcConfig, Viewer};
use rtd_ipc_types::service::qos;
use rtd_ipc_types::{JointMode, StateSample};
use support::sim::Sim;
use support::{jog, json, stderr};

/// The first sample after `after` whose joint 0 is no longer enabled.
fn first_not_enabled(sub: &rtd_ipc::Subscription<StateSample>, after: u64) -> StateSample {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        assert!(Instant::now() < deadline, "the state never left enabled");
        if let Some(s) = sub.try_recv().unwrap() {
            if s.seq > after && s.joints[0].mode() != Ok(JointMode::Enabled) {
                return s;
            }
        } else {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}

#[test]
fn stop_and_disable_reach_the_joint_with_every_command_slot_taken() {
    let sim = Sim::start("slots");
    let config = IpcConfig::new(&sim.instance).unwrap();
    let ok = |args: &[&str]| {
        let o = jog(&sim.instance, args);
        assert_eq!(
            o.status.code(),
            Some(0),
            "jog {args:?}: {}\n{}",
            stderr(&o),
            sim.log()
        );
        o
    };
    ok(&["enable"]);

    let viewers: Vec<Viewer> = (0..64).map(|_| Viewer::connect(&config).unwrap()).collect();
    let mut clients = Vec::new();
    let full = loop {
        match Client::connect(&config) {
            Ok(c) => clients.push(c),
            Err(e) => break e,
        }
        assert!(
            clients.len() <= qos::COMMAND_MAX_CLIENTS,
            "more clients than the QoS allows"
        );
    };
    assert!(matches!(full, ClientError::CommandSlotsTaken { .. }), "{full}");
    assert_eq!(clients.len(), qos::COMMAND_MAX_CLIENTS);
    // A command needs a slot: refused with the message that says so.
    let o = jog(&sim.instance, &["clear"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("every command client slot"), "{}", stderr(&o));

    // Quick-stop: the cycle that shows it is the one after the last state before the event.
    let sub = viewers[0].subscribe_state().unwrap();
    let before = sub.latest().unwrap().map_or(0, |s| s.seq);
    let o = ok(&["stop", "--json"]);
    let v = json(&o);
    assert_eq!(v["via"], "stop-event", "{v}");
    assert_eq!(v["accepted"], true, "{v}");
    let s = first_not_enabled(&sub, before);
    assert_eq!(s.joints[0].mode(), Ok(JointMode::QuickStop));

    // Re-enable needs a slot: free one, then take it back.
    drop(clients.pop());
    ok(&["enable"]);
    clients.push(Client::connect(&config).unwrap());

    let before = sub.latest().unwrap().map_or(0, |s| s.seq);
    let o = ok(&["disable", "--json"]);
    assert_eq!(json(&o)["via"], "stop-event");
    let s = first_not_enabled(&sub, before);
    assert_eq!(s.joints[0].mode(), Ok(JointMode::Disabled));
    assert_eq!(
        s.joints[0].iq_command_a, 0.0,
        "the current is zero in the cycle that received the disable (seq {})",
        s.seq
    );
    drop(clients);
    drop(viewers);
}
