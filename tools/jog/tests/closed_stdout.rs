//! A reader that closes the pipe (`jog watch | head -1`) ends jog quietly with status 0 (see
//! rtd-cli-support's `stdout` module for why 0), never a panic, and a `watch` without `--for` ends too
//! instead of drawing into the void forever. A standard error whose reader has gone changes no exit
//! code.

mod support;

use std::process::Command;

use rtd_test_support::pipe::{Closed, into_closed_pipe};
use support::{FakeDaemon, JOG, unique_instance};

/// Runs `jog ARGS --instance INSTANCE` with `stream` a pipe whose read end is already closed, so every
/// write to it fails with `EPIPE`: exit code (None if killed, after rtd-test-support's deadline) and
/// the other stream.
fn jog_into_closed_pipe(instance: &str, args: &[&str], stream: Closed) -> (Option<i32>, String) {
    let mut cmd = Command::new(JOG);
    cmd.args(args)
        .args(["--instance", instance])
        .env_remove("RTD_INSTANCE");
    into_closed_pipe(&mut cmd, stream)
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
        let (code, stderr) = jog_into_closed_pipe(&d.instance, args, Closed::Stdout);
        assert_eq!(code, Some(0), "jog {args:?} (None: killed): {stderr}");
        assert!(
            stderr.is_empty(),
            "jog {args:?}: nothing on stderr, got:\n{stderr}"
        );
    }
}

/// A standard error that fails every write changes no exit code (it panicked with 101 before
/// rtd-cli-support's `errln!`): no daemon, a usage error, a joint the daemon does not have.
#[test]
fn a_closed_stderr_keeps_every_exit_code() {
    let d = FakeDaemon::start("closed-stderr", &["wrist"]);
    let nobody = unique_instance("nobody");
    for (instance, args, want) in [
        (nobody.as_str(), &["status", "--timeout", "0.5"][..], 1),
        (&d.instance, &["move", "x"], 2),
        (&d.instance, &["enable", "nosuch"], 2),
    ] {
        let (code, stdout) = jog_into_closed_pipe(instance, args, Closed::Stderr);
        assert_eq!(code, Some(want), "jog {args:?}: {stdout}");
    }
}
