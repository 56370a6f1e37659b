//! The command line of the real binary: exit codes 0 / 1 / 2 and what it prints.

mod daemon_support;

use daemon_support::{rtd, temp_dir, write_config};
use rtd_test_support::pipe::{Closed, into_closed_pipe};

#[test]
fn print_default_config_prints_the_shipped_sim_file() {
    let out = rtd(&["--print-default-config"]);
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(
        String::from_utf8(out.stdout).unwrap(),
        include_str!("../../config/sim.toml")
    );
}

#[test]
fn check_config_accepts_the_shipped_files_with_a_summary() {
    for (file, joints) in [("sim.toml", 1), ("arm-6dof.toml", 6)] {
        let path = format!("{}/../config/{file}", env!("CARGO_MANIFEST_DIR"));
        let out = rtd(&["--check-config", &path]);
        let stdout = String::from_utf8(out.stdout).unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{file}: {stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(": OK"), "{stdout}");
        assert_eq!(stdout.matches("\njoint ").count(), joints, "{stdout}");
    }
}

#[test]
fn check_config_lists_every_violation_and_exits_2() {
    let dir = temp_dir("cli-bad");
    let text = include_str!("../../config/sim.toml")
        .replace("period_us = 1000", "period_us = 20")
        .replace("priority = 80", "priority = 0")
        .replace("max_current_a = 10.0", "max_current_a = -1.0")
        .replace("motor_node = 2", "motor_node = 1");
    let path = write_config(&dir, &text);
    let out = rtd(&["--check-config", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    for key in [
        "period_us = 20",
        "rt.priority = 0",
        "joint[0].limits.max_current_a = -1",
        "joint[0].motor_node = 1",
    ] {
        assert!(err.contains(key), "{key} missing from:\n{err}");
    }
    assert!(err.contains("4 configuration error(s)"), "{err}");
}

#[test]
fn unknown_keys_and_missing_files_exit_2() {
    let dir = temp_dir("cli-unknown");
    let path = write_config(
        &dir,
        &format!("{}\nperiod_ms = 1\n", include_str!("../../config/sim.toml")),
    );
    let out = rtd(&["--check-config", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("period_ms"));
    let out = rtd(&["--config", dir.join("nope.toml").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read config file"));
}

#[test]
fn an_unusable_ipc_root_is_a_configuration_error_not_a_restart_loop() {
    // Exit 2 is what `RestartPreventExitStatus=2` in systemd/rtd.service stops on.
    let out = std::process::Command::new(daemon_support::RTD)
        .args(["--sim", "--duration", "1", "--instance", "cli-bad-root"])
        .env("RTD_IPC_ROOT", "relative/root")
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("relative/root") && stderr.contains("absolute"),
        "{stderr}"
    );
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(rtd(&[]).status.code(), Some(2));
    assert_eq!(rtd(&["--sim", "--print-default-config"]).status.code(), Some(2));
    assert_eq!(rtd(&["--sim", "--instance", "no/slashes"]).status.code(), Some(2));
}

#[test]
fn a_missing_socketcan_interface_is_a_runtime_fault_naming_the_way_out() {
    // These machines have no SocketCAN (and certainly no `rtdtest0`): exit 1, and the message says what
    // to do instead. The config itself is valid.
    let dir = temp_dir("cli-nocan");
    let text = include_str!("../../config/sim.toml")
        .replace(
            r#"transport = { kind = "sim", seed = 1, resolver_noise_rad = 0.0 }"#,
            r#"transport = { kind = "socketcan", interface = "rtdtest0" }"#,
        )
        .replace("[joint.sim]", "[joint.sim_removed]");
    let text = text.split("[joint.sim_removed]").next().unwrap().to_owned();
    let path = write_config(&dir, &text);
    assert_eq!(
        rtd(&["--check-config", path.to_str().unwrap()]).status.code(),
        Some(0)
    );
    let out = rtd(&[
        "--config",
        path.to_str().unwrap(),
        "--instance",
        &daemon_support::instance("nocan"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("rtdtest0"), "{err}");
    assert!(err.contains("--sim"), "{err}");
}

/// Runs `rtd args` with `stream` a pipe whose read end is already closed (`rtd ... | head -0`): every
/// write to it fails with `EPIPE`. Exit code and the other stream.
fn rtd_into_closed_pipe(args: &[&str], stream: Closed) -> (Option<i32>, String) {
    let mut cmd = std::process::Command::new(daemon_support::RTD);
    cmd.args(args).env("RUST_LOG", "warn");
    into_closed_pipe(&mut cmd, stream)
}

#[test]
fn a_closed_stdout_ends_quietly_with_status_0() {
    let sim = format!("{}/../config/sim.toml", env!("CARGO_MANIFEST_DIR"));
    for args in [
        &["--check-config", sim.as_str()][..],
        &["--print-default-config"],
        &["--help"],
        &["--version"],
    ] {
        let (code, stderr) = rtd_into_closed_pipe(args, Closed::Stdout);
        assert_eq!(code, Some(0), "{args:?}: {stderr}");
        assert!(stderr.is_empty(), "{args:?}: nothing on stderr, got:\n{stderr}");
    }
}

/// A standard error that fails every write (its reader gone) changes no exit code: a failed check, a
/// refused option, a usage error and a whole daemon run (logging all the while) end as they would with
/// it open. Before rtd-cli-support's `errln!`, `eprintln!` panicked (101).
#[test]
fn a_closed_stderr_keeps_every_exit_code() {
    let dir = temp_dir("closed-stderr");
    let state = dir.join("state.toml");
    let instance = daemon_support::instance("closed_stderr");
    for (args, want) in [
        (&["--check-config", "/nonexistent/rtd.toml"][..], 2),
        (
            &["--sim", "--state-file", "relative.toml", "--instance", &instance],
            2,
        ),
        (&["--sim", "--instance", "a/b"], 2),
        (
            &[
                "--sim",
                "--duration",
                "0.5",
                "--instance",
                &instance,
                "--state-file",
                state.to_str().unwrap(),
            ],
            0,
        ),
    ] {
        let (code, stdout) = rtd_into_closed_pipe(args, Closed::Stderr);
        assert_eq!(code, Some(want), "rtd {args:?}: {stdout}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The bytes of `out` that would act on a terminal: C0 controls other than the line break, DEL, and C1
/// controls (U+0080..=U+009F, UTF-8 `C2 80`..`C2 9F`).
fn terminal_controls(out: &[u8]) -> Vec<String> {
    let text = String::from_utf8_lossy(out);
    text.chars()
        .filter(|&c| c != '\n' && c.is_control())
        .map(|c| format!("{c:?}"))
        .collect()
}

/// clap's usage errors echo the argument: one that carries terminal escapes is printed escaped, even
/// where clap colours its output (a terminal; `CLICOLOR_FORCE=1` here) and so wrote it raw before
/// (the title-setting OSC reached the terminal).
#[test]
fn a_usage_error_escapes_the_argument_it_echoes() {
    let hostile = "\u{1b}]0;pwned\u{7}";
    for args in [
        &["--sim", "--instance", hostile][..],
        &["--sim", hostile],
        &["--sim", "--duration", hostile],
    ] {
        let out = std::process::Command::new(daemon_support::RTD)
            .args(args)
            .env("CLICOLOR_FORCE", "1")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert_eq!(terminal_controls(&out.stderr), Vec::<String>::new(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(r"\u{1b}]0;pwned\u{7}"), "{args:?}: {err}");
    }
}

/// Runs `rtd --check-config path`; stdout and stderr together.
fn check_config_output(path: &std::path::Path) -> (Option<i32>, Vec<u8>) {
    let out = std::process::Command::new(daemon_support::RTD)
        .arg("--check-config")
        .arg(path)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    let mut all = out.stdout;
    all.extend_from_slice(&out.stderr);
    (out.status.code(), all)
}

#[test]
fn messages_escape_the_control_characters_of_the_file_its_keys_values_and_name() {
    let dir = temp_dir("cli-escape");
    let sim = include_str!("../../config/sim.toml");
    let cases: Vec<(&str, String, Option<i32>)> = vec![
        // Raw ESC and NUL in a string: a TOML error that quotes the line.
        (
            "raw.toml",
            format!("state_file = \"/tmp/\x1b[31mred\0x\"\n{sim}"),
            Some(2),
        ),
        // Raw ESC in a key.
        ("raw-key.toml", format!("\x1b]0;pwned\x07 = 1\n{sim}"), Some(2)),
        // TOML escapes: an unknown key and a bad bus name that hold ESC, NUL, CR and C1 CSI.
        (
            "unknown-key.toml",
            format!("\"k\\u001b[2J\\u0000\\r\" = 1\n{sim}"),
            Some(2),
        ),
        (
            "bad-name.toml",
            sim.replace("name = \"wrist\"", "name = \"w\\u001b[2J\\u009b31m\\u0000\""),
            Some(2),
        ),
        // Accepted: the summary on stdout quotes the interface name, which held a title-setting OSC.
        (
            "summary.toml",
            format!(
                "{}\n[[bus]]\nname = \"spare\"\ntransport = {{ kind = \"socketcan\", interface = \"x\\u001b]0;t\\u0007\" }}\n",
                sim
            ),
            Some(0),
        ),
    ];
    for (name, text, code) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let (got, out) = check_config_output(&path);
        let shown = String::from_utf8_lossy(&out);
        assert_eq!(got, code, "{name}: {shown}");
        assert_eq!(terminal_controls(&out), Vec::<String>::new(), "{name}: {shown:?}");
        assert!(
            shown.contains(r"\u{1b}") || shown.contains(r"\u001b"),
            "{name}: the escape is shown, not dropped: {shown}"
        );
    }
    // A file name with ESC in it: missing, then present but invalid.
    let path = dir.join("\x1b[31mevil\x07.toml");
    for exists in [false, true] {
        if exists {
            std::fs::write(&path, "period_us = 1\n").unwrap();
        }
        let (got, out) = check_config_output(&path);
        let shown = String::from_utf8_lossy(&out);
        assert_eq!(got, Some(2), "{shown}");
        assert_eq!(terminal_controls(&out), Vec::<String>::new(), "{shown:?}");
        assert!(shown.contains(r"\u{1b}[31mevil\u{7}.toml"), "{shown}");
    }
}

#[test]
fn a_config_file_over_1_mib_is_refused_before_parsing_naming_its_size() {
    let dir = temp_dir("cli-huge");
    let path = dir.join("huge.toml");
    // 2 MiB of one array: what took seconds and gigabytes to parse before the bound.
    let mut text = String::from("[rt]\ncpu_affinity = [0");
    while text.len() < 2 << 20 {
        text.push_str(", 0");
    }
    text.push_str("]\n");
    std::fs::write(&path, &text).unwrap();
    let (code, out) = check_config_output(&path);
    let shown = String::from_utf8_lossy(&out);
    assert_eq!(code, Some(2), "{shown}");
    assert!(
        shown.contains(&format!(
            "config file {} is {} bytes, more than the limit of 1048576 bytes",
            path.display(),
            text.len()
        )),
        "{shown}"
    );
    // A device that never ends is bounded the same way.
    let (code, out) = check_config_output(std::path::Path::new("/dev/zero"));
    let shown = String::from_utf8_lossy(&out);
    assert_eq!(code, Some(2), "{shown}");
    assert!(
        shown.contains("/dev/zero is at least 1048577 bytes, more than the limit"),
        "{shown}"
    );
}

#[test]
fn an_array_longer_than_any_valid_config_is_refused_while_parsing() {
    let dir = temp_dir("cli-long-array");
    let sim = include_str!("../../config/sim.toml");
    let long = |n: usize, v: &str| vec![v; n].join(", ");
    for (name, text, key, expect) in [
        (
            "numerator.toml",
            sim.replace(
                "numerator = [173.7, 362.6, 95.88]",
                &format!("numerator = [{}]", long(100_000, "1.0")),
            ),
            "numerator = [1.0, 1.0",
            "more than 9 elements, at most 9 are allowed here: shorten the list",
        ),
        (
            "denominator.toml",
            sim.replace(
                "denominator = [1.0, 61.22, 2430.0, 2.414]",
                &format!("denominator = [{}]", long(10, "1.0")),
            ),
            "denominator = [1.0",
            "more than 9 elements, at most 9 are allowed here: shorten the list",
        ),
        (
            "cpus.toml",
            sim.replace(
                "cpu_affinity = []",
                &format!("cpu_affinity = [{}]", long(2000, "0")),
            ),
            "cpu_affinity = [0",
            "more than 1024 elements, at most 1024 are allowed here",
        ),
    ] {
        assert_ne!(text, sim, "{name}: the replacement must apply");
        let path = dir.join(name);
        std::fs::write(&path, &text).unwrap();
        let (code, out) = check_config_output(&path);
        let shown = String::from_utf8_lossy(&out);
        assert_eq!(code, Some(2), "{name}: {shown:.2000}");
        assert!(
            shown.contains(expect) && shown.contains(key),
            "{name}: {shown:.2000}"
        );
        // The message names the key and stays readable (not the whole array echoed back).
        assert!(shown.len() < 4096, "{name}: {} bytes of message", shown.len());
    }
}

/// Issue 14, defect 4: `--check-config` spun forever at 100 % CPU inside the root finder's balancing on
/// these denominators (and a unit's `ExecStartPre` with it). Now each is a violation naming the key, within a
/// bound that only a hang exceeds (the binary itself gives up after `VALIDATION_TIME_LIMIT`, 10 s).
#[test]
fn check_config_refuses_coefficients_that_hung_the_root_finder() {
    let dir = temp_dir("cli-range");
    for den in ["[1.0, 1e200, 2430.0, 2.414]", "[1e-200, 61.22, 2430.0, 2.414]"] {
        let text = include_str!("../../config/sim.toml").replace(
            "denominator = [1.0, 61.22, 2430.0, 2.414]",
            &format!("denominator = {den}"),
        );
        assert!(text.contains(den), "the shipped K_r line moved: update this test");
        let path = write_config(&dir, &text);
        let mut child = std::process::Command::new(daemon_support::RTD)
            .args(["--check-config", path.to_str().unwrap()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            if std::time::Instant::now() > deadline {
                child.kill().unwrap();
                panic!("rtd --check-config with denominator = {den} hung for 60 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(2), "{den}: {err}");
        assert!(err.contains("joint[0].controller"), "{den}: {err}");
        assert!(err.contains("coefficient 1 of the denominator"), "{den}: {err}");
    }
}
