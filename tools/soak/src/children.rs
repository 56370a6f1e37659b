//! The soak's child processes: spawn one, signal it by its pid (or its own process group, for
//! `stress-ng` and its workers), reap it, and never leave it behind.
//!
//! A [`Proc`] that is dropped while its process still runs is killed (SIGKILL) and reaped, so an
//! error or a panic in the orchestration cannot leave a daemon or a load generator running. Nothing
//! here decides *when* to start or stop what; that is `soak`'s job.

use std::io::Read;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::sys::signal::{Signal, kill, killpg};
use nix::unistd::Pid;

/// CLOCK_MONOTONIC now, ns: the clock of the daemon's `t_ns`, so the soak's events and the
/// recorded samples share one time axis.
pub fn now_ns() -> u64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC).map_or(0, |t| {
        u64::try_from(t.tv_sec()).unwrap_or(0) * 1_000_000_000 + u64::try_from(t.tv_nsec()).unwrap_or(0)
    })
}

/// One child process.
#[derive(Debug)]
pub struct Proc {
    /// What it is, for messages (`recorder 3`, `viewer 1`).
    pub name: String,
    child: Child,
    /// When it was spawned, ns on CLOCK_MONOTONIC.
    pub started_ns: u64,
    group: bool,
    status: Option<ExitStatus>,
}

impl Proc {
    /// Spawn `cmd`; with `group` the child leads a process group of its own and signals go to the
    /// whole group (a load generator and its workers).
    ///
    /// # Errors
    /// The program cannot be started.
    pub fn spawn(name: impl Into<String>, cmd: &mut Command, group: bool) -> anyhow::Result<Self> {
        use std::os::unix::process::CommandExt;
        let name = name.into();
        if group {
            cmd.process_group(0);
        }
        let started_ns = now_ns();
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start {name} ({:?})", cmd.get_program()))?;
        Ok(Self {
            name,
            child,
            started_ns,
            group,
            status: None,
        })
    }

    /// The process id.
    pub fn pid(&self) -> i32 {
        i32::try_from(self.child.id()).unwrap_or(i32::MAX)
    }

    /// Send `sig` (to the group for a group leader). A process that already exited is left alone.
    pub fn signal(&mut self, sig: Signal) {
        if self.poll().is_some() {
            return;
        }
        let pid = Pid::from_raw(self.pid());
        let _ = if self.group {
            killpg(pid, sig)
        } else {
            kill(pid, sig)
        };
    }

    /// The exit status if it has exited (reaps it).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Send `sig`, wait up to `grace` for the exit, then SIGKILL and wait. Returns the exit status
    /// and whether the grace ran out.
    pub fn stop(&mut self, sig: Signal, grace: Duration) -> (Option<ExitStatus>, bool) {
        self.signal(sig);
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if let Some(s) = self.poll() {
                return (Some(s), false);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.signal(Signal::SIGKILL);
        self.status = self.child.wait().ok();
        (self.status, true)
    }

    /// Read what the child wrote to a piped stderr (after it exited).
    pub fn stderr_text(&mut self) -> String {
        let mut s = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut s);
        }
        s
    }

    /// Read what the child wrote to a piped stdout (after it exited).
    pub fn stdout_text(&mut self) -> String {
        let mut s = String::new();
        if let Some(mut o) = self.child.stdout.take() {
            let _ = o.read_to_string(&mut s);
        }
        s
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.poll().is_none() {
            self.signal(Signal::SIGKILL);
            let _ = self.child.wait();
        }
    }
}

/// A command with its standard streams: stdin closed, stdout and stderr as given.
pub fn command(program: &std::path::Path, out: Stdio, err: Stdio) -> Command {
    let mut c = Command::new(program);
    c.stdin(Stdio::null()).stdout(out).stderr(err);
    c
}

/// `exit N`, `signal NAME` or `running`.
pub fn describe(status: Option<ExitStatus>) -> String {
    use std::os::unix::process::ExitStatusExt;
    match status {
        None => "running".into(),
        Some(s) => match (s.code(), s.signal()) {
            (Some(c), _) => format!("exit {c}"),
            (None, Some(sig)) => {
                Signal::try_from(sig).map_or_else(|_| format!("signal {sig}"), |s| format!("signal {s}"))
            }
            (None, None) => "unknown".into(),
        },
    }
}
