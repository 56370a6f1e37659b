//! A stop gets through when every command slot is taken (issue 12): the real daemon (`rtd --sim`), 64
//! read-only viewers and every command slot held by this test; `jog stop` and `jog disable` then find no
//! slot, send their stop on the stop event service and read its effect from the state stream. The cycle
//! that shows the new mode is the one that received the stop (stops are taken first in a cycle), so the
//! current is zero in that very sample for a disable.
//!
//! Needs the daemon binary built (`cargo build -p rtd --bin rtd`, or `RTD_BIN`).

mod support;

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rtd_ipc::{Client, ClientError, IpcConfig, Viewer};
use rtd_ipc_types::service::qos;
use rtd_ipc_types::{JointMode, StateSample};
use support::{JOG, jog, json, stderr, unique_instance};

fn rtd_binary() -> PathBuf {
    std::env::var_os("RTD_BIN").map_or_else(|| PathBuf::from(JOG).with_file_name("rtd"), PathBuf::from)
}

/// `rtd --sim` on its own instance; stopped on drop.
struct Sim {
    child: Child,
    instance: String,
    dir: PathBuf,
}

impl Sim {
    fn start(tag: &str) -> Self {
        let instance = unique_instance(tag);
        let dir = std::env::temp_dir().join(format!("jog-slots-{instance}"));
        std::fs::create_dir_all(&dir).unwrap();
        let child = Command::new(rtd_binary())
            .args([
                "--sim",
                "--rt-strictness",
                "warn",
                "--duration",
                "120",
                "--instance",
                &instance,
            ])
            .arg("--state-file")
            .arg(dir.join("state.toml"))
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(dir.join("rtd.log")).unwrap()))
            .spawn()
            .expect("rtd starts (build it: cargo build -p rtd --bin rtd)");
        let mut sim = Self { child, instance, dir };
        let deadline = Instant::now() + Duration::from_secs(20);
        while !jog(&sim.instance, &["status"]).status.success() {
            if let Ok(Some(status)) = sim.child.try_wait() {
                panic!("rtd exited early with {status}:\n{}", sim.log());
            }
            assert!(Instant::now() < deadline, "rtd did not come up:\n{}", sim.log());
            std::thread::sleep(Duration::from_millis(100));
        }
        sim
    }

    fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("rtd.log")).unwrap_or_default()
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                let _ = std::fs::remove_dir_all(&self.dir);
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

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
