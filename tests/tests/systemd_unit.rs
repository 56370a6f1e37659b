//! `systemd/rtd.service` against the daemon it starts: command lines, exit codes, RT rights.

use clap::Parser;
use rtd::cli::{Cli, EXIT_CONFIG};
use rtd::config::{Config, Mode};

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
