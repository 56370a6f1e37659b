//! `jog --remote` between two network namespaces the test makes (support/netns.rs): the vehicle runs `rtd
//! --sim` and `rtd-bridge`, the topside runs `jog --remote`, `rtd-log record --remote` and an independent
//! Python peer (`eclipse-zenoh` from PyPI, its own decoding: tools/bridge/peer/state_peer.py).
//!
//! - `enable`, `home` and the paper's move `move 4.712 --wait` from the topside meet the paper's goal
//!   (overshoot ≤ 0.5 %, settling ≤ 0.76 s; support/paper.rs's retry rule, as for the local e2e test), with
//!   the same output and exit codes as locally; the topside recording has 0 gaps at full rate; every state
//!   the Python peer decoded equals what the daemon published on the vehicle (read from shared memory by
//!   this test's own viewer).
//! - A cut link (the vehicle's veth down) while the topside streams: the joint comes to rest within its
//!   stream timeout and holds, the bridge passes nothing stale when the link is back, and serves again.
//!
//! Root, `ip`, the `rtd`, `rtd-bridge` and `rtd-log` binaries of the same build and `python3 -c 'import
//! zenoh'` are needed; without them the test says why and passes, except under CI, where it fails.

mod support;

use std::collections::HashMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc_types::{FaultBits, JointMode, MotionKind};
use support::netns::{ENDPOINT, Proc, Vehicle, sibling};
use support::paper::{Jogged, PAPER_MOVE_RAD, PERIOD_NS, WATCHDOG_NS, paper_move};
use support::{json, stderr, stdout};

const PEER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../bridge/peer/state_peer.py");

fn python_zenoh(test: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import zenoh"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        rtd_test_support::skip(
            test,
            "python3 with eclipse-zenoh is needed (pip install eclipse-zenoh)",
        );
    }
    ok
}

/// What the daemon published, by seq, read from shared memory in this process (the root namespace).
fn record_locally(instance: &str, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<HashMap<u64, (f64, u8)>> {
    let instance = instance.to_owned();
    std::thread::spawn(move || {
        let viewer = rtd_ipc::Viewer::connect(&rtd_ipc::IpcConfig::new(&instance).unwrap()).unwrap();
        let states = viewer.subscribe_state().unwrap();
        let mut seen = HashMap::new();
        while !stop.load(Ordering::Relaxed) {
            while let Ok(Some(s)) = states.try_recv() {
                let j = s.joints[0];
                seen.insert(s.seq, (j.position_rad, j.mode().map_or(255, |m| m as u8)));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        seen
    })
}

#[test]
fn the_paper_move_from_the_topside_meets_the_goal_and_the_peers_agree() {
    const TEST: &str = "remote_netns::the_paper_move_from_the_topside";
    if !python_zenoh(TEST) {
        return;
    }
    let Some(v) = Vehicle::start(TEST, &["--rate", "full"]) else {
        return;
    };
    let stop = Arc::new(AtomicBool::new(false));
    let local = record_locally(&v.instance, Arc::clone(&stop));

    let o = v.remote_jog(&["status"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}\n{}", v.bridge_log());
    let out = stdout(&o);
    assert!(
        out.contains("wrist") && out.contains("disabled") && out.contains("not-homed"),
        "{out}"
    );

    let rec = v.dir.join("topside.mcap");
    let mut recorder = Proc(
        v.topside(&sibling("rtd-log", "RTD_LOG_BIN"))
            .args([
                "record",
                "--json",
                "--remote",
                ENDPOINT,
                "--instance",
                &v.instance,
                "--priority",
                "0",
            ])
            .arg("--out")
            .arg(&rec)
            .args(["--duration", "12"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("rtd-log runs"),
    );
    let peer = v
        .topside(Path::new("python3"))
        .args([
            PEER,
            "--connect",
            ENDPOINT,
            "--instance",
            &v.instance,
            "--seconds",
            "6",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the python peer runs");

    let (since_seq, _) = v.seq_and_overruns();
    let o = v.remote_jog(&["enable"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(
        stdout(&o).contains("wrist (0): enable accepted"),
        "{}",
        stdout(&o)
    );
    // Unhomed: the daemon's typed rejection, through the bridge, exit 1.
    let o = v.remote_jog(&["move", "1.0", "--wait", "--json"]);
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert_eq!(json(&o)["reason_code"], "not-homed");
    v.ok_unless_stalled(&["home"], since_seq);

    let m = paper_move(&v);
    eprintln!("the paper's move through the bridge: {m}");
    let o = v.remote_jog(&["status", "--json"]);
    let s = json(&o);
    assert!(
        (s["joints"][0]["position_rad"].as_f64().unwrap() - PAPER_MOVE_RAD).abs() < 0.01,
        "{s}"
    );
    assert!(
        s["stats"]["cycles"].as_u64().unwrap() > 100,
        "daemon stats through the bridge: {s}"
    );

    let peer = peer.wait_with_output().unwrap();
    assert!(peer.status.success(), "python peer: {}", stderr(&peer));
    let p = json(&peer);
    stop.store(true, Ordering::Relaxed);
    let local = local.join().unwrap();
    let samples = p["samples"].as_array().unwrap();
    assert!(
        samples.len() > 3000,
        "the peer decoded {} states in 6 s",
        samples.len()
    );
    assert_eq!(p["malformed"], 0, "{}", p["errors"]);
    assert_eq!(p["bridge_seq_gaps"], 0, "the peer lost states at full rate");
    assert_eq!(p["seq_not_increasing"], 0);
    let mut compared = 0;
    for s in samples {
        let seq = s[0].as_u64().unwrap();
        if let Some((position, mode)) = local.get(&seq) {
            assert_eq!(
                f64::from_bits(s[1].as_u64().unwrap()),
                *position,
                "seq {seq}: the peer's position (exact: its bit pattern)"
            );
            let m = JointMode::try_from(*mode).map(JointMode::as_str).unwrap_or("?");
            assert_eq!(
                s[2].as_str().unwrap().replace('_', "-"),
                m.replace('_', "-"),
                "seq {seq}: mode"
            );
            compared += 1;
        }
    }
    assert!(
        compared * 10 >= samples.len() * 9,
        "compared {compared} of {} states",
        samples.len()
    );

    let rec_out = recorder.output();
    let r = json(&rec_out);
    eprintln!("topside recorder: {r}");
    assert!(r["samples"].as_u64().unwrap() > 5000, "{r}");
    assert_eq!(r["gaps"], 0, "the topside recording at full rate: {r}");
}

#[test]
fn a_cut_link_brings_the_streamed_joint_to_rest_and_the_bridge_serves_again() {
    const TEST: &str = "remote_netns::a_cut_link";
    let Some(v) = Vehicle::start(TEST, &[]) else {
        return;
    };
    if let Err(stall) = cut_link(&v) {
        // The simulated board's watchdog (or the daemon's timing fault) latched after an RT stall in the
        // cut's own window, longer than the watchdog: the machine, not the bridge. Once more, on a fresh rig.
        eprintln!(
            "the joint faulted after an RT stall in the cut's window ({stall}): once more on a fresh rig"
        );
        drop(v);
        let v = Vehicle::start(TEST, &[]).expect("the rig came up a moment ago");
        if let Err(stall) = cut_link(&v) {
            panic!(
                "retry: the joint faulted again after an RT stall ({stall})\n{}",
                v.log()
            );
        }
    }
}

/// Stream from the topside, cut the link, check rest and hold, bring the link back. `Err(evidence)` if the
/// joint faulted on the watchdog or timing after an RT stall in the window that explains it; any other
/// failure panics.
fn cut_link(v: &Vehicle) -> Result<(), String> {
    for args in [&["enable"][..], &["home"]] {
        let o = v.remote_jog(args);
        assert_eq!(o.status.code(), Some(0), "{o:?}\n{}", v.bridge_log());
    }
    // A 20 s slow sine from the topside (jog stream), cut after 2 s.
    let csv = v.dir.join("sine.csv");
    let mut text = String::from("t,wrist\n");
    for i in 0..=2000 {
        let t = f64::from(i) * 0.01;
        text.push_str(&format!("{t},{}\n", 0.5 * (t * 1.0).sin()));
    }
    std::fs::write(&csv, text).unwrap();
    let streamer = v
        .topside(Path::new(support::JOG))
        .arg("stream")
        .arg(&csv)
        .args(["--remote", ENDPOINT, "--instance", &v.instance])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut streamer = Proc(streamer);

    let viewer = rtd_ipc::Viewer::connect(&rtd_ipc::IpcConfig::new(&v.instance).unwrap()).unwrap();
    let states = viewer.subscribe_state().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let first_seq = states.recv_timeout(Duration::from_secs(2)).unwrap().seq;
    loop {
        let s = states.recv_timeout(Duration::from_secs(2)).unwrap();
        if let Some(stall) = stalled_fault(v, &s, first_seq) {
            return Err(stall);
        }
        if s.joints[0].motion() == Ok(MotionKind::Stream) && s.joints[0].velocity_rad_s.abs() > 0.1 {
            break;
        }
        if Instant::now() >= deadline {
            let out = streamer.output();
            panic!(
                "the joint never followed the remote stream: {:?}\njog stream: {out:?}\n{}",
                s.joints[0],
                v.bridge_log()
            );
        }
    }
    std::thread::sleep(Duration::from_millis(1500));
    let _ = states.latest();
    v.ns.link(false);
    let cut = states.recv_timeout(Duration::from_secs(1)).unwrap();
    // The stream timeout of config/sim.toml (command_timeout_ms = 100), then the ramp to rest at the joint's
    // acceleration limit: at rest within 100 ms + |v| / a_max (+ 100 ms for the ramp's end and the VM).
    let v_cut = cut.joints[0].velocity_rad_s.abs();
    let bound_ns = ((0.1 + v_cut / 200.0 + 0.1) * 1e9) as u64;
    let mut rest_at = None;
    let hold_until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < hold_until {
        let s = states.recv_timeout(Duration::from_secs(1)).unwrap();
        let j = s.joints[0];
        let resting = j.setpoint_velocity_rad_s == 0.0 && j.motion() != Ok(MotionKind::Stream);
        match (rest_at, resting) {
            (None, true) => rest_at = Some(s.t_ns),
            (Some(_), false) => panic!("moved again after coming to rest while the link was down: {j:?}"),
            _ => {}
        }
        if let Some(stall) = stalled_fault(v, &s, cut.seq.saturating_sub(100)) {
            return Err(stall);
        }
        assert_eq!(
            j.mode(),
            Ok(JointMode::Enabled),
            "the joint holds, enabled: {j:?}"
        );
    }
    let rest_at = rest_at.expect("the joint came to rest");
    assert!(
        rest_at - cut.t_ns <= bound_ns,
        "at rest {} ms after the cut (bound {} ms)",
        (rest_at - cut.t_ns) / 1_000_000,
        bound_ns / 1_000_000
    );
    // The newest state (a drained queue waits for the next one).
    let current = || {
        states
            .latest()
            .unwrap()
            .unwrap_or_else(|| states.recv_timeout(Duration::from_secs(1)).unwrap())
    };
    let held = current().joints[0].position_rad;

    v.ns.link(true);
    // The bridge serves again once the link is back (Zenoh's own reconnection on both sides).
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let o = v.remote_jog(&["status", "--json", "--timeout", "3"]);
        if o.status.code() == Some(0) {
            let s = json(&o);
            assert!(
                (s["joints"][0]["position_rad"].as_f64().unwrap() - held).abs() < 0.01,
                "{s}"
            );
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the bridge did not serve again: {o:?}\n{}",
            v.bridge_log()
        );
    }
    // The streamer gave up while the link was down (no state within its timeout), exit 1; nothing it queued
    // moved the joint after the link came back.
    let out = streamer.output();
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let now = current().joints[0];
    assert!(
        (now.position_rad - held).abs() < 0.01,
        "moved after the link came back: {now:?}"
    );
    Ok(())
}

/// `Some(evidence)` if joint `j` latched a watchdog or timing fault that an RT stall logged in cycles
/// `from_seq..=to_seq` explains; `None` if it has no fault; panics on a fault nothing explains.
/// (`overruns`: the daemon's count at `to_seq`, from the state; its log is written every 20 ms from another
/// thread, so the test waits, bounded, until the log holds that many.)
fn stalled_fault(v: &Vehicle, s: &rtd_ipc_types::StateSample, from_seq: u64) -> Option<String> {
    let j = &s.joints[0];
    if j.faults.is_empty() {
        return None;
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    while (v.logged_overruns().len() as u64) < s.overruns && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let stalls = v.stalls_between(from_seq, s.seq);
    let explained = (j.faults.contains(FaultBits::WATCHDOG)
        && stalls.longest_away_ns() + PERIOD_NS > WATCHDOG_NS)
        || (j.faults.contains(FaultBits::TIMING) && stalls.longest_away_ns() > 0);
    assert!(
        explained,
        "faults {} latched and no RT stall explains them ({}): {j:?}\n{}",
        j.faults,
        stalls.evidence(),
        v.log()
    );
    Some(stalls.evidence())
}
