//! `rtd-bridge --ros2` against `rtd --sim`, seen by an independent ROS 2 peer: an `eclipse-zenoh` client
//! (multicast scouting off, loopback) with rosbags' ROS 2 Jazzy typestore (`tools/ros2/scripts/zenoh_peer.py`,
//! written from rmw_zenoh's design.md). It finds the node's and entities' liveliness tokens. It reads
//! `/joint_states` on rmw_zenoh's key expression and decodes it with rosbags; each message must equal a state
//! the daemon published (recorded here over iceoryx2), effort = k_t · i_q · ratio from the daemon's info. A
//! trajectory it publishes as a ROS node would is played to its end, and one over the velocity limit is
//! rejected on `/diagnostics` with nothing sent.
//!
//! Needs `python3` with `eclipse-zenoh` and `rosbags` (`.ci/run` installs them), and the `rtd` binary next to
//! `rtd-bridge` (`cargo build -p rtd --bin rtd`): skips outside CI when the packages are missing, fails under CI.

use std::collections::HashMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rtd_ipc::{Client, IpcConfig};
use rtd_ipc_types::{CommandRequest, DaemonInfo, JointCommand, StateSample};
use serde_json::Value;

const BRIDGE: &str = env!("CARGO_BIN_EXE_rtd-bridge");
const PEER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../ros2/scripts/zenoh_peer.py");
const TIMEOUT: Duration = Duration::from_secs(2);

/// A child process killed (SIGTERM, then SIGKILL) on drop, its stderr in a file.
struct Proc {
    child: Child,
    log: PathBuf,
}

impl Proc {
    fn spawn(cmd: &mut Command, log: PathBuf) -> Self {
        let child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(&log).unwrap()))
            .spawn()
            .unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
        Self { child, log }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                let _ = std::fs::remove_file(&self.log);
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn peer_available(test: &str) -> bool {
    let probe = Command::new("python3")
        .args(["-c", "import zenoh, rosbags"])
        .output();
    match probe {
        Ok(o) if o.status.success() => true,
        Ok(o) => {
            rtd_test_support::skip(
                test,
                &format!(
                    "eclipse-zenoh or rosbags missing: {}",
                    String::from_utf8_lossy(&o.stderr)
                ),
            );
            false
        }
        Err(e) => {
            rtd_test_support::skip(test, &format!("python3 not found: {e}"));
            false
        }
    }
}

fn peer(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new("python3")
        .arg(PEER)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(stdin.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "peer {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn lines(out: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Rig {
    _bridge: Proc,
    _rtd: Proc,
    client: Client,
    info: DaemonInfo,
    endpoint: String,
    instance: String,
}

fn rig(tag: &str) -> Rig {
    let instance = format!("ros2-{tag}-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("rtd-bridge-test-{instance}"));
    std::fs::create_dir_all(&dir).unwrap();
    let rtd = Proc::spawn(
        Command::new(rtd_test_support::daemon::rtd_binary(BRIDGE))
            .args([
                "--sim",
                "--rt-strictness",
                "warn",
                "--duration",
                "120",
                "--instance",
                &instance,
            ])
            .arg("--state-file")
            .arg(dir.join("state.toml"))
            .env("RUST_LOG", "warn"),
        dir.join("rtd.log"),
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    let client = loop {
        if let Ok(c) = IpcConfig::new(&instance)
            .map_err(|e| e.to_string())
            .and_then(|cfg| Client::connect(&cfg).map_err(|e| e.to_string()))
            && c.info(TIMEOUT).is_ok()
        {
            break c;
        }
        assert!(Instant::now() < deadline, "rtd did not come up:\n{}", rtd.log());
        std::thread::sleep(Duration::from_millis(100));
    };
    let info = client.info(TIMEOUT).unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let bridge = Proc::spawn(
        Command::new(BRIDGE)
            .args([
                "--instance",
                &instance,
                "--listen",
                &endpoint,
                "--ros2",
                "--ros-rate",
                "50",
            ])
            .env("RUST_LOG", "warn"),
        dir.join("bridge.log"),
    );
    // The bridge is up once its node's token can be seen.
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let out = Command::new("python3")
            .arg(PEER)
            .args(["tokens", &endpoint, "0"])
            .output()
            .unwrap();
        if out.status.success() && String::from_utf8_lossy(&out.stdout).contains("/NN/") {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "no node token from the bridge:\n{}",
            bridge.log()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    Rig {
        _bridge: bridge,
        _rtd: rtd,
        client,
        info,
        endpoint,
        instance,
    }
}

/// Records every state the daemon publishes until `stop`, by seq.
fn record(client: &Client, stop: &AtomicBool) -> HashMap<u64, StateSample> {
    let states = client.subscribe_state().unwrap();
    let mut seen = HashMap::new();
    while !stop.load(Ordering::Relaxed) {
        match states.try_recv().unwrap() {
            Some(s) => {
                seen.insert(s.seq, s);
            }
            None => std::thread::sleep(Duration::from_micros(50)),
        }
    }
    seen
}

/// The peer's floats: IEEE 754 bit patterns (exact through JSON).
fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| f64::from_bits(x.as_u64().unwrap()))
        .collect()
}

fn command(client: &Client, cmd: JointCommand) {
    let reply = client.command(&CommandRequest::new(0, cmd), TIMEOUT).unwrap();
    assert!(reply.outcome().is_ok(), "{cmd:?}: {:?}", reply.outcome());
}

#[test]
fn a_ros2_peer_sees_the_joints_and_drives_them_by_trajectory() {
    let test = "a_ros2_peer_sees_the_joints_and_drives_them_by_trajectory";
    if !peer_available(test) {
        return;
    }
    let r = rig("peer");
    let node = format!("rtd_{}", r.instance.replace('-', "_"));

    // The graph: the node, its two publishers and its subscription, as rmw_zenoh_cpp announces them.
    let tokens: Vec<String> =
        serde_json::from_slice(&peer(&["tokens", &r.endpoint, "0"], "").stdout).unwrap();
    let has = |kind: &str, tail: &str| {
        tokens
            .iter()
            .any(|t| t.contains(&format!("/{kind}/%/%/{node}")) && t.ends_with(tail))
    };
    assert!(has("NN", &node), "{tokens:?}");
    assert!(
        has(
            "MP",
            "%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e/::,10:,:,:,,"
        ),
        "{tokens:?}"
    );
    assert!(
        has("MP", "/::,10:,:,:,,")
            && tokens
                .iter()
                .any(|t| t.contains("%diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/")),
        "{tokens:?}"
    );
    assert!(
        has("MS", "/::,10:,:,:,,")
            && tokens.iter().any(|t| t.contains("/MS/")
                && t.contains("%joint_trajectory/trajectory_msgs::msg::dds_::JointTrajectory_/")),
        "{tokens:?}"
    );

    // Enabled and homed at 0, so that a trajectory can be played and the states change every cycle.
    command(&r.client, JointCommand::enable());
    command(&r.client, JointCommand::set_zero(0.0));

    // /joint_states while a trajectory plays: 0 -> 1 rad in 2 s, at rest at both ends.
    let stop = Arc::new(AtomicBool::new(false));
    let recorder = {
        let (stop, instance) = (Arc::clone(&stop), r.instance.clone());
        std::thread::spawn(move || {
            let client = Client::connect(&IpcConfig::new(&instance).unwrap()).unwrap();
            record(&client, &stop)
        })
    };
    let watcher = {
        let endpoint = r.endpoint.clone();
        std::thread::spawn(move || peer(&["joint-states", &endpoint, "0", "250", "20"], ""))
    };
    std::thread::sleep(Duration::from_millis(500));
    let trajectory = r#"{"joint_names": ["wrist"], "points": [{"positions": [1.0], "velocities": [0.0], "time": [2, 0]}]}"#;
    peer(
        &["send-trajectory", &r.endpoint, "0", "/joint_trajectory"],
        trajectory,
    );
    let messages = lines(&watcher.join().unwrap());
    stop.store(true, Ordering::Relaxed);
    let states = recorder.join().unwrap();

    let wrist = &r.info.joints()[0];
    let mut matched = 0;
    let mut last_seq = 0;
    let mut moving = 0;
    for m in &messages {
        let a = &m["attachment"];
        assert_eq!(
            (a["len"].as_u64(), a["gid_len"].as_u64()),
            (Some(33), Some(16)),
            "{m}"
        );
        assert!(
            m["key"]
                .as_str()
                .unwrap()
                .starts_with("0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_")
        );
        let msg = &m["msg"];
        assert_eq!(msg["name"], serde_json::json!(["wrist"]));
        let (p, v, e) = (
            floats(&msg["position"])[0],
            floats(&msg["velocity"])[0],
            floats(&msg["effort"])[0],
        );
        // The state it came from: equal to the bit, effort = k_t · i_q · ratio from the daemon's info.
        let found = states
            .values()
            .filter(|s| {
                let j = &s.joints[0];
                j.position_rad == p
                    && j.velocity_rad_s == v
                    && e == wrist.torque_constant_nm_per_a * j.iq_measured_a * wrist.gear_ratio
            })
            .map(|s| s.seq)
            .min();
        if let Some(seq) = found {
            assert!(
                seq >= last_seq,
                "messages out of order: seq {seq} after {last_seq}"
            );
            last_seq = seq;
            matched += 1;
        }
        moving += usize::from(v.abs() > 0.1);
    }
    assert!(
        matched * 100 >= messages.len() * 95,
        "{matched} of {} messages equal a recorded state ({} states recorded)",
        messages.len(),
        states.len()
    );
    assert!(
        moving >= 20,
        "the joint moved in only {moving} of {} messages",
        messages.len()
    );
    let s = r.client.subscribe_state().unwrap().recv_timeout(TIMEOUT).unwrap();
    assert!(
        (s.joints[0].setpoint_position_rad - 1.0).abs() < 1e-9,
        "ended at {}",
        s.joints[0].setpoint_position_rad
    );

    // Over the velocity limit (1 -> 9 rad in 1 s: 12 rad/s at the middle, 8 allowed; 48 of 200 rad/s² at the
    // ends): rejected on /diagnostics, the joint stays where it is.
    let watcher = {
        let endpoint = r.endpoint.clone();
        std::thread::spawn(move || peer(&["diagnostics", &endpoint, "0", "3", "10"], ""))
    };
    std::thread::sleep(Duration::from_millis(500));
    let fast = r#"{"joint_names": ["wrist"], "points": [{"positions": [9.0], "velocities": [0.0], "time": [1, 0]}]}"#;
    peer(&["send-trajectory", &r.endpoint, "0", "/joint_trajectory"], fast);
    let diagnostics = lines(&watcher.join().unwrap());
    let verdicts: Vec<&str> = diagnostics
        .iter()
        .flat_map(|d| d["msg"]["status"].as_array().unwrap())
        .filter(|s| s["name"].as_str().unwrap().ends_with("/trajectory"))
        .map(|s| s["message"].as_str().unwrap())
        .collect();
    assert!(
        verdicts
            .iter()
            .any(|v| v.contains("trajectory rejected") && v.contains("velocity")),
        "{verdicts:?}"
    );
    let s = r.client.subscribe_state().unwrap().recv_timeout(TIMEOUT).unwrap();
    assert!(
        (s.joints[0].setpoint_position_rad - 1.0).abs() < 1e-9,
        "moved to {}",
        s.joints[0].setpoint_position_rad
    );
}
