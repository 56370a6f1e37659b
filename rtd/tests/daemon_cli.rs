//! The command line of the real binary: exit codes 0 / 1 / 2 and what it prints.

mod daemon_support;

use daemon_support::{rtd, temp_dir, write_config};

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
