//! The two example programs, built by `cargo test`, run against the fake daemon.

mod support;

use std::process::Command;

use rtd_ipc_types::CommandKind;
use support::{FakeDaemon, example_path, stderr, stdout};

#[test]
fn planner_streams_a_sweep_and_reports_it() {
    let d = FakeDaemon::start("planner", &["wrist"]);
    let o = Command::new(example_path("planner"))
        .args([
            "--instance",
            &d.instance,
            "--seconds",
            "0.6",
            "--f0",
            "1",
            "--f1",
            "3",
        ])
        .output()
        .expect("the planner example is built by cargo test");
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let out = stdout(&o);
    assert!(
        out.contains("enabled wrist") && out.contains("streamed "),
        "{out}"
    );
    // Every setpoint came on the setpoint service from the stream's holder; none as a command.
    let setpoints = d.shared.setpoints.load(std::sync::atomic::Ordering::SeqCst);
    assert!(setpoints > 100, "{setpoints} setpoints");
    assert_eq!(
        d.shared
            .setpoints_refused
            .load(std::sync::atomic::Ordering::SeqCst),
        0
    );
    assert_eq!(d.shared.commands(CommandKind::StreamClaim).len(), 1);
    assert_eq!(d.shared.commands(CommandKind::StreamRelease).len(), 1);
    assert!(d.shared.commands(CommandKind::Stream).is_empty());
    let hz: f64 = out
        .split('(')
        .nth(1)
        .and_then(|s| s.split(" Hz").next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no rate in {out}"));
    assert!(hz > 100.0, "{hz} Hz");
}

#[test]
fn subscriber_prints_state_lines() {
    let d = FakeDaemon::start("sub", &["shoulder", "wrist"]);
    let o = Command::new(example_path("subscriber"))
        .args(["--instance", &d.instance, "--count", "3", "--every", "10"])
        .output()
        .expect("the subscriber example is built by cargo test");
    assert_eq!(o.status.code(), Some(0), "{o:?} {}", stderr(&o));
    let out = stdout(&o);
    let rows: Vec<&str> = out.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows.len(), 6, "{out}");
    assert!(rows[0].contains(" shoulder disabled 0.250000 "), "{out}");
    assert!(rows[1].contains(" wrist "), "{out}");
    assert!(out.contains("# 3 lines"), "{out}");
}
