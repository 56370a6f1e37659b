//! The real daemon for `rtd-bench e2e`: `rtd --sim` under a unique instance, started from a
//! `SCHED_OTHER` thread (so it sets its own RT thread up as in production), waited for until a client
//! connects, and stopped with SIGINT (SIGKILL after a bound) when dropped.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use rtd_ipc::{Client, IpcConfig};
use rtd_ipc_types::{CommandRequest, JointCommand, RejectReason};

/// How long the daemon may take to serve its first client.
const START_TIMEOUT: Duration = Duration::from_secs(20);
/// How long it may take to stop after SIGINT.
const STOP_TIMEOUT: Duration = Duration::from_secs(5);
/// How long a joint may take to report its first position (a command is refused `NoPosition` until then).
const PREPARE_TIMEOUT: Duration = Duration::from_secs(5);

/// The `rtd` binary: `explicit`, else the one beside this executable (both are built into the same
/// target directory).
///
/// # Errors
/// Neither exists.
pub fn locate(explicit: Option<&Path>) -> anyhow::Result<PathBuf> {
    if let Some(p) = explicit {
        return Ok(p.to_path_buf());
    }
    let exe = std::env::current_exe()?;
    // Test binaries live one level deeper (target/<profile>/deps).
    let dirs = exe.ancestors().skip(1).take(2);
    for d in dirs {
        let candidate = d.join("rtd");
        if candidate.is_file() {
            return Ok(candidate);
        }
    }
    Err(anyhow!(
        "no rtd binary beside {}: build it (`cargo build --release -p rtd`) or pass --rtd PATH",
        exe.display()
    ))
}

/// A running `rtd --sim`.
#[derive(Debug)]
pub struct Daemon {
    child: Child,
    log: PathBuf,
    /// Its iceoryx2 instance.
    pub config: IpcConfig,
}

impl Daemon {
    /// Clears joint `joint`'s faults and enables it (the operator's part, not measured); with `home`, also
    /// sets its zero at the position it is at. Called before each measurement that streams to the joint, as
    /// a fault of the last one (a watchdog trip in an RT stall) may have latched.
    ///
    /// # Errors
    /// A client could not connect, or the daemon refused a command for another reason than having no
    /// position yet (within [`PREPARE_TIMEOUT`]).
    pub fn prepare(&self, joint: u16, home: bool) -> anyhow::Result<()> {
        let client = Client::connect(&self.config).map_err(|e| anyhow!("{e}"))?;
        let mut cmds = vec![
            ("clear_faults", JointCommand::clear_faults()),
            ("enable", JointCommand::enable()),
        ];
        if home {
            cmds.push(("set_zero 0", JointCommand::set_zero(0.0)));
        }
        for (name, cmd) in cmds {
            let until = Instant::now() + PREPARE_TIMEOUT;
            loop {
                let reply = client
                    .command(&CommandRequest::new(joint, cmd), Duration::from_secs(2))
                    .map_err(|e| anyhow!("{e}"))?;
                match reply.outcome() {
                    Ok(_) => break,
                    Err(RejectReason::NoPosition) if Instant::now() < until => {
                        std::thread::sleep(Duration::from_millis(50));
                    }
                    Err(why) => return Err(anyhow!("the daemon refused {name} of joint {joint}: {why:?}")),
                }
            }
        }
        Ok(())
    }

    /// Starts `rtd --sim --instance <instance>` and waits until a client can connect.
    ///
    /// # Errors
    /// The daemon did not start, exited, or did not serve a client within the bound.
    pub fn start(rtd: &Path, instance: &str) -> anyhow::Result<Self> {
        Self::start_with(rtd, instance, &[])
    }

    /// As [`Daemon::start`], with `args` added to the command line (`rtd-bench topside`: `--state-file`).
    ///
    /// # Errors
    /// As [`Daemon::start`].
    pub fn start_with(rtd: &Path, instance: &str, args: &[&std::ffi::OsStr]) -> anyhow::Result<Self> {
        let config = IpcConfig::new(instance).map_err(|e| anyhow!("{e}"))?;
        // Its log goes to a file (a pipe nobody reads could fill and stall the daemon's logger).
        let log = std::env::temp_dir().join(format!("rtd-bench-{instance}.log"));
        let mut cmd = Command::new(rtd);
        cmd.args(["--sim", "--instance", instance])
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(&log)?));
        let child = crate::rtenv::spawn_other(cmd).with_context(|| format!("starting {}", rtd.display()))?;
        let mut d = Self { child, config, log };
        let until = Instant::now() + START_TIMEOUT;
        loop {
            if let Some(status) = d.child.try_wait()? {
                let err = std::fs::read_to_string(&d.log).unwrap_or_default();
                return Err(anyhow!("rtd --sim exited at startup ({status}): {}", err.trim()));
            }
            match Client::connect(&d.config) {
                Ok(_) => return Ok(d),
                // A binary of another schema (a stale build) will not become compatible by waiting.
                Err(e @ rtd_ipc::ClientError::Incompatible { .. }) => {
                    return Err(anyhow!(
                        "{} --sim: {e}; rebuild it (`cargo build -p rtd --bin rtd`)",
                        rtd.display()
                    ));
                }
                Err(e) if Instant::now() > until => {
                    return Err(anyhow!(
                        "rtd --sim served no client within {START_TIMEOUT:?}: {e}"
                    ));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(50)),
            }
        }
    }
}

impl Daemon {
    /// Removes what the stopped daemon leaves on purpose: its instance's iceoryx2 node counter in
    /// `/dev/shm` (`rtd_ipc::counter`: it outlives every process, so that clients can check it). The
    /// instance is this run's own, so nothing else uses it; without this every run left one file.
    fn remove_counter(&self) {
        let prefix = format!(
            "{}{}_",
            rtd_ipc_types::service::INSTANCE_PREFIX,
            self.config.instance()
        );
        let Ok(dir) = std::fs::read_dir("/dev/shm") else {
            return;
        };
        for entry in dir.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(pid) = i32::try_from(self.child.id()) {
            let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGINT);
        }
        let until = Instant::now() + STOP_TIMEOUT;
        while Instant::now() < until {
            if let Ok(Some(_)) = self.child.try_wait() {
                let _ = std::fs::remove_file(&self.log);
                self.remove_counter();
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.log);
    }
}
