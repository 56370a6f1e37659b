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

use rtd::ipc::{Client, IpcConfig};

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

/// `rtd --sim` on its own instance and state file; SIGTERM (then SIGKILL) on drop.
pub struct Sim {
    child: Child,
    /// Its instance.
    pub instance: String,
    /// Its temp dir (state file, log).
    pub dir: PathBuf,
}

impl Sim {
    /// Start `rtd --sim <extra>` and wait until its command service answers.
    pub fn start(tag: &str, extra: &[&str]) -> Self {
        let instance = unique_instance(tag);
        let dir = temp_dir(&format!("sim-{tag}"));
        let child = Command::new(rtd_test_support::daemon::rtd_binary(RTD_LOG))
            .args([
                "--sim",
                "--rt-strictness",
                "warn",
                "--duration",
                "300",
                "--instance",
                &instance,
            ])
            .args(extra)
            .arg("--state-file")
            .arg(dir.join("state.toml"))
            .env("RUST_LOG", "warn")
            .env_remove("RTD_INSTANCE")
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(dir.join("rtd.log")).unwrap()))
            .spawn()
            .expect("rtd starts");
        let mut sim = Self { child, instance, dir };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Ok(Some(status)) = sim.child.try_wait() {
                panic!("rtd exited early with {status}:\n{}", sim.log());
            }
            if sim.try_client().is_some() {
                break;
            }
            assert!(Instant::now() < deadline, "rtd did not come up:\n{}", sim.log());
            std::thread::sleep(Duration::from_millis(100));
        }
        sim
    }

    fn try_client(&self) -> Option<Client> {
        Client::connect(&IpcConfig::new(&self.instance).unwrap()).ok()
    }

    /// A connected client.
    pub fn client(&self) -> Client {
        self.try_client().expect("the daemon answers")
    }

    /// The daemon's stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("rtd.log")).unwrap_or_default()
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        rtd_test_support::daemon::stop(&mut self.child, &self.dir);
    }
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
