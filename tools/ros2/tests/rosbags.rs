//! rtd-ros2's CDR against an independent implementation: rosbags' ROS 2 Jazzy typestore (Python) reads the
//! JointState and DiagnosticArray we write, writes the JointTrajectory messages we read, and computes the
//! RIHS01 hashes we embed. Nothing on the checking side is ours.
//!
//! Needs `python3` with `rosbags` (`.ci/run` installs it): skips outside CI when it is missing, fails under CI.

use std::io::Write;
use std::process::{Command, Stdio};

use rtd_ipc_types::{DaemonInfo, FixedStr, StateSample};
use rtd_ros2::msg::{self, DiagnosticArray, JointState, JointTrajectory, Time};
use rtd_ros2::status::{TrajectoryVerdict, diagnostics};
use serde_json::{Value, json};

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/rosbags_peer.py");

/// Runs the peer; `None` (after the skip rule) when python3 or rosbags is missing.
fn peer(test: &str, args: &[&str], stdin: Option<&str>) -> Option<String> {
    let child = Command::new("python3")
        .arg(SCRIPT)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let Ok(mut child) = child else {
        rtd_test_support::skip(test, "python3 is not installed");
        return None;
    };
    let mut input = child.stdin.take().unwrap();
    input.write_all(stdin.unwrap_or("").as_bytes()).unwrap();
    drop(input);
    let out = child.wait_with_output().unwrap();
    if out.status.code() == Some(3) {
        rtd_test_support::skip(test, &String::from_utf8_lossy(&out.stderr));
        return None;
    }
    assert!(
        out.status.success(),
        "peer failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8(out.stdout).unwrap())
}

/// The peer's floats: IEEE 754 bit patterns (exact through JSON).
fn bits(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| f64::from_bits(x.as_u64().unwrap()))
        .collect()
}

fn decode(test: &str, typename: &str, payload: &[u8]) -> Option<Value> {
    let dir = std::env::temp_dir().join(format!("rtd-ros2-{test}-{}", std::process::id()));
    std::fs::write(&dir, payload).unwrap();
    let out = peer(test, &["decode", typename, dir.to_str().unwrap()], None);
    let _ = std::fs::remove_file(&dir);
    out.map(|s| serde_json::from_str(&s).unwrap())
}

#[test]
fn embedded_type_hashes_are_rosbags_rihs01() {
    let Some(out) = peer("embedded_type_hashes_are_rosbags_rihs01", &["hashes"], None) else {
        return;
    };
    let hashes: Value = serde_json::from_str(&out).unwrap();
    for t in msg::ALL {
        assert_eq!(hashes[t.name], t.hash, "{}", t.name);
    }
}

fn three_joints() -> (DaemonInfo, StateSample) {
    let mut info = DaemonInfo::EMPTY;
    info.joint_count = 3;
    // Names of 1, 5 and 9 bytes (one of them not ASCII) move every following field's alignment.
    for (i, (name, kt, ratio)) in [
        ("a", 0.132, 80.0),
        ("wrïst", 0.2, 100.0),
        ("elbow_123", 0.05, 50.0),
    ]
    .into_iter()
    .enumerate()
    {
        info.joints[i].name = FixedStr::new(name).unwrap();
        info.joints[i].torque_constant_nm_per_a = kt;
        info.joints[i].gear_ratio = ratio;
    }
    let mut state = StateSample::ZERO;
    state.joint_count = 3;
    for (i, j) in state.joints_mut().iter_mut().enumerate() {
        let x = i as f64 + 1.0;
        j.position_rad = 0.1 * x + 1e-13;
        j.velocity_rad_s = -0.37 * x;
        j.iq_measured_a = 1.25 * x;
    }
    (info, state)
}

#[test]
fn rosbags_reads_our_joint_state() {
    let (info, state) = three_joints();
    let stamp = Time {
        sec: 1_766_000_000,
        nanosec: 123_456_789,
    };
    let ours = JointState::from_state(&info, &state, stamp);
    let Some(theirs) = decode(
        "rosbags_reads_our_joint_state",
        msg::JOINT_STATE.name,
        &ours.to_cdr(),
    ) else {
        return;
    };
    assert_eq!(
        theirs["header"]["stamp"],
        json!({"sec": 1_766_000_000, "nanosec": 123_456_789})
    );
    assert_eq!(theirs["header"]["frame_id"], "");
    assert_eq!(theirs["name"], json!(["a", "wrïst", "elbow_123"]));
    let floats = |k: &str| -> Vec<f64> { bits(&theirs[k]) };
    assert_eq!(floats("position"), ours.position);
    assert_eq!(floats("velocity"), ours.velocity);
    // effort = k_t · i_q · ratio, exact to the bit as written.
    assert_eq!(
        floats("effort"),
        vec![0.132 * 1.25 * 80.0, 0.2 * 2.5 * 100.0, 0.05 * 3.75 * 50.0]
    );
}

#[test]
fn we_read_rosbags_joint_trajectories() {
    let specs = [
        json!({"stamp": [0, 0], "frame_id": "", "joint_names": ["wrist"],
               "points": [{"positions": [1.5], "velocities": [0.0], "accelerations": [], "effort": [],
                           "time": [2, 500000000]}]}),
        // Several joints and points, every vector filled, a frame id that moves the alignment.
        json!({"stamp": [17, 42], "frame_id": "base_link", "joint_names": ["j1", "j22", "j333"],
               "points": [
                   {"positions": [0.1, 0.2, 0.3], "velocities": [1.0, -1.0, 0.5],
                    "accelerations": [0.25, 0.0, -0.125], "effort": [3.0, 2.0, 1.0], "time": [0, 1]},
                   {"positions": [-0.1, 1e-300, 7.0], "velocities": [0.0, 0.0, 0.0],
                    "accelerations": [0.0, 0.0, 0.0], "effort": [], "time": [1, 999999999]}]}),
        // No points at all.
        json!({"stamp": [0, 0], "frame_id": "x", "joint_names": [], "points": []}),
    ];
    for spec in specs {
        let Some(hex) = peer(
            "we_read_rosbags_joint_trajectories",
            &["encode-trajectory"],
            Some(&spec.to_string()),
        ) else {
            return;
        };
        let hex = hex.trim();
        let bytes: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        let t = JointTrajectory::from_cdr(&bytes).unwrap_or_else(|e| panic!("{spec}: {e}"));
        assert_eq!(t.header.stamp.sec, spec["stamp"][0].as_i64().unwrap() as i32);
        assert_eq!(
            u64::from(t.header.stamp.nanosec),
            spec["stamp"][1].as_u64().unwrap()
        );
        assert_eq!(t.header.frame_id, spec["frame_id"].as_str().unwrap());
        let names: Vec<&str> = spec["joint_names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(t.joint_names, names);
        let points = spec["points"].as_array().unwrap();
        assert_eq!(t.points.len(), points.len());
        for (ours, theirs) in t.points.iter().zip(points) {
            let f = |k: &str| -> Vec<f64> {
                theirs[k]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            assert_eq!(ours.positions, f("positions"));
            assert_eq!(ours.velocities, f("velocities"));
            assert_eq!(ours.accelerations, f("accelerations"));
            assert_eq!(ours.effort, f("effort"));
            assert_eq!(
                i64::from(ours.time_from_start.sec),
                theirs["time"][0].as_i64().unwrap()
            );
            assert_eq!(
                u64::from(ours.time_from_start.nanosec),
                theirs["time"][1].as_u64().unwrap()
            );
        }
    }
}

#[test]
fn rosbags_reads_our_diagnostics() {
    let (info, mut state) = three_joints();
    state.joints[1].set_mode(rtd_ipc_types::JointMode::Enabled);
    let verdict = TrajectoryVerdict::Rejected("joint 'x' is not one of the daemon's joints".into());
    let ours: DiagnosticArray = diagnostics(&info, &state, "arm", &verdict, Time { sec: 5, nanosec: 6 });
    let Some(theirs) = decode(
        "rosbags_reads_our_diagnostics",
        msg::DIAGNOSTIC_ARRAY.name,
        &ours.to_cdr(),
    ) else {
        return;
    };
    let status = theirs["status"].as_array().unwrap();
    assert_eq!(status.len(), ours.status.len());
    for (o, t) in ours.status.iter().zip(status) {
        assert_eq!(t["level"], o.level as u8);
        assert_eq!(t["name"], o.name.as_str());
        assert_eq!(t["message"], o.message.as_str());
        assert_eq!(t["hardware_id"], o.hardware_id.as_str());
        let values = t["values"].as_array().unwrap();
        assert_eq!(values.len(), o.values.len());
        for (kv, tv) in o.values.iter().zip(values) {
            assert_eq!(
                (tv["key"].as_str().unwrap(), tv["value"].as_str().unwrap()),
                (kv.key.as_str(), kv.value.as_str())
            );
        }
    }
    assert_eq!(status[1]["message"], "enabled, idle");
}
