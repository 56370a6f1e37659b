//! Recordings without a daemon: synthetic samples through `RecordingWriter`, read back by
//! `Recording`, exported, plotted; a crashed (never finished) file; rotation; foreign files.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use rtd_ipc_types::{DaemonStats, FaultBits, JointMode, MotionKind, StateSample};
use rtd_log::reader::{ReadError, Recording};
use rtd_log::writer::{RecordingWriter, Rotation, rotated_path};
use rtd_test_support::pipe::{Closed, into_closed_pipe};

fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicU64 = AtomicU64::new(0);
    let d = std::env::temp_dir().join(format!(
        "rtd-log-files-{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn names() -> Vec<String> {
    vec!["wrist".into(), "elbow, left".into()]
}

/// Sample `seq` of a made-up two-joint move, 1 ms apart.
fn sample(seq: u64) -> StateSample {
    let mut s = StateSample::ZERO;
    s.seq = seq;
    s.t_ns = 5_000_000_000 + seq * 1_000_000;
    s.lateness_ns = 10_000 + seq % 13;
    s.busy_ns = 4_000 + seq % 7;
    s.joint_count = 2;
    let t_ns = s.t_ns;
    for (i, j) in s.joints_mut().iter_mut().enumerate() {
        let x = seq as f64 * 1e-3 + i as f64;
        j.seq = seq;
        j.t_ns = t_ns;
        j.position_rad = x.sin();
        j.setpoint_position_rad = x.sin() + 1e-3 * x.cos();
        j.following_error_rad = j.setpoint_position_rad - j.position_rad;
        j.velocity_rad_s = x.cos();
        j.setpoint_velocity_rad_s = x.cos() * 1.01;
        j.iq_command_a = 0.3 * x.cos() + 1.0 / 3.0;
        j.iq_measured_a = j.iq_command_a * 0.99;
        j.set_mode(JointMode::Enabled);
        j.set_motion(MotionKind::Move);
        j.set_homed(true);
        if i == 1 && seq.is_multiple_of(100) {
            j.faults = FaultBits::FOLLOWING_ERROR | FaultBits::WATCHDOG;
        }
    }
    s
}

fn stats(seq: u64) -> DaemonStats {
    let mut s = DaemonStats::ZERO;
    s.seq = seq;
    s.t_ns = 5_000_000_000 + seq * 100_000_000;
    s.cycles = seq * 100;
    s.state_drops = seq / 2;
    s.joint_count = 2;
    s.lateness.record(12_345);
    s
}

fn metadata() -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("instance".into(), "test".into());
    m.insert("period_ns".into(), "1000000".into());
    m.insert("joint_count".into(), "2".into());
    m
}

/// Writes samples `seqs`, a stats snapshot every 100, and finishes.
fn write(
    path: &std::path::Path,
    rotation: Rotation,
    seqs: impl IntoIterator<Item = u64>,
) -> Vec<rtd_log::writer::FileSummary> {
    let mut w = RecordingWriter::create(path, rotation, metadata(), names()).unwrap();
    for seq in seqs {
        w.write_state(&sample(seq)).unwrap();
        if seq.is_multiple_of(100) {
            w.write_stats(&stats(seq / 100)).unwrap();
        }
        if seq.is_multiple_of(250) {
            w.flush().unwrap();
        }
    }
    w.finish().unwrap()
}

#[test]
fn a_recording_reads_back_with_every_sample_and_its_gaps() {
    let dir = temp_dir("roundtrip");
    let path = dir.join("r.mcap");
    // 1..=2000 without 500..=502 and 1500: two gaps, four samples missing.
    let seqs: Vec<u64> = (1..=2000)
        .filter(|s| !(500..=502).contains(s) && *s != 1500)
        .collect();
    let files = write(&path, Rotation::default(), seqs.clone());
    assert_eq!(files.len(), 1);
    assert_eq!(files[0].path, path);
    assert_eq!(
        (
            files[0].states.samples,
            files[0].states.missing,
            files[0].states.gaps
        ),
        (1996, 4, 2)
    );

    let rec = Recording::open(&path).unwrap();
    let info = rec.info().unwrap();
    assert!(info.clean, "{info:?}");
    assert_eq!(info.tail_error, None);
    assert_eq!(info.joints, names());
    assert_eq!(
        (info.states.samples, info.states.missing, info.states.gaps),
        (1996, 4, 2)
    );
    assert_eq!(info.states.first, Some(1));
    assert_eq!(info.states.last(), Some(2000));
    // One snapshot per 100 samples, but not at the dropped 500 and 1500.
    assert_eq!(info.stats, 18);
    assert_eq!(info.last_stats.map(|s| s.state_drops), Some(10));
    assert!((info.duration_s() - 1.999).abs() < 1e-9);
    assert_eq!(info.period_ns(), Some(1_000_000));
    assert_eq!(
        info.recording.get("missing_samples").map(String::as_str),
        Some("4")
    );

    let mut seen = Vec::new();
    rec.for_each_state(|s| {
        let orig = sample(s.seq);
        assert_eq!(s.t_ns, orig.t_ns);
        assert_eq!((s.lateness_ns, s.busy_ns), (orig.lateness_ns, orig.busy_ns));
        for (j, o) in s.joints.iter().zip(orig.joints()) {
            assert_eq!(j.state, *o, "seq {}", s.seq);
        }
        seen.push(s.seq);
        Ok(())
    })
    .unwrap();
    assert_eq!(seen, seqs);
}

#[test]
fn csv_has_one_row_per_sample_and_joint_with_exact_values() {
    let dir = temp_dir("csv");
    let path = dir.join("r.mcap");
    write(&path, Rotation::default(), 1..=300);
    let rec = Recording::open(&path).unwrap();
    let mut out = Vec::new();
    let rows = rtd_log::export::export_csv(&rec, &mut out).unwrap();
    assert_eq!(rows, 600);
    let text = String::from_utf8(out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let expected: Vec<&str> = rtd_log::export::COLUMNS.iter().map(|c| c.0).collect();
    assert_eq!(header, expected);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let body: Vec<&str> = lines.collect();
    assert_eq!(body.len(), 600);
    // Row 2k+1 is joint 1 ("elbow, left", quoted) of sample k+1.
    let row: Vec<&str> = body[199].split(',').collect();
    // The quoted name holds a comma, so the split has one extra field after the name.
    assert_eq!(row[col("joint")], "\"elbow");
    let shift = |name: &str| {
        let c = col(name);
        if c > col("joint") { c + 1 } else { c }
    };
    let orig = sample(100);
    let j = &orig.joints[1];
    assert_eq!(row[shift("seq")], "100");
    assert_eq!(row[shift("t_s")].parse::<f64>().unwrap(), 99e-3);
    assert_eq!(row[shift("position_rad")].parse::<f64>().unwrap(), j.position_rad);
    assert_eq!(row[shift("iq_command_a")].parse::<f64>().unwrap(), j.iq_command_a);
    assert_eq!(
        row[shift("following_error_rad")].parse::<f64>().unwrap(),
        j.following_error_rad
    );
    assert_eq!(row[shift("mode")], "enabled");
    assert_eq!(row[shift("motion")], "move");
    assert_eq!(row[shift("homed")], "true");
    assert_eq!(row[shift("faults")], "following-error|watchdog");
    assert_eq!(row[shift("lateness_ns")], orig.lateness_ns.to_string());
    let first: Vec<&str> = body[0].split(',').collect();
    assert_eq!(
        (first[col("t_s")], first[col("joint")], first[col("faults")]),
        ("0", "wrist", "none")
    );
}

#[test]
fn a_file_whose_writer_died_reads_up_to_the_last_flushed_chunk() {
    let dir = temp_dir("crash");
    let path = dir.join("r.mcap");
    let mut w = RecordingWriter::create(&path, Rotation::default(), metadata(), names()).unwrap();
    for seq in 1..=1000 {
        w.write_state(&sample(seq)).unwrap();
    }
    w.flush().unwrap();
    for seq in 1001..=1500 {
        w.write_state(&sample(seq)).unwrap();
    }
    // What SIGKILL leaves: the file as the kernel has it, the open chunk never written.
    let crashed = dir.join("crashed.mcap");
    std::fs::copy(&path, &crashed).unwrap();
    // And a chunk cut in the middle of being written.
    let mut torn = std::fs::read(&crashed).unwrap();
    let whole = torn.len();
    w.flush().unwrap();
    let after = std::fs::read(&path).unwrap();
    torn.extend_from_slice(&after[whole..whole + (after.len() - whole) / 2]);
    let torn_path = dir.join("torn.mcap");
    std::fs::write(&torn_path, &torn).unwrap();
    drop(w);

    for p in [&crashed, &torn_path] {
        let info = Recording::open(p).unwrap().info().unwrap();
        assert!(!info.clean, "{}", p.display());
        assert_eq!(info.states.samples, 1000, "{}", p.display());
        assert_eq!(
            (info.states.first, info.states.last(), info.states.missing),
            (Some(1), Some(1000), 0)
        );
        assert_eq!(info.joints, names());
        assert_eq!(info.info.get("instance").map(String::as_str), Some("test"));
    }
    let torn_info = Recording::open(&torn_path).unwrap().info().unwrap();
    assert!(torn_info.tail_error.is_some(), "{torn_info:?}");
}

#[test]
fn rotation_by_time_and_size_makes_numbered_self_contained_files() {
    let dir = temp_dir("rotate");
    let base = dir.join("r.mcap");
    // 0.5 s of samples per file.
    let files = write(
        &base,
        Rotation {
            max_bytes: None,
            max_span_ns: Some(500_000_000),
        },
        1..=2000,
    );
    assert_eq!(files.len(), 4);
    let mut next = 1u64;
    for (i, f) in files.iter().enumerate() {
        assert_eq!(f.path, rotated_path(&base, i as u32));
        assert_eq!(
            f.path.file_name().unwrap().to_str().unwrap(),
            format!("r-{i:03}.mcap")
        );
        let info = Recording::open(&f.path).unwrap().info().unwrap();
        assert!(info.clean);
        assert_eq!(info.states.samples, 500);
        assert_eq!(info.states.first, Some(next));
        assert_eq!(info.joints, names());
        next += 500;
    }
    assert!(!base.exists());

    let dir = temp_dir("rotate-size");
    let base = dir.join("s.mcap");
    // Flushes every 250 samples; ~40 KB of compressed data per flush is well over 10 KB.
    let files = write(
        &base,
        Rotation {
            max_bytes: Some(10_000),
            max_span_ns: None,
        },
        1..=2000,
    );
    assert!(files.len() >= 4, "{} files", files.len());
    let total: u64 = files.iter().map(|f| f.states.samples).sum();
    assert_eq!(total, 2000);
    for f in &files[..files.len() - 1] {
        assert!(f.bytes >= 10_000, "{f:?}");
        assert_eq!(
            Recording::open(&f.path).unwrap().info().unwrap().states.missing,
            0
        );
    }
}

#[test]
fn existing_files_are_never_overwritten() {
    let dir = temp_dir("exists");
    let path = dir.join("r.mcap");
    std::fs::write(&path, b"precious").unwrap();
    let e = RecordingWriter::create(&path, Rotation::default(), metadata(), names()).unwrap_err();
    assert!(e.to_string().contains("r.mcap"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"precious");
}

#[test]
fn foreign_files_are_refused_with_a_reason() {
    let dir = temp_dir("foreign");
    let text = dir.join("notes.mcap");
    std::fs::write(&text, b"hello, not mcap").unwrap();
    assert!(matches!(Recording::open(&text), Err(ReadError::NotMcap { .. })));
    assert!(matches!(
        Recording::open(&dir.join("missing.mcap")),
        Err(ReadError::Io { .. })
    ));

    // Valid MCAP with someone else's channel.
    let other = dir.join("other.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&other).unwrap())).unwrap();
    let schema = w.add_schema("foo/Bar", "jsonschema", b"{}").unwrap();
    let ch = w
        .add_channel(schema, "/rtd/state", "json", &BTreeMap::new())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        },
        b"{}",
    )
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let e = Recording::open(&other).unwrap().info().unwrap_err();
    assert!(matches!(e, ReadError::Foreign { .. }), "{e}");
    assert!(e.to_string().contains("not an rtd-log recording"), "{e}");
}

/// `tests/data/stats-before-counter-table.mcap` was written by the recorder before the counters were derived
/// from `rtd_ipc_types`' tables (main at 1269be0): three state samples and one statistics snapshot whose
/// every counter has its own value. It must keep decoding, field for field.
#[test]
fn a_recording_from_before_the_counter_table_still_decodes_every_counter() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/stats-before-counter-table.mcap");
    let info = Recording::open(&path).unwrap().info().unwrap();
    assert!(info.clean);
    assert_eq!((info.states.samples, info.stats), (3, 1));
    let s = info.last_stats.unwrap();
    assert_eq!(
        (
            s.seq,
            s.t_ns,
            s.cycles,
            s.overruns,
            s.skipped_periods,
            s.state_drops,
            s.commands
        ),
        (1, 2, 3, 4, 5, 6, 7)
    );
    assert_eq!(
        (s.period.count, s.period.min_ns, s.period.max_ns),
        (2, 1_000_000, 1_000_100)
    );
    assert_eq!((s.lateness.count, s.lateness.sum_ns), (1, 20_000));
    assert_eq!((s.busy.count, s.busy.max_ns), (3, 400_000));
    assert_eq!(s.busy.percentile(0.5), Some(11_263));
    assert_eq!((s.bus_count, s.joint_count), (2, 3));
    for (b, c) in s.buses().iter().enumerate() {
        let k = 100 * (b as u64 + 1);
        assert_eq!(
            (
                c.rx_frames,
                c.tx_frames,
                c.error_frames,
                c.bus_off_events,
                c.error_passive_events,
                c.tx_full,
                c.rx_unclaimed
            ),
            (k + 1, k + 2, k + 3, k + 4, k + 5, k + 6, k + 7),
            "bus {b}"
        );
    }
    for (j, c) in s.joints().iter().enumerate() {
        let k = 1000 * (j as u64 + 1);
        assert_eq!(
            (
                c.rx_frames,
                c.tx_frames,
                c.missed,
                c.late,
                c.crc_errors,
                c.counter_errors
            ),
            (k + 1, k + 2, k + 3, k + 4, k + 5, k + 6),
            "joint {j}"
        );
    }
    // The counters added since then read zero, not a neighbour's value.
    let mut known = rtd_ipc_types::BusCounters::ZERO;
    (
        known.rx_frames,
        known.tx_frames,
        known.error_frames,
        known.bus_off_events,
        known.error_passive_events,
        known.tx_full,
        known.rx_unclaimed,
    ) = (101, 102, 103, 104, 105, 106, 107);
    assert_eq!(s.buses()[0], known);
}

/// `rtd-log ARGS` with `stream` a pipe whose read end is already closed (every write to it fails with
/// `EPIPE`): exit code and the other stream.
fn rtd_log_into_closed_pipe(args: &[&str], stream: Closed) -> (Option<i32>, String) {
    into_closed_pipe(
        std::process::Command::new(env!("CARGO_BIN_EXE_rtd-log")).args(args),
        stream,
    )
}

#[test]
fn a_closed_stdout_ends_info_and_export_quietly_with_status_0() {
    let dir = temp_dir("closed-stdout");
    let path = dir.join("r.mcap");
    write(&path, Rotation::default(), 1..=3000);
    let file = path.to_str().unwrap();
    let png = dir.join("r.png");
    for args in [
        &["info", file][..],
        &["--json", "info", file],
        &["export", file, "--out", "-"],
        &["plot", file, "--out", png.to_str().unwrap()],
        &["--help"],
    ] {
        let (code, stderr) = rtd_log_into_closed_pipe(args, Closed::Stdout);
        assert_eq!(code, Some(0), "rtd-log {args:?}: {stderr}");
        assert!(
            stderr.is_empty(),
            "rtd-log {args:?}: nothing on stderr, got:\n{stderr}"
        );
    }
}

/// A standard error that fails every write changes no exit code (it panicked with 101 before
/// rtd-cli-support's `errln!`): a missing file, a foreign file, a usage error, an unknown joint.
#[test]
fn a_closed_stderr_keeps_every_exit_code() {
    let dir = temp_dir("closed-stderr");
    let path = dir.join("r.mcap");
    write(&path, Rotation::default(), 1..=30);
    let file = path.to_str().unwrap();
    let png = dir.join("r.png");
    for (args, want) in [
        (&["info", "/nonexistent/r.mcap"][..], 1),
        (&["info", "/etc/hostname"], 1),
        (&["frobnicate"], 2),
        (
            &["plot", file, "--joint", "nosuch", "--out", png.to_str().unwrap()],
            2,
        ),
    ] {
        let (code, stdout) = rtd_log_into_closed_pipe(args, Closed::Stderr);
        assert_eq!(code, Some(want), "rtd-log {args:?}: {stdout}");
    }
}

/// Found by the `mcap_reader` fuzz target: a closed file cut inside its closing magic (the last 8 bytes) read as
/// cleanly closed, because the reader skips the end magic. It reads as not closed now, with every state.
#[test]
fn a_closed_file_cut_inside_its_end_magic_is_not_clean() {
    let dir = temp_dir("endmagic");
    let path = dir.join("r.mcap");
    let mut w = RecordingWriter::create(&path, Rotation::default(), metadata(), names()).unwrap();
    for seq in 1..=300 {
        w.write_state(&sample(seq)).unwrap();
    }
    w.finish().unwrap();
    let whole = std::fs::read(&path).unwrap();
    assert!(Recording::open(&path).unwrap().info().unwrap().clean);
    for short in 1..=mcap::MAGIC.len() {
        let cut = dir.join(format!("cut{short}.mcap"));
        std::fs::write(&cut, &whole[..whole.len() - short]).unwrap();
        let info = Recording::open(&cut).unwrap().info().unwrap();
        assert!(!info.clean, "{short} byte(s) short reads as closed");
        assert_eq!(info.states.samples, 300, "{short} byte(s) short");
    }
}
