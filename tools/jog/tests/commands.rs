//! Every jog subcommand against the fake daemon (real iceoryx2 IPC, fake RT thread): accepted,
//! rejected with the daemon's reason (exit 1), human and `--json` output.

mod support;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rtd_ipc_types::{CommandKind, FaultBits};
use support::{FakeDaemon, JOG, json, stderr, stdout};

#[test]
fn mode_commands_accept_reject_and_address_every_joint() {
    let d = FakeDaemon::start("mode", &["shoulder", "wrist"]);

    // A move while disabled: the daemon's typed reason, exit 1.
    let o = d.jog(&["move", "0.5", "--rel", "--joint", "wrist"]);
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert!(
        stderr(&o).contains("wrist (1): move-to rejected: not allowed in mode disabled"),
        "{}",
        stderr(&o)
    );
    let o = d.jog(&["move", "0.5", "--rel", "--joint", "wrist", "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v = json(&o);
    assert_eq!(
        (v["accepted"].as_bool(), v["reason_code"].as_str()),
        (Some(false), Some("wrong-mode"))
    );

    // enable without a joint: every joint.
    let o = d.jog(&["enable"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let out = stdout(&o);
    assert!(
        out.contains("shoulder (0): enable accepted") && out.contains("wrist (1): enable accepted"),
        "{out}"
    );
    assert_eq!(d.shared.commands(CommandKind::Enable), [(0, 0.0), (1, 0.0)]);

    // Positional joint, by index, JSON.
    let o = d.jog(&["stop", "1", "--json"]);
    assert_eq!(o.status.code(), Some(0));
    let v = json(&o);
    assert_eq!(v["command"], "quick-stop");
    assert_eq!(v["results"][0]["name"], "wrist");
    assert_eq!(v["results"].as_array().map(Vec::len), Some(1));
    // Quick-stop of a stopped joint is rejected.
    let o = d.jog(&["stop", "wrist"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not allowed in mode quick-stop"),
        "{}",
        stderr(&o)
    );

    let o = d.jog(&["disable", "--joint", "shoulder"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");

    // clear: a latched fault goes away; enabling while faulted names the faults.
    d.shared
        .inject_fault
        .store(FaultBits::WATCHDOG.bits(), std::sync::atomic::Ordering::SeqCst);
    std::thread::sleep(Duration::from_millis(20));
    let o = d.jog(&["enable", "shoulder"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("faults latched: watchdog"), "{}", stderr(&o));
    let o = d.jog(&["clear", "shoulder", "--json"]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(json(&o)["accepted"], true);
    assert_eq!(d.jog(&["enable", "shoulder"]).status.code(), Some(0));
}

#[test]
fn joint_selection_errors_are_usage_errors() {
    let d = FakeDaemon::start("sel", &["shoulder", "wrist"]);
    let o = d.jog(&["home"]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(
        stderr(&o).contains("has 2 joints: name one with --joint"),
        "{}",
        stderr(&o)
    );
    let o = d.jog(&["enable", "elbow"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("no joint 'elbow' (the daemon has: 0=shoulder, 1=wrist)"),
        "{}",
        stderr(&o)
    );
    let o = d.jog(&["enable", "elbow", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(json(&o)["error"].as_str().unwrap().contains("no joint 'elbow'"));
    assert!(d.shared.log.lock().unwrap().is_empty(), "nothing was sent");
}

#[test]
fn home_then_move_absolute_and_wait_for_the_metrics() {
    let d = FakeDaemon::start("move", &["wrist"]);
    // Unhomed: absolute moves are rejected (after enabling).
    assert_eq!(d.jog(&["enable"]).status.code(), Some(0));
    let o = d.jog(&["move", "1.0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not homed"), "{}", stderr(&o));

    let o = d.jog(&["home", "--at", "0", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert_eq!(json(&o)["command"], "set-zero");

    // Outside the soft limits: the numbers of the reason are printed.
    let o = d.jog(&["move", "5"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("target 5 rad is outside the soft limits [-3, 3] rad"),
        "{}",
        stderr(&o)
    );

    // 0 -> 0.5 rad at 2 rad/s: the fake's profile takes 250 ms; its 5 ms lag never overshoots.
    let o = d.jog(&["move", "0.5", "--vel", "2", "--wait", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let v = json(&o);
    assert_eq!(v["status"], "settled");
    assert_eq!(v["target_rad"], 0.5);
    let duration = v["duration_s"].as_f64().unwrap();
    assert!((0.24..0.27).contains(&duration), "duration {duration}");
    let settling = v["settling_time_s"].as_f64().unwrap();
    assert!(
        settling >= duration && settling < duration + 0.05,
        "settling {settling}"
    );
    assert_eq!(v["overshoot_rad"], 0.0);
    assert!(v["final_error_rad"].as_f64().unwrap().abs() <= 0.005 * 0.5);
    // The fake's i_q is 50 A/rad of lag; at 2 rad/s the lag is ≈ 2 rad/s · 4 ms.
    let peak = v["peak_iq_a"].as_f64().unwrap();
    assert!((0.2..0.6).contains(&peak), "peak iq {peak}");
    assert_eq!(v["lost_samples"], 0);

    // Human form, relative back.
    let o = d.jog(&["move", "-0.5", "--rel", "--wait"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let out = stdout(&o);
    assert!(
        out.contains("move 0.5000 -> 0.0000 rad") && out.contains("settling ±0.5%"),
        "{out}"
    );

    // Without --wait: just the verdict.
    let o = d.jog(&["move", "0.1", "--json"]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(json(&o)["accepted"], true);
}

#[test]
fn a_fault_during_move_wait_exits_1() {
    let d = FakeDaemon::start("mfault", &["wrist"]);
    assert_eq!(d.jog(&["enable"]).status.code(), Some(0));
    let child = Command::new(JOG)
        .args([
            "move",
            "2.0",
            "--rel",
            "--vel",
            "1",
            "--wait",
            "--json",
            "--instance",
            &d.instance,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(400));
    d.shared.inject_fault.store(
        FaultBits::FOLLOWING_ERROR.bits(),
        std::sync::atomic::Ordering::SeqCst,
    );
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let v = json(&o);
    assert_eq!(v["status"], "faulted");
    assert_eq!(v["faults"][0], "following-error");
}

#[test]
fn status_table_and_json() {
    let d = FakeDaemon::start("status", &["shoulder", "wrist"]);
    let o = d.jog(&["status"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert!(lines[0].contains("MODE") && lines[0].contains("FAULTS"), "{out}");
    assert!(lines[1].contains("shoulder") && lines[1].contains("disabled") && lines[1].contains("0.25000"));
    assert!(lines[2].contains("wrist"));
    assert!(lines[3].starts_with("loop: period 1.000 ms"), "{out}");

    let o = d.jog(&["status", "--json"]);
    assert_eq!(o.status.code(), Some(0));
    let v = json(&o);
    assert_eq!(v["joints"].as_array().map(Vec::len), Some(2));
    assert_eq!(v["joints"][1]["name"], "wrist");
    assert_eq!(v["joints"][1]["mode"], "disabled");
    assert_eq!(v["joints"][0]["homed"], false);
    assert_eq!(v["daemon"]["period_ns"], 1_000_000);
    assert!(v["stats"]["lateness"]["p99_ns"].as_u64().is_some(), "{v}");
}

#[test]
fn watch_prints_frames_with_the_fault_history() {
    let d = FakeDaemon::start("watch", &["wrist"]);
    let child = Command::new(JOG)
        .args(["watch", "--for", "0.6", "--json", "--instance", &d.instance])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(250));
    d.shared
        .inject_fault
        .store(FaultBits::BUS_OFF.bits(), std::sync::atomic::Ordering::SeqCst);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let frames: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // ~20 Hz for 0.6 s (slack for a loaded machine).
    assert!((4..=14).contains(&frames.len()), "{} frames", frames.len());
    let last = frames.last().unwrap();
    assert_eq!(last["joints"][0]["mode"], "fault");
    assert_eq!(last["fault_history"][0]["to"][0], "bus-off");

    // Text mode on a pipe: plain frames, no escape codes.
    let o = d.jog(&["watch", "--for", "0.2"]);
    assert_eq!(o.status.code(), Some(0));
    let out = stdout(&o);
    assert!(!out.contains('\x1b'), "escape codes on a pipe");
    assert!(
        out.contains("fault history:") && out.contains("wrist: none -> bus-off"),
        "{out}"
    );
}

#[test]
fn jog_feeds_the_deadman_and_stops_on_sigint() {
    let d = FakeDaemon::start("jog", &["wrist"]);
    // Rejected while disabled.
    let o = d.jog(&["jog", "0.5"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("jog rejected: not allowed in mode disabled"),
        "{}",
        stderr(&o)
    );
    assert_eq!(d.jog(&["enable"]).status.code(), Some(0));

    // --for: renewals every 100 ms, then velocity 0.
    let o = d.jog(&["jog", "0.5", "--for", "0.5", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let v = json(&o);
    assert!(v["renewals"].as_u64().unwrap() >= 3, "{v}");
    let jogs = d.shared.commands(CommandKind::Jog);
    assert_eq!(jogs.last(), Some(&(0, 0.0)), "ends with a stop");
    assert!(jogs.iter().filter(|(_, v)| *v == 0.5).count() >= 3);
    // It moved: 0.5 rad/s for ~0.5 s from 0.25 rad.
    let p = v["position_rad"].as_f64().unwrap();
    assert!(p > 0.35, "position {p}");

    // Until Ctrl-C: SIGINT stops the joint cleanly.
    let child = Command::new(JOG)
        .args(["jog", "-0.3", "--instance", &d.instance])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let before = d.shared.commands(CommandKind::Jog).len();
    assert!(before > jogs.len(), "renewing while held");
    let t0 = Instant::now();
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    assert!(t0.elapsed() < Duration::from_secs(2));
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(stdout(&o).contains("stopped wrist (0)"), "{}", stdout(&o));
    assert_eq!(d.shared.commands(CommandKind::Jog).last(), Some(&(0, 0.0)));
}

#[test]
fn ctrl_c_during_move_wait_quick_stops_the_joint() {
    let d = FakeDaemon::start("mint", &["wrist"]);
    assert_eq!(d.jog(&["enable"]).status.code(), Some(0));
    let child = Command::new(JOG)
        .args([
            "move",
            "2.0",
            "--rel",
            "--vel",
            "0.5",
            "--wait",
            "--json",
            "--instance",
            &d.instance,
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let v = json(&o);
    assert_eq!(v["status"], "interrupted");
    assert_eq!(
        v["duration_s"],
        serde_json::Value::Null,
        "the profile never ended"
    );
    assert_eq!(d.shared.commands(CommandKind::QuickStop), [(0, 0.0)]);
    let o = d.jog(&["status", "--json"]);
    assert_eq!(json(&o)["joints"][0]["mode"], "quick-stop");
}
