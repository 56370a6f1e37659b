//! Writes the seed inputs of every fuzz target into `<dir>/<target>/` (default `fuzz/seeds`), from real
//! frames, configurations and files: the CAN golden frames (`drivers/can/tests/golden_frames.txt`), the
//! shipped configurations (`config/*.toml`), valid commands of every kind, command scripts of the paper's
//! experiment, a state file written by `rtd::persist::save`, and a recording written by rtd-log's
//! `RecordingWriter`. The committed corpora are these seeds after fuzzing and `cargo fuzz cmin`.
//!
//! `cargo run -p rtd-fuzz-targets --example seeds [-- DIR]`

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rtd::engine::HomingRecord;
use rtd_can::CanFrame;
use rtd_can::bus::udp::wire;
use rtd_ipc_types::{CommandRequest, JointCommand, MoveTarget};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn write(dir: &Path, target: &str, name: &str, data: &[u8]) {
    let d = dir.join(target);
    std::fs::create_dir_all(&d).expect("seed dir");
    std::fs::write(d.join(name), data).expect("write seed");
}

/// The golden frames, candump style `id#data`.
fn golden_frames() -> Vec<CanFrame> {
    let text =
        std::fs::read_to_string(root().join("drivers/can/tests/golden_frames.txt")).expect("golden frames");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let word = l.split_whitespace().next().expect("a frame");
            let (id, data) = word.split_once('#').expect("id#data");
            let bytes: Vec<u8> = (0..data.len() / 2)
                .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).expect("hex"))
                .collect();
            CanFrame::new(u16::from_str_radix(id, 16).expect("hex id"), &bytes).expect("frame")
        })
        .collect()
}

fn can_seeds(dir: &Path, frames: &[CanFrame]) {
    for (i, f) in frames.iter().enumerate() {
        let mut d = vec![0u8];
        d.extend_from_slice(&f.id().to_le_bytes());
        d.push(f.len() as u8);
        d.push(0);
        d.extend_from_slice(f.raw_data());
        write(dir, "can_frame", &format!("golden-{i}"), &d);
    }
    // Encode mode: one message of each kind, fields from plain values.
    for kind in 0..5u8 {
        let mut d = vec![1, kind, 2, 7];
        d.extend_from_slice(&1.5f32.to_le_bytes());
        d.extend_from_slice(&48.0f32.to_le_bytes());
        d.extend_from_slice(&[1, 0x11, 20, 0]);
        write(dir, "can_frame", &format!("encode-{kind}"), &d);
    }
}

fn udp_seeds(dir: &Path, frames: &[CanFrame]) {
    let mut out = [0u8; 256];
    for (i, f) in frames.iter().enumerate() {
        let n = wire::encode_datagram(i as u8, std::slice::from_ref(f), &mut out).expect("fits");
        write(dir, "udp_datagram", &format!("golden-{i}"), &out[..n]);
    }
    let n = wire::encode_datagram(42, frames, &mut out).expect("fits");
    write(dir, "udp_datagram", "golden-all", &out[..n]);
    write(dir, "udp_datagram", "empty", &[2, 0, 0, 0, 0]);
    // An error frame (CAN_ERR_FLAG | CAN_ERR_CRTL, rx passive), an extended, a remote and an FD record.
    let mixed: &[u8] = &[
        2, 0, 9, 0, 4, //
        0x20, 0, 0, 0x04, 8, 0, 0x10, 0, 0, 0, 0, 0, 0, //
        0x80, 0, 0x12, 0x34, 1, 0xAA, //
        0x40, 0, 0x01, 0x23, 8, //
        0, 0, 0x01, 0x23, 0x82, 0x01, 0xBB, 0xCC,
    ];
    write(dir, "udp_datagram", "mixed", mixed);
    for (name, seqs) in [
        ("in-order-wrap", (250u8..=255).chain(0..=5).collect::<Vec<_>>()),
        ("swapped", vec![254, 0, 255, 1]),
        ("duplicates", vec![1, 2, 3, 2, 5, 3, 3, 4]),
        ("restart", vec![100, 101, 102, 0, 1, 2]),
        ("early-restart", vec![0, 1, 2, 3, 4, 0, 1, 2, 3, 4, 5]),
    ] {
        write(dir, "udp_sequence", name, &seqs);
    }
}

fn config_seeds(dir: &Path) {
    for name in ["sim.toml", "arm-6dof.toml"] {
        let text = std::fs::read(root().join("config").join(name)).expect("shipped config");
        write(dir, "config", name, &text);
    }
    write(dir, "config", "minimal-sim.toml", b"[[bus]]\nname = \"sim0\"\ntransport = { kind = \"sim\", seed = 1 }\n\n[[joint]]\nname = \"wrist\"\nbus = \"sim0\"\nresolver_node = 1\nmotor_node = 2\n");
}

fn request_bytes(r: &CommandRequest, joint_count: u8) -> Vec<u8> {
    let c = &r.command;
    let mut d = Vec::new();
    d.extend_from_slice(&0u32.to_le_bytes()); // even: the current schema
    d.extend_from_slice(&r.joint.to_le_bytes());
    d.extend_from_slice(&r.reserved);
    d.extend_from_slice(&[c.kind, c.flags]);
    d.extend_from_slice(&c.reserved);
    d.extend_from_slice(&c.timeout_ms.to_le_bytes());
    for v in [c.position_rad, c.velocity_rad_s, c.acceleration_rad_s2] {
        d.extend_from_slice(&v.to_le_bytes());
    }
    d.push(joint_count);
    d
}

fn command_seeds(dir: &Path) {
    let commands = [
        JointCommand::enable(),
        JointCommand::disable(),
        JointCommand::quick_stop(),
        JointCommand::clear_faults(),
        JointCommand::move_to(MoveTarget::Absolute(4.712), 2.0, 0.0),
        JointCommand::move_to(MoveTarget::Relative(-0.5), 0.0, 10.0),
        JointCommand::jog(-0.3, 0.0, 200),
        JointCommand::set_zero(0.25),
        JointCommand::stream(1.0, 0.1, f64::NAN, 0),
        JointCommand::stream(1.0, 0.1, -2.0, 50),
    ];
    for (i, c) in commands.iter().enumerate() {
        write(
            dir,
            "command_request",
            &format!("valid-{i}"),
            &request_bytes(&CommandRequest::new(0, *c), 1),
        );
    }
}

/// Engine scripts (see `rtd_fuzz_targets::engine`): opcode 0 step n+1 cycles; 1 a structured command
/// (kind, three value picks, a timeout pick); 3 a fault knob; 4 heal. Value picks index `VALUES`.
fn engine_seeds(dir: &Path) {
    const STEP: u8 = 0;
    const CMD: u8 = 1;
    const FAULT: u8 = 3;
    const HEAL: u8 = 4;
    // VALUES indices: 0 → 0.0, 5 → 4.712, 3 → 1.0, 25 → 8.0, 15 → 50.0, 9 → 10.0.
    let enable = [CMD, 0, 0, 0, 0, 0];
    let home0 = [CMD, 7, 0, 0, 0, 0];
    let paper_move = [CMD, 4, 5, 0, 0, 0];
    let mut paper = Vec::new();
    paper.extend_from_slice(&[STEP, 4]);
    paper.extend_from_slice(&enable);
    paper.extend_from_slice(&home0);
    paper.extend_from_slice(&[STEP, 4]);
    paper.extend_from_slice(&paper_move);
    paper.extend_from_slice(&[STEP, 255, STEP, 255, STEP, 255]);
    write(dir, "engine_commands", "paper-move", &paper);
    let mut jog = Vec::new();
    jog.extend_from_slice(&[STEP, 4]);
    jog.extend_from_slice(&enable);
    jog.extend_from_slice(&home0);
    jog.extend_from_slice(&[CMD, 6, 25, 0, 0, 3, STEP, 150, CMD, 6, 25, 0, 0, 3, STEP, 255]);
    write(dir, "engine_commands", "jog-to-limit", &jog);
    let mut fault = Vec::new();
    fault.extend_from_slice(&[STEP, 4]);
    fault.extend_from_slice(&enable);
    fault.extend_from_slice(&[
        CMD, 5, 3, 0, 0, 0, STEP, 100, FAULT, 0, 1, STEP, 50, HEAL, STEP, 20,
    ]);
    fault.extend_from_slice(&[CMD, 3, 0, 0, 0, 0, STEP, 10]);
    fault.extend_from_slice(&enable);
    fault.extend_from_slice(&[STEP, 50]);
    write(dir, "engine_commands", "fault-clear-enable", &fault);
    let mut stream = Vec::new();
    stream.extend_from_slice(&[STEP, 4]);
    stream.extend_from_slice(&enable);
    stream.extend_from_slice(&home0);
    for _ in 0..20 {
        stream.extend_from_slice(&[CMD, 8, 24, 0, 0, 2, STEP, 0]);
    }
    write(dir, "engine_commands", "stream", &stream);
}

fn state_file_seeds(dir: &Path) {
    let tmp = std::env::temp_dir().join(format!("rtd-fuzz-seeds-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("temp dir");
    let path = tmp.join("state.toml");
    let stored = |name: &str, bus: &str, nodes: (u8, u8), record: HomingRecord| {
        let identity = rtd::persist::JointIdentity {
            name: name.to_owned(),
            bus: bus.to_owned(),
            resolver_node: nodes.0,
            motor_node: nodes.1,
        };
        (name.to_owned(), rtd::persist::StoredJoint { identity, record })
    };
    let m: BTreeMap<_, _> = [
        stored(
            "wrist",
            "can0",
            (1, 2),
            HomingRecord {
                offset_rad: 0.25,
                turns: 3,
                motor_angle_raw: 12345,
            },
        ),
        stored(
            "elbow, left",
            "can1",
            (3, 4),
            HomingRecord {
                offset_rad: -1e-17,
                turns: -2,
                motor_angle_raw: 65535,
            },
        ),
    ]
    .into_iter()
    .collect();
    rtd::persist::save(&path, "default", &m).expect("save");
    write(
        dir,
        "state_file",
        "two-joints.toml",
        &std::fs::read(&path).expect("read"),
    );
    write(dir, "state_file", "empty.toml", b"schema = 1\n");
    let _ = std::fs::remove_dir_all(&tmp);
}

fn mcap_seeds(dir: &Path) {
    let r = rtd_fuzz_targets::mcap::reference();
    let mut whole = vec![0u8];
    whole.extend_from_slice(&r.bytes);
    write(dir, "mcap_reader", "reference", &whole);
    let len = r.bytes.len() as u32;
    for (name, cut) in [
        ("reference-whole", len),
        ("reference-half", len / 2),
        ("reference-head", 64),
    ] {
        let mut d = vec![1u8];
        d.extend_from_slice(&cut.to_le_bytes());
        write(dir, "mcap_reader", name, &d);
    }
    let mut damaged = vec![1u8];
    damaged.extend_from_slice(&len.to_le_bytes());
    damaged.extend_from_slice(&(len / 3).to_le_bytes());
    damaged.push(0x40);
    write(dir, "mcap_reader", "reference-damaged", &damaged);
}

fn main() {
    let dir = std::env::args()
        .nth(1)
        .map_or_else(|| root().join("fuzz/seeds"), PathBuf::from);
    let frames = golden_frames();
    can_seeds(&dir, &frames);
    udp_seeds(&dir, &frames);
    config_seeds(&dir);
    command_seeds(&dir);
    engine_seeds(&dir);
    state_file_seeds(&dir);
    mcap_seeds(&dir);
    println!("seeds written to {}", dir.display());
}
