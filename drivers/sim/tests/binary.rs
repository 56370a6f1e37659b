//! The `joint-sim` binary fails with words, never a panic, when it cannot serve.

use std::process::Command;

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_joint-sim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn an_interface_that_cannot_be_opened_exits_1_with_the_reason() {
    // No such interface anywhere; on a kernel without SocketCAN the message names the ways out.
    let (code, stderr) = run(&["--iface", "rtdnosuch0"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.starts_with("joint-sim: cannot open CAN interface \"rtdnosuch0\""),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    if stderr.contains("no SocketCAN support") {
        assert!(stderr.contains("rtd --sim"), "{stderr}");
    }
}

#[test]
fn bad_usage_and_bad_files_exit_2() {
    let (code, stderr) = run(&["--iface", "rtdnosuch0", "--joints", "0"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("1..=63"), "{stderr}");
    let dir = std::env::temp_dir().join(format!("joint-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, "[joint]\nbogus = 1\n").unwrap();
    let (code, stderr) = run(&["--iface", "rtdnosuch0", "--config", file.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("unknown field `bogus`"), "{stderr}");
    let (code, _) = run(&[
        "--iface",
        "rtdnosuch0",
        "--config",
        dir.join("missing.toml").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    std::fs::remove_dir_all(&dir).ok();
    // clap's own usage errors are 2 as well.
    assert_eq!(run(&[]).0, Some(2));
}

/// `joint-sim` writes to standard output only for `--help`/`--version` (clap's, which ignores a write
/// error): a closed stdout still ends it quietly with status 0, never a panic.
#[test]
fn a_closed_stdout_ends_help_and_version_quietly_with_status_0() {
    for args in [["--help"], ["--version"]] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = Command::new(env!("CARGO_BIN_EXE_joint-sim"))
            .args(args)
            .stdout(writer)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(stderr.is_empty(), "{args:?}: {stderr}");
    }
}

/// A standard error that fails every write changes no exit code (it panicked with 101 before
/// rtd-cli-support's `errln!`): an interface that cannot be opened, a missing file, a usage error.
#[test]
fn a_closed_stderr_keeps_every_exit_code() {
    use rtd_test_support::pipe::{Closed, into_closed_pipe};
    for (args, want) in [
        (&["--iface", "rtdnosuch0"][..], 1),
        (&["--iface", "rtdnosuch0", "--config", "/nonexistent/j.toml"], 2),
        (&[], 2),
    ] {
        let (code, stdout) = into_closed_pipe(
            Command::new(env!("CARGO_BIN_EXE_joint-sim")).args(args),
            Closed::Stderr,
        );
        assert_eq!(code, Some(want), "joint-sim {args:?}: {stdout}");
    }
}
