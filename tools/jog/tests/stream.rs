//! `jog stream FILE.csv`: a bad file is exit 2 naming line and column (before anything is sent), and a good
//! one played against `rtd --sim` leaves the joint at the file's last position with one setpoint applied per
//! cycle.
//!
//! The `rtd --sim` test needs the daemon binary built (`cargo build -p rtd --bin rtd`, or `RTD_BIN`).

mod support;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rtd_ipc::{IpcConfig, Subscription, Viewer};
use rtd_ipc_types::{MotionKind, StateSample};
use support::sim::{Sim, counters_after};
use support::{FakeDaemon, jog, json, stderr, unique_instance};

/// Writes `text` to a file of its own and returns its path.
fn file(tag: &str, text: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!("jog-stream-{}.csv", unique_instance(tag)));
    std::fs::write(&path, text).unwrap();
    path
}

/// `jog stream <text as a file>` on `instance`: (exit code, stderr).
fn stream(instance: &str, tag: &str, text: &str) -> (Option<i32>, String) {
    let path = file(tag, text);
    let o = jog(instance, &["stream", path.to_str().unwrap()]);
    let _ = std::fs::remove_file(&path);
    (o.status.code(), stderr(&o))
}

#[test]
fn a_bad_cell_or_time_is_exit_2_naming_line_and_column_before_connecting() {
    // No daemon on this instance: the file is judged before jog connects.
    let instance = unique_instance("nodaemon");
    let (code, err) = stream(&instance, "nan", "t,wrist\n0,0\n0.1,0.01\n0.2,zero\n");
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("line 4, column 2") && err.contains("\"zero\" is not a finite number"),
        "{err}"
    );
    let (code, err) = stream(&instance, "time", "t,wrist\n0,0\n0.2,0.01\n# back\n0.2,0.02\n");
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("line 5, column 1") && err.contains("t = 0.2 s is not after"),
        "{err}"
    );
    let (code, err) = stream(&instance, "missing", "");
    assert_eq!(code, Some(2), "{err}");
}

#[test]
fn a_position_outside_the_soft_limits_is_exit_2_and_nothing_is_claimed() {
    let d = FakeDaemon::start("limits", &["wrist"]);
    let over = support::LIMIT_RAD + 0.5;
    let (code, err) = stream(&d.instance, "limits", &format!("t,wrist\n0,0\n10,{over}\n"));
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("line 3, column 2")
            && err.contains(&format!(
                "position {over} rad is outside joint wrist's soft limits"
            )),
        "{err}"
    );
    let (code, err) = stream(&d.instance, "vel", "t,0\n0,0\n0.1,1.0\n");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("line 3, column 2") && err.contains("rad/s"), "{err}");
    assert!(
        d.shared
            .commands(rtd_ipc_types::CommandKind::StreamClaim)
            .is_empty(),
        "a bad file claimed a stream"
    );
}

#[test]
fn a_played_file_claims_and_releases_the_stream_and_a_held_one_is_refused_with_its_reason() {
    use rtd_ipc_types::CommandKind;
    let d = FakeDaemon::start("claims", &["wrist", "elbow"]);
    assert_eq!(d.jog(&["enable"]).status.code(), Some(0));
    for j in ["wrist", "elbow"] {
        assert_eq!(d.jog(&["home", "--joint", j]).status.code(), Some(0));
    }
    let text = "t,elbow,0\n0,0,0\n0.1,0.05,-0.05\n0.2,0.1,-0.1\n";
    let path = file("claims", text);
    let o = d.jog(&["stream", path.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(
        (v["joints"][0].as_u64(), v["joints"][1].as_u64()),
        (Some(1), Some(0)),
        "{v}"
    );
    let claims: Vec<u16> = d.shared.joints_of(CommandKind::StreamClaim);
    let releases: Vec<u16> = d.shared.joints_of(CommandKind::StreamRelease);
    assert_eq!((claims, releases), (vec![1, 0], vec![1, 0]));
    let samples = v["samples"].as_u64().unwrap();
    assert!(samples >= 100, "{v}");

    // Another planner holds elbow: refused with the holder's id, exit 1, wrist's claim given back.
    let holder = rtd_ipc::Client::connect(&IpcConfig::new(&d.instance).unwrap()).unwrap();
    assert_eq!(
        holder
            .claim_stream(1, false, Duration::from_secs(2))
            .unwrap()
            .outcome(),
        Ok(())
    );
    let text = "t,0,elbow\n0,-0.1,0.1\n0.1,-0.1,0.1\n";
    let (code, err) = stream(&d.instance, "held", text);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "elbow (1): stream-claim rejected: client {:#x} holds",
            holder.id()
        )),
        "{err}"
    );
    let releases: Vec<u16> = d.shared.joints_of(CommandKind::StreamRelease);
    assert_eq!(releases, vec![1, 0, 0], "wrist's claim was not given back");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_good_file_played_against_rtd_sim_ends_at_its_last_position() {
    let sim = Sim::start("stream");
    let config = IpcConfig::new(&sim.instance).unwrap();
    let viewer = Viewer::connect(&config).unwrap();
    let states = viewer.subscribe_state().unwrap();
    let stats = viewer.subscribe_stats().unwrap();
    let floor = viewer.info(Duration::from_secs(2)).unwrap().joints()[0].following_error_min_rad;

    // Not enabled: said so, exit 1, nothing sent.
    let text = "t,wrist\n0,0\n0.4,0.1\n0.8,0.2\n1.0,0.2\n";
    let (code, err) = stream(&sim.instance, "off", text);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("disabled: enable it first"), "{err}");

    sim.ok(&["enable"]);
    sim.ok(&["home"]);
    let before_seq = states.recv_timeout(Duration::from_secs(2)).unwrap().seq;
    let before = counters_after(&stats, before_seq);
    let path = file("good", text);
    let o = sim.ok(&["stream", path.to_str().unwrap(), "--json"]);
    let _ = std::fs::remove_file(&path);
    let v = json(&o);
    let after_seq = states.latest().unwrap().unwrap().seq;
    let after = counters_after(&stats, after_seq);
    let applied = after.setpoints_applied - before.setpoints_applied;
    let samples = v["samples"].as_u64().unwrap();
    let cycles = v["cycles"].as_u64().unwrap();
    println!(
        "{v}\napplied {applied}, late {}, passed over {}, refused {}",
        after.setpoints_late - before.setpoints_late,
        after.setpoints_superseded - before.setpoints_superseded,
        after.setpoints_refused - before.setpoints_refused
    );
    assert_eq!(v["accepted"], true, "{v}");
    // One second of trajectory at 1 kHz: about 1000 cycles, each answered unless jog was away.
    assert!((900..=1300).contains(&cycles), "{v}");
    assert!(samples <= cycles && samples * 10 >= cycles * 8, "{v}");
    assert!(
        applied <= samples && applied * 10 >= samples * 9,
        "applied {applied} of {samples}"
    );
    assert_eq!(after.setpoints_refused, before.setpoints_refused);

    // The joint ends at the file's last position (within the following-error floor).
    let s = states.latest().unwrap().unwrap();
    let j = s.joints()[0];
    assert!(
        (j.position_rad - 0.2).abs() < floor && (j.setpoint_position_rad - 0.2).abs() < 1e-9,
        "position {} rad, setpoint {} rad",
        j.position_rad,
        j.setpoint_position_rad
    );
}

/// Waits until joint 0 of the state shows `motion`.
fn wait_for_motion(states: &Subscription<StateSample>, motion: MotionKind) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while states
        .latest()
        .unwrap()
        .is_none_or(|s| s.joints()[0].motion() != Ok(motion))
    {
        assert!(Instant::now() < deadline, "the joint never showed {motion:?}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_stream_the_daemon_stops_taking_ends_early_with_exit_1() {
    let sim = Sim::start("broken");
    let config = IpcConfig::new(&sim.instance).unwrap();
    let viewer = Viewer::connect(&config).unwrap();
    let states = viewer.subscribe_state().unwrap();
    sim.ok(&["enable"]);
    sim.ok(&["home"]);
    let path = file("hold", "t,wrist\n0,0\n20,0\n");
    let spawn = || {
        Command::new(support::JOG)
            .args(["stream", path.to_str().unwrap(), "--instance", &sim.instance])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };

    // jog is away longer than the stream timeout (100 ms): the joint ramps to rest, and jog says so when it
    // is back instead of streaming on as if it were followed.
    let child = spawn();
    wait_for_motion(&states, MotionKind::Stream);
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-STOP", &pid])
            .status()
            .unwrap()
            .success()
    );
    std::thread::sleep(Duration::from_millis(400));
    assert!(
        Command::new("kill")
            .args(["-CONT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("does not follow the stream"),
        "{}",
        stderr(&o)
    );

    // A quick-stop while streaming: the joint leaves enabled, jog ends and says so.
    sim.ok(&["enable"]);
    let child = spawn();
    wait_for_motion(&states, MotionKind::Stream);
    sim.ok(&["stop"]);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("left enabled"), "{}", stderr(&o));
    let _ = std::fs::remove_file(&path);
}
