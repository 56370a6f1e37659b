//! The units in `systemd/` against what they start: `rtd.service`'s command lines, exit codes, RT
//! rights and iceoryx2 root; and for **every** `systemd/*.service` (found at run time, so a new unit is
//! covered without editing this file): `systemd-analyze verify` passes, `systemd-analyze security`'s
//! exposure stays within the unit's bound in [`EXPOSURE_BOUNDS`] (a unit without one fails), and a unit
//! that works with the daemon runs as its user (iceoryx2 0.10 makes the daemon's files readable by their
//! owner only).

use std::path::{Path, PathBuf};
use std::process::Command;

use clap::Parser;
use rtd::cli::{Cli, EXIT_CONFIG};
use rtd::config::{Config, Mode};
use rtd_ipc_types::service::{IPC_ROOT_ENV, SYSTEM_IPC_ROOT};

const UNIT: &str = include_str!("../../systemd/rtd.service");

/// The values of `key=` lines in the unit (comments skipped).
fn values(key: &str) -> Vec<&'static str> {
    UNIT.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
        .collect()
}

fn value(key: &str) -> &'static str {
    let v = values(key);
    assert_eq!(v.len(), 1, "{key}= should appear once in rtd.service: {v:?}");
    v[0]
}

#[test]
fn the_unit_starts_rtd_with_flags_it_accepts() {
    for key in ["ExecStartPre", "ExecStart"] {
        let line = value(key);
        let argv: Vec<&str> = line.split_whitespace().collect();
        assert!(argv[0].ends_with("/rtd"), "{key}={line}");
        let cli = Cli::try_parse_from(&argv).unwrap_or_else(|e| panic!("{key}={line}: {e}"));
        assert_eq!(cli.check_config.is_some(), key == "ExecStartPre", "{key}={line}");
        assert_eq!(cli.config.is_some(), key == "ExecStart", "{key}={line}");
    }
}

#[test]
fn the_unit_is_a_notify_service_with_a_watchdog() {
    // rtd sends READY=1 after RT setup and WATCHDOG=1 while the loop runs (rtd::notify).
    assert_eq!(value("Type"), "notify");
    assert!(!value("WatchdogSec").is_empty());
}

#[test]
fn configuration_errors_are_not_restarted() {
    let codes: Vec<u8> = value("RestartPreventExitStatus")
        .split_whitespace()
        .map(|c| c.parse().unwrap())
        .collect();
    assert!(
        codes.contains(&EXIT_CONFIG),
        "RestartPreventExitStatus must include rtd's config exit code {EXIT_CONFIG}"
    );
}

#[test]
fn the_unit_grants_the_rt_rights_the_shipped_configs_ask_for() {
    let rtprio: u8 = value("LimitRTPRIO").parse().unwrap();
    assert_eq!(value("LimitMEMLOCK"), "infinity");
    for text in [
        include_str!("../../config/arm-6dof.toml"),
        include_str!("../../config/sim.toml"),
    ] {
        let cfg = Config::from_toml_str(text, Mode::Hardware).unwrap();
        assert!(
            cfg.rt().thread.priority <= rtprio,
            "priority {} > LimitRTPRIO={rtprio}",
            cfg.rt().thread.priority
        );
    }
}

#[test]
fn the_service_keeps_iceoryx2_under_its_runtime_directory() {
    // RuntimeDirectory=rtd is /run/rtd, the root clients search after their own.
    let runtime = format!("/run/{}", value("RuntimeDirectory"));
    assert_eq!(runtime, SYSTEM_IPC_ROOT);
    let env: Vec<&str> = values("Environment");
    assert!(
        env.contains(&format!("{IPC_ROOT_ENV}={SYSTEM_IPC_ROOT}").as_str()),
        "rtd.service must set {IPC_ROOT_ENV}={SYSTEM_IPC_ROOT}: {env:?}"
    );
    assert_eq!(value("RuntimeDirectoryMode"), "0750");
    // Crash leftovers in /dev/shm are found through the records kept in the runtime directory.
    assert_eq!(value("RuntimeDirectoryPreserve"), "yes");
    let rw = value("ReadWritePaths");
    assert!(rw.split_whitespace().any(|p| p == "/dev/shm"), "{rw}");
    assert!(
        !rw.contains("iceoryx2"),
        "no machine-wide iceoryx2 directory any more: {rw}"
    );
}

/// `systemd/`.
fn unit_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("systemd")
}

/// Every `systemd/*.service`, sorted.
fn unit_files() -> Vec<PathBuf> {
    let mut units: Vec<PathBuf> = std::fs::read_dir(unit_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "service"))
        .collect();
    units.sort();
    assert!(
        units.iter().any(|p| p.ends_with("rtd.service")),
        "no rtd.service in {units:?}"
    );
    units
}

/// The value of the single `key=` line of a unit's text, if any (comments skipped).
fn unit_value<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#'))
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
}

/// This build's binary directory: target/<profile>/ (the test runs from target/<profile>/deps/).
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(Path::parent).unwrap().to_path_buf()
}

/// `text` with every `/usr/bin/NAME` outside comments replaced by this build's `NAME`, as `.ci/run`
/// does.
fn with_built_binaries(text: &str, unit: &Path) -> String {
    let is_name = |c: char| c.is_ascii_alphanumeric() || "-_.".contains(c);
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut rest = line;
        if !line.trim_start().starts_with('#') {
            while let Some(i) = rest.find("/usr/bin/") {
                out.push_str(&rest[..i]);
                let after = &rest[i + "/usr/bin/".len()..];
                let end = after.find(|c: char| !is_name(c)).unwrap_or(after.len());
                let name = &after[..end];
                let built = bin_dir().join(name);
                assert!(
                    built.exists(),
                    "{} runs /usr/bin/{name}, but {} is not built: `cargo build --workspace --bins` first \
                     (cargo test --workspace builds it)",
                    unit.display(),
                    built.display()
                );
                out.push_str(built.to_str().unwrap());
                rest = &after[end..];
            }
        }
        out.push_str(rest);
        out.push('\n');
    }
    out
}

/// Every unit copied into a fresh directory, all under their own names (verify looks for a unit's
/// dependencies, `Requires=rtd.service`, next to it), with this build's binaries in place of `/usr/bin/`
/// ones: the directory and the originals.
fn copies_with_built_binaries(tag: &str) -> (PathBuf, Vec<PathBuf>) {
    let dir = std::env::temp_dir().join(format!("rtd-units-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let units = unit_files();
    for unit in &units {
        let text = std::fs::read_to_string(unit).unwrap();
        std::fs::write(
            dir.join(unit.file_name().unwrap()),
            with_built_binaries(&text, unit),
        )
        .unwrap();
    }
    (dir, units)
}

/// True if `systemd-analyze` runs here; else the test is skipped (a failure under CI).
fn have_systemd_analyze(test: &str) -> bool {
    if Command::new("systemd-analyze").arg("--version").output().is_ok() {
        return true;
    }
    rtd_test_support::skip(test, "systemd-analyze is not installed (apt-get install systemd)");
    false
}

/// The highest overall exposure `systemd-analyze security --offline=yes` may give each unit (0.0 is the
/// most locked down, 10.0 none at all). Measured (systemd 252, Debian 12): rtd.service 1.9, rtd-log.service
/// 0.8; the bounds leave room for a small change and fail on a dropped group of protections (without
/// `ProtectSystem=`, `ProtectHome=`, `PrivateTmp=` and `PrivateDevices=` rtd.service scores 2.7). A new unit
/// needs its own line.
const EXPOSURE_BOUNDS: &[(&str, f64)] = &[
    ("rtd.service", 2.5),
    ("rtd-log.service", 1.5),
    // Measured 1.4 (systemd 252): rtd-log's hardening, with the network the tether needs (no PrivateNetwork,
    // AF_INET/AF_INET6/AF_NETLINK).
    ("rtd-bridge.service", 2.0),
];

/// The figure of `→ Overall exposure level for <unit>: <N> <word> <emoji>`, the last line of
/// `systemd-analyze security <unit>`.
fn overall_exposure(stdout: &str) -> Option<f64> {
    let line = stdout
        .lines()
        .rev()
        .find(|l| l.contains("Overall exposure level for"))?;
    line.rsplit_once(": ")?.1.split_whitespace().next()?.parse().ok()
}

#[test]
fn the_exposure_line_is_parsed() {
    let out = "NAME  DESCRIPTION  EXPOSURE\n\n→ Overall exposure level for rtd.service: 1.9 OK 🙂\n";
    assert_eq!(overall_exposure(out), Some(1.9));
    assert_eq!(
        overall_exposure("→ Overall exposure level for a.service: 9.6 UNSAFE 😨"),
        Some(9.6)
    );
    assert_eq!(overall_exposure("Failed to ..."), None);
}

#[test]
fn every_units_security_exposure_stays_within_its_bound() {
    let test = "every_units_security_exposure_stays_within_its_bound";
    if !have_systemd_analyze(test) {
        return;
    }
    let (dir, units) = copies_with_built_binaries("security");
    for unit in &units {
        let name = unit.file_name().unwrap().to_str().unwrap();
        let bound = EXPOSURE_BOUNDS
            .iter()
            .find(|(u, _)| *u == name)
            .map(|(_, b)| *b)
            .unwrap_or_else(|| panic!("{name} has no exposure bound: add one to EXPOSURE_BOUNDS"));
        let out = Command::new("systemd-analyze")
            .args(["security", "--offline=yes", "--no-pager"])
            .arg(dir.join(name))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "systemd-analyze security {name} failed ({}):\n{stdout}{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        let exposure = overall_exposure(&stdout)
            .unwrap_or_else(|| panic!("no overall exposure in systemd-analyze security {name}:\n{stdout}"));
        eprintln!("systemd-analyze security {name}: exposure {exposure} (bound {bound})");
        assert!(
            exposure <= bound,
            "{name}: exposure {exposure} > its bound {bound}; what raised it:\n{stdout}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_unit_passes_systemd_analyze_verify() {
    if !have_systemd_analyze("every_unit_passes_systemd_analyze_verify") {
        return;
    }
    let (dir, units) = copies_with_built_binaries("verify");
    // Then one at a time, so that a warning names its unit.
    for unit in &units {
        let copy = dir.join(unit.file_name().unwrap());
        let out = Command::new("systemd-analyze")
            .arg("verify")
            .arg(&copy)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        // verify exits 0 on unknown keys and unparsable values ("..., ignoring."): any output fails.
        assert!(
            out.status.success() && stderr.trim().is_empty(),
            "systemd-analyze verify {} failed or warned:\n{stderr}",
            unit.display()
        );
        eprintln!("systemd-analyze verify {}: ok", unit.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn units_that_work_with_the_daemon_run_as_its_user() {
    let daemon_user = value("User");
    for unit in unit_files() {
        let text = std::fs::read_to_string(&unit).unwrap();
        let talks_to_rtd = ["After", "Requires", "BindsTo", "PartOf", "Wants"]
            .iter()
            .filter_map(|k| unit_value(&text, k))
            .any(|v| v.split_whitespace().any(|u| u == "rtd.service"));
        if !talks_to_rtd {
            continue;
        }
        // Root would do too (it passes file permissions), but no unit here needs to run as root.
        assert_eq!(
            unit_value(&text, "User"),
            Some(daemon_user),
            "{} works with rtd.service but does not run as User={daemon_user}: iceoryx2 0.10 creates the \
             daemon's files for their owner only, so a client of another user gets 'permission denied' \
             (docs/deployment.md)",
            unit.display()
        );
    }
}
