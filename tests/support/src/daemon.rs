//! The `rtd` daemon as the tests of other crates (jog, rtd-log) and rtd's own see it: where its binary
//! is, the shipped simulator configuration with its bus moved to CAN over UDP, and [`Daemon`]: a test's
//! daemon on its own instance and temp dir, started, waited for and stopped when the test ends. What
//! "it answers" means is the caller's (`jog status`, a `Client`): this crate links neither.

use std::ffi::OsStr;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The `rtd` binary for a test of another crate: `RTD_BIN` if set, else `rtd` next to `sibling` (that
/// crate's own binary, `env!("CARGO_BIN_EXE_…")`: cargo puts every binary of a build in one directory).
///
/// # Panics
/// If neither exists, saying how to build it.
#[must_use]
pub fn rtd_binary(sibling: &str) -> PathBuf {
    if let Some(p) = std::env::var_os("RTD_BIN") {
        return PathBuf::from(p);
    }
    let rtd = PathBuf::from(sibling).with_file_name("rtd");
    assert!(
        rtd.exists(),
        "{} not found: build the daemon first (`cargo build -p rtd --bin rtd`) or set RTD_BIN",
        rtd.display()
    );
    rtd
}

/// The shipped `config/sim.toml` with its bus moved to CAN over UDP (`bind`, `remote`), without the
/// simulated plant (its `[joint.sim]` table and what follows) and without locking memory.
///
/// # Panics
/// If the shipped file cannot be read or has no `transport = ` line.
#[must_use]
pub fn sim_config_on_udp(bind: SocketAddr, remote: SocketAddr) -> String {
    let sim = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/sim.toml"))
        .expect("config/sim.toml");
    let sim = sim.split("[joint.sim]").next().unwrap_or_default();
    let transport = sim
        .lines()
        .find(|l| l.starts_with("transport = "))
        .expect("config/sim.toml has a transport line");
    sim.replace(
        transport,
        &format!(r#"transport = {{ kind = "udp", bind = "{bind}", remote = "{remote}" }}"#),
    )
    .replace("lock_memory = true", "lock_memory = false")
}

/// A test's `rtd` on its own instance: its state file and stderr (`rtd.log`) in its own temp dir; stopped
/// with [`stop`] on drop.
#[derive(Debug)]
pub struct Daemon {
    child: Child,
    /// Its instance.
    pub instance: String,
    /// Its temp dir (state file, log; created by [`Daemon::start`] if missing), removed after a clean stop.
    pub dir: PathBuf,
}

impl Daemon {
    /// Starts `binary` with `args` (`--sim` or `--config FILE`, `--duration`, …) on `instance`, with
    /// `--rt-strictness warn`, its state file in `dir` (created if missing) and `RUST_LOG=warn`, then calls
    /// `answers(instance)` every 100 ms until it returns true (up to `wait`).
    ///
    /// # Panics
    /// If the daemon cannot be started, exits before it answers, or does not answer within `wait`; each
    /// message carries its log.
    pub fn start<S: AsRef<OsStr>>(
        binary: &Path,
        args: &[S],
        instance: String,
        dir: PathBuf,
        wait: Duration,
        mut answers: impl FnMut(&str) -> bool,
    ) -> Self {
        let mut command = Command::new(binary);
        command.args(args);
        as_test_daemon(&mut command, &instance, &dir);
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("{} does not start: {e}", binary.display()));
        let mut daemon = Self { child, instance, dir };
        let deadline = Instant::now() + wait;
        loop {
            if let Ok(Some(status)) = daemon.child.try_wait() {
                panic!("rtd exited early with {status}:\n{}", daemon.log());
            }
            if answers(&daemon.instance) {
                return daemon;
            }
            assert!(
                Instant::now() < deadline,
                "rtd did not come up:\n{}",
                daemon.log()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The daemon's stderr so far.
    #[must_use]
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("rtd.log")).unwrap_or_default()
    }

    /// The daemon's exit status if it has exited.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child.try_wait().ok().flatten()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        stop(&mut self.child, &self.dir);
    }
}

/// Makes `command` (an `rtd` command line, perhaps run through `ip netns exec`) a test's daemon: on
/// `instance`, `--rt-strictness warn`, its state file and its stderr (`rtd.log`) in `dir` (created if
/// missing), `RUST_LOG=warn`, no inherited `RTD_INSTANCE`, stdout discarded. What [`Daemon::start`] runs.
///
/// # Panics
/// If `dir` or the log file cannot be created.
pub fn as_test_daemon<'c>(command: &'c mut Command, instance: &str, dir: &Path) -> &'c mut Command {
    std::fs::create_dir_all(dir).expect("the daemon's temp dir");
    let log = std::fs::File::create(dir.join("rtd.log")).expect("the daemon's log file");
    command
        .args(["--rt-strictness", "warn", "--instance", instance])
        .arg("--state-file")
        .arg(dir.join("state.toml"))
        .env("RUST_LOG", "warn")
        .env_remove("RTD_INSTANCE")
        .stdout(Stdio::null())
        .stderr(Stdio::from(log))
}

/// Stops a test's daemon `child` (what its `Drop` does): SIGTERM, up to 5 s for a clean stop, then its
/// temp dir `dir` is removed; SIGKILL if it did not stop (the dir is kept for a look at its log).
pub fn stop(child: &mut Child, dir: &Path) {
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            let _ = std::fs::remove_dir_all(dir);
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sim_config_on_udp_names_both_addresses_and_no_plant() {
        let a: SocketAddr = "127.0.0.1:20001".parse().unwrap();
        let b: SocketAddr = "127.0.0.1:20002".parse().unwrap();
        let text = sim_config_on_udp(a, b);
        assert!(
            text.contains(
                r#"transport = { kind = "udp", bind = "127.0.0.1:20001", remote = "127.0.0.1:20002" }"#
            ),
            "{text}"
        );
        assert!(!text.contains("[joint.sim]"), "{text}");
        assert!(!text.contains("lock_memory = true"), "{text}");
    }
}
