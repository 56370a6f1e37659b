//! A reader that closes the pipe (`jog watch | head -1`) ends jog quietly with status 0 (see
//! rtd-cli-support's `stdout` module for why 0), never a panic, and a `watch` without `--for` ends too
//! instead of drawing into the void forever.

mod support;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use support::{FakeDaemon, JOG};

/// Runs jog with standard output a pipe whose read end is already closed, so every write fails with
/// `EPIPE`; kills it after 20 s. Exit code (None if it had to be killed) and stderr.
fn jog_into_closed_pipe(instance: &str, args: &[&str]) -> (Option<i32>, String) {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut child = Command::new(JOG)
        .args(args)
        .args(["--instance", instance])
        .env_remove("RTD_INSTANCE")
        .stdout(writer)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let end = Instant::now() + Duration::from_secs(20);
    while child.try_wait().unwrap().is_none() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
    let killed = child.try_wait().unwrap().is_none();
    if killed {
        child.kill().unwrap();
    }
    let out = child.wait_with_output().unwrap();
    let code = if killed { None } else { out.status.code() };
    (code, String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn every_command_ends_quietly_with_status_0_on_a_closed_stdout() {
    let d = FakeDaemon::start("closed-stdout", &["wrist"]);
    for args in [
        &["watch"][..],
        &["watch", "--json"],
        &["status"],
        &["status", "--json"],
        &["enable"],
        &["disable", "--json"],
        &["completions", "bash"],
        &["man"],
        &["--help"],
    ] {
        let (code, stderr) = jog_into_closed_pipe(&d.instance, args);
        assert_eq!(
            code,
            Some(0),
            "jog {args:?} (None: still running after 20 s): {stderr}"
        );
        assert!(
            stderr.is_empty(),
            "jog {args:?}: nothing on stderr, got:\n{stderr}"
        );
    }
}
