//! The real daemon for jog's tests: `rtd --sim` on its own instance, stopped on drop. Needs the daemon
//! binary built (`cargo build -p rtd --bin rtd`, or `RTD_BIN`): `cargo test -p rtd-jog` does not rebuild it.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::{JOG, jog, unique_instance};

/// The daemon binary: `RTD_BIN`, else `rtd` next to `jog`.
pub fn rtd_binary() -> PathBuf {
    std::env::var_os("RTD_BIN").map_or_else(|| PathBuf::from(JOG).with_file_name("rtd"), PathBuf::from)
}

/// `rtd --sim` on its own instance; stopped on drop.
pub struct Sim {
    child: Child,
    /// Its instance.
    pub instance: String,
    dir: PathBuf,
}

impl Sim {
    /// Starts the daemon and waits until `jog status` reaches it.
    pub fn start(tag: &str) -> Self {
        let instance = unique_instance(tag);
        let dir = std::env::temp_dir().join(format!("jog-sim-{instance}"));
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

    /// The daemon's log so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("rtd.log")).unwrap_or_default()
    }

    /// A scratch directory of this daemon's (removed with it).
    pub fn dir(&self) -> &std::path::Path {
        &self.dir
    }

    /// `jog <args>` on this instance, asserting exit 0.
    pub fn ok(&self, args: &[&str]) -> std::process::Output {
        let o = jog(&self.instance, args);
        assert_eq!(
            o.status.code(),
            Some(0),
            "jog {args:?}: {}\n{}",
            super::stderr(&o),
            self.log()
        );
        o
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
