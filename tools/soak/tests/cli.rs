//! The `rtd-soak` binary's exit codes hold when its standard error cannot be written.

use std::process::Command;

use rtd_test_support::pipe::{Closed, into_closed_pipe};

/// A standard error that fails every write changes no exit code (it panicked with 101 before
/// rtd-cli-support's `errln!`): an output directory that cannot be made, a usage error.
#[test]
fn a_closed_stderr_keeps_every_exit_code() {
    for (args, want) in [
        (
            &["run", "--duration", "1", "--out", "/proc/rtd-soak-cannot"][..],
            2,
        ),
        (&["run", "--duration", "-1"], 2),
    ] {
        let (code, stdout) = into_closed_pipe(
            Command::new(env!("CARGO_BIN_EXE_rtd-soak")).args(args),
            Closed::Stderr,
        );
        assert_eq!(code, Some(want), "rtd-soak {args:?}: {stdout}");
    }
}
