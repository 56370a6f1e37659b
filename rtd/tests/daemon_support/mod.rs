//! Shared helpers of the `daemon_*` integration tests: spawn the real `rtd` binary with its own
//! iceoryx2 instance and temp dir, talk to it with `rtd_ipc::Client`, stop it with a signal.
#![allow(dead_code)] // each test file uses a different subset

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

use rtd_ipc::{Client, IpcConfig};
use rtd_ipc_types::{CommandReply, CommandRequest, JointCommand, StateSample};

/// The `rtd` binary cargo built for these tests.
pub const RTD: &str = env!("CARGO_BIN_EXE_rtd");

/// A fresh temp dir for one test.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rtd-it-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A unique iceoryx2 instance name per test and process.
pub fn instance(tag: &str) -> String {
    format!("t{}_{tag}", std::process::id())
}

/// Runs `rtd` with `args` to completion.
pub fn rtd(args: &[&str]) -> Output {
    Command::new(RTD)
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap()
}

/// A running daemon, killed on drop if the test did not stop it.
pub struct Daemon {
    pub child: Child,
    pub instance: String,
    pub dir: PathBuf,
}

impl Daemon {
    /// Spawns `rtd <args> --instance <unique> --state-file <dir>/state.toml` with `envs`.
    pub fn spawn(tag: &str, args: &[&str], envs: &[(&str, &str)]) -> Self {
        let dir = temp_dir(tag);
        Self::spawn_in(tag, dir, args, envs)
    }

    /// As [`Daemon::spawn`] in an existing dir (to restart on the same state file).
    pub fn spawn_in(tag: &str, dir: PathBuf, args: &[&str], envs: &[(&str, &str)]) -> Self {
        Self::spawn_wrapped(tag, dir, &[], args, envs)
    }

    /// As [`Daemon::spawn_in`], started through `wrapper` (e.g. `setpriv` options), which must end by
    /// executing its next argument: the `rtd` binary.
    pub fn spawn_wrapped(
        tag: &str,
        dir: PathBuf,
        wrapper: &[&str],
        args: &[&str],
        envs: &[(&str, &str)],
    ) -> Self {
        let instance = instance(tag);
        let state = dir.join("state.toml");
        let mut cmd = match wrapper.split_first() {
            Some((program, rest)) => {
                let mut c = Command::new(program);
                c.args(rest).arg(RTD);
                c
            }
            None => Command::new(RTD),
        };
        cmd.args(args)
            .arg("--instance")
            .arg(&instance)
            .arg("--state-file")
            .arg(&state)
            .current_dir(&dir)
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(Stdio::from(
                std::fs::File::create(dir.join("stderr.log")).unwrap(),
            ));
        for (k, v) in envs {
            cmd.env(k, v);
        }
        let child = cmd.spawn().unwrap();
        Self { child, instance, dir }
    }

    pub fn state_file(&self) -> PathBuf {
        self.dir.join("state.toml")
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(self.dir.join("stderr.log")).unwrap_or_default()
    }

    /// Connects a client once the daemon's services exist (the daemon publishes its info at startup).
    pub fn client(&mut self, timeout: Duration) -> Client {
        let config = IpcConfig::new(&self.instance).unwrap();
        let deadline = Instant::now() + timeout;
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                panic!("rtd exited early with {status}:\n{}", self.stderr());
            }
            if let Ok(client) = Client::connect(&config)
                && client.info(Duration::from_millis(200)).is_ok()
            {
                return client;
            }
            assert!(
                Instant::now() < deadline,
                "rtd did not come up:\n{}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn signal(&self, sig: nix::sys::signal::Signal) {
        let pid = nix::unistd::Pid::from_raw(i32::try_from(self.child.id()).unwrap());
        nix::sys::signal::kill(pid, sig).unwrap();
    }

    /// Waits for the process to exit.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(Instant::now() < deadline, "rtd did not exit:\n{}", self.stderr());
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Sends a command to joint 0 and asserts it was accepted.
pub fn command_ok(client: &Client, command: JointCommand) -> CommandReply {
    let reply = client
        .command(&CommandRequest::new(0, command), Duration::from_secs(2))
        .unwrap();
    assert!(reply.is_accepted(), "{command:?} rejected: {:?}", reply.outcome());
    reply
}

/// Sets joint 0's zero where it stands as soon as it has a position (a drive's first TPDO); panics after 5 s
/// without one.
pub fn home_once_positioned(client: &Client) {
    let start = Instant::now();
    while !client
        .command(
            &CommandRequest::new(0, JointCommand::set_zero(0.0)),
            Duration::from_secs(2),
        )
        .unwrap()
        .is_accepted()
    {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no position from the drive"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Clears joint 0's faults and enables it again, and asserts that it is enabled 0.3 s later.
pub fn clear_and_enable(client: &Client, sub: &rtd_ipc::Subscription<StateSample>) {
    command_ok(client, JointCommand::clear_faults());
    collect(sub, Duration::from_millis(200));
    command_ok(client, JointCommand::enable());
    let again = collect(sub, Duration::from_millis(300));
    let j = again.last().expect("states after the enable").joints()[0];
    assert_eq!(j.mode(), Ok(rtd_ipc_types::JointMode::Enabled), "{}", j.faults);
}

/// Collects every state sample for `duration`, polling often enough that the subscriber's buffer never
/// overflows; panics on a gap in `seq`.
///
/// A new subscriber first gets the history sample (the latest at subscription time) and then live
/// samples from the moment the publisher thread picks up the new connection, so the first live sample
/// may follow the history one with a jump. That jump is iceoryx2's late-joiner window, not a lost cycle:
/// a first sample that is not followed directly is dropped.
pub fn collect(sub: &rtd_ipc::Subscription<StateSample>, duration: Duration) -> Vec<StateSample> {
    let mut out: Vec<StateSample> = Vec::new();
    let end = Instant::now() + duration;
    while Instant::now() < end {
        while let Some(s) = sub.try_recv().unwrap() {
            if let [only] = out.as_slice()
                && s.seq != only.seq + 1
            {
                out.clear();
            }
            if let Some(last) = out.last() {
                assert_eq!(
                    s.seq,
                    last.seq + 1,
                    "gap in the state stream after seq {}",
                    last.seq
                );
            }
            out.push(s);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    out
}

/// Writes `text` as a config file in `dir`.
pub fn write_config(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("rtd.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The `joint-sim` binary of the same target dir and profile as `rtd`, built if missing.
pub fn joint_sim_binary() -> PathBuf {
    let rtd = Path::new(RTD);
    let path = rtd.with_file_name("joint-sim");
    if path.exists() {
        return path;
    }
    let profile_dir = rtd.parent().unwrap();
    let target_dir = profile_dir.parent().unwrap();
    let mut cmd = Command::new(env!("CARGO"));
    cmd.args([
        "build",
        "-p",
        "rtd-joint-sim",
        "--bin",
        "joint-sim",
        "--target-dir",
    ])
    .arg(target_dir)
    .current_dir(env!("CARGO_MANIFEST_DIR"));
    match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => {}
        Some("release") => {
            cmd.arg("--release");
        }
        Some(other) => {
            cmd.args(["--profile", other]);
        }
        None => {}
    }
    let status = cmd.status().unwrap();
    assert!(status.success() && path.exists(), "building joint-sim failed");
    path
}
