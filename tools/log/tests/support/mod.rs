//! Helpers for rtd-log's end-to-end tests: `rtd --sim` on a unique instance, the `rtd-log` binary,
//! signals.
//!
//! The `rtd` binary is taken from `RTD_BIN`, else from the same target directory as `rtd-log` (a
//! workspace `cargo test` builds it for rtd's own tests). `cargo test -p rtd-log` alone does not
//! build it: run `cargo build -p rtd --bin rtd` first, or these tests fail and say so.
#![allow(dead_code)] // each test binary uses a different subset

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc::{Client, IpcConfig};
use rtd_test_support::daemon::Daemon;

/// The binary under test.
pub const RTD_LOG: &str = env!("CARGO_BIN_EXE_rtd-log");

/// Daemons in one test binary run one at a time: two SCHED_FIFO simulations and their pollers on a
/// 2-CPU machine would compete and skip cycles.
pub static ONE_DAEMON: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A fresh instance name, unique across processes and parallel tests.
pub fn unique_instance(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "l{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A fresh, empty temporary directory.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rtd-log-test-{}", unique_instance(tag)));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `rtd --sim` on its own instance and state file; SIGTERM (then SIGKILL) on drop (the shared harness,
/// `rtd_test_support::daemon::Daemon`, which it derefs to: `instance`, `dir`, `log()`).
pub struct Sim {
    daemon: Daemon,
}

impl Sim {
    /// Start `rtd --sim --duration 300 <extra>` and wait until its command service answers.
    pub fn start(tag: &str, extra: &[&str]) -> Self {
        let mut args = vec!["--sim", "--duration", "300"];
        args.extend_from_slice(extra);
        let daemon = Daemon::start(
            &rtd_test_support::daemon::rtd_binary(RTD_LOG),
            &args,
            unique_instance(tag),
            temp_dir(&format!("sim-{tag}")),
            Duration::from_secs(30),
            |instance| try_client(instance).is_some(),
        );
        Self { daemon }
    }

    /// A connected client.
    pub fn client(&self) -> Client {
        try_client(&self.instance).expect("the daemon answers")
    }
}

impl std::ops::Deref for Sim {
    type Target = Daemon;

    fn deref(&self) -> &Daemon {
        &self.daemon
    }
}

fn try_client(instance: &str) -> Option<Client> {
    Client::connect(&IpcConfig::new(instance).ok()?).ok()
}

/// Send SIG`name` (e.g. "INT", "KILL") to `child`.
pub fn signal(child: &Child, name: &str) {
    let status = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success(), "kill -{name} failed");
}

/// `rtd-log <args>` to completion.
pub fn rtd_log(args: &[&str]) -> Output {
    Command::new(RTD_LOG)
        .args(args)
        .env_remove("RTD_INSTANCE")
        .output()
        .expect("rtd-log runs")
}

/// `rtd-log record --instance <instance> <args>` in the background, stdout and stderr piped.
pub fn spawn_recorder(instance: &str, args: &[&str]) -> Child {
    Command::new(RTD_LOG)
        .args(["record", "--instance", instance])
        .args(args)
        .env_remove("RTD_INSTANCE")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rtd-log starts")
}

/// Waits until `path` exists (the recorder has connected and created its first file).
pub fn wait_for_file(path: &Path, recorder: &mut Child) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while !path.exists() {
        if let Ok(Some(status)) = recorder.try_wait() {
            panic!("rtd-log exited early with {status}");
        }
        assert!(Instant::now() < deadline, "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Stdout parsed as one JSON value.
pub fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}\nstderr: {}", stdout(o), stderr(o)))
}
