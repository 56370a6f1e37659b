//! The real daemon for jog's tests: `rtd --sim` (or `rtd --config FILE`) on its own instance, ready once
//! `jog status` reaches it, stopped on drop (`rtd_test_support::daemon::Daemon`). Needs the daemon binary
//! built (`cargo build -p rtd --bin rtd`, or `RTD_BIN`): `cargo test -p rtd-jog` does not rebuild it.

use std::ffi::OsStr;
use std::ops::Deref;
use std::time::{Duration, Instant};

use rtd_ipc::Subscription;
use rtd_ipc_types::{DaemonStats, JointCanCounters};
use rtd_test_support::daemon::{Daemon, rtd_binary};

use super::{JOG, jog, unique_instance};

/// A test's `rtd`, stopped on drop; derefs to the [`Daemon`] (`instance`, `dir`, `log()`).
pub struct Sim {
    daemon: Daemon,
}

impl Sim {
    /// `rtd --sim --duration 120`, waited for until `jog status` reaches it.
    pub fn start(tag: &str) -> Self {
        Self::with_args(tag, &["--sim", "--duration", "120"])
    }

    /// `rtd --config <dir>/rtd.toml <args>` with `config` as that file, waited for until `jog status` reaches it.
    pub fn with_config(tag: &str, config: &str, args: &[&str]) -> Self {
        let instance = unique_instance(tag);
        let dir = Self::dir_of(&instance);
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("rtd.toml");
        std::fs::write(&file, config).unwrap();
        let mut all = vec![OsStr::new("--config"), file.as_os_str()];
        all.extend(args.iter().map(OsStr::new));
        Self::launch(instance, dir, &all)
    }

    /// `rtd <args>` (`--sim`, `--duration`, …), waited for until `jog status` reaches it.
    pub fn with_args<S: AsRef<OsStr>>(tag: &str, args: &[S]) -> Self {
        let instance = unique_instance(tag);
        let dir = Self::dir_of(&instance);
        Self::launch(instance, dir, args)
    }

    fn dir_of(instance: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("jog-sim-{instance}"))
    }

    fn launch<S: AsRef<OsStr>>(instance: String, dir: std::path::PathBuf, args: &[S]) -> Self {
        let daemon = Daemon::start(
            &rtd_binary(JOG),
            args,
            instance,
            dir,
            Duration::from_secs(20),
            |instance| jog(instance, &["status"]).status.success(),
        );
        Self { daemon }
    }

    /// The daemon's exit status if it has exited.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.daemon.exited()
    }

    /// `jog <args>` on this instance.
    pub fn jog(&self, args: &[&str]) -> std::process::Output {
        jog(&self.instance, args)
    }

    /// `jog <args>` on this instance, asserting exit 0.
    pub fn ok(&self, args: &[&str]) -> std::process::Output {
        let o = self.jog(args);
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

impl Deref for Sim {
    type Target = Daemon;

    fn deref(&self) -> &Daemon {
        &self.daemon
    }
}

/// Joint 0's counters from a statistics snapshot taken after state `seq` (the stats come a few times a second).
pub fn counters_after(stats: &Subscription<DaemonStats>, seq: u64) -> JointCanCounters {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        if let Some(s) = stats.latest().unwrap()
            && s.cycles > seq + 2
        {
            return s.joints()[0];
        }
        assert!(Instant::now() < deadline, "no statistics after seq {seq}");
        std::thread::sleep(Duration::from_millis(5));
    }
}
