//! End to end: `rtd-log record` against the real daemon (`rtd --sim`), then `info`, `export` and
//! `plot` on what it wrote; a recorder killed with SIGKILL; rotation; bad input. No timing
//! assertions: durations only bound how long a test waits.

mod support;

use std::collections::HashMap;
use std::f64::consts::PI;
use std::time::{Duration, Instant};

use rtd_ipc::Client;
use rtd_ipc_types::{CommandRequest, JointCommand, MoveTarget, StateSample};
use rtd_log::writer::{RecordingWriter, Rotation};
use support::{
    ONE_DAEMON, Sim, json, rtd_log, signal, spawn_recorder, stderr, stdout, temp_dir, wait_for_file,
};

/// The paper's move: 3π/2 rad.
const TARGET: f64 = 1.5 * PI;

fn command_ok(client: &Client, command: JointCommand) {
    let reply = client
        .command(&CommandRequest::new(0, command), Duration::from_secs(2))
        .unwrap();
    assert!(reply.is_accepted(), "{command:?} rejected: {:?}", reply.outcome());
}

/// Every state sample seen by a second subscriber for `duration`, by seq.
fn watch(sub: &rtd_ipc::Subscription<StateSample>, duration: Duration, into: &mut HashMap<u64, StateSample>) {
    let end = Instant::now() + duration;
    while Instant::now() < end {
        while let Some(s) = sub.try_recv().unwrap() {
            into.insert(s.seq, s);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_DAEMON
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn records_the_papers_move_with_zero_gaps_and_exports_and_plots_it() {
    let _one = lock();
    let sim = Sim::start("move", &[]);
    let dir = temp_dir("move");
    let file = dir.join("move.mcap");
    let client = sim.client();
    let sub = client.subscribe_state().unwrap();

    let mut recorder = spawn_recorder(
        &sim.instance,
        &["--out", file.to_str().unwrap(), "--json", "--duration", "60"],
    );
    wait_for_file(&file, &mut recorder);
    let mut seen = HashMap::new();
    watch(&sub, Duration::from_millis(300), &mut seen);
    command_ok(&client, JointCommand::set_zero(0.0));
    command_ok(&client, JointCommand::enable());
    watch(&sub, Duration::from_millis(100), &mut seen);
    command_ok(
        &client,
        JointCommand::move_to(MoveTarget::Absolute(TARGET), 0.0, 0.0),
    );
    // The move settles in about 0.6 s on the nominal plant; record well past it.
    watch(&sub, Duration::from_millis(1500), &mut seen);
    signal(&recorder, "INT");
    let out = recorder.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}\n{}\n{}",
        stdout(&out),
        stderr(&out),
        sim.log()
    );
    let r = json(&out);
    eprintln!("rtd-log record on rtd --sim, the 3π/2 move: {r}");
    assert_eq!(r["stop_reason"], "signal", "{r}");
    assert_eq!(r["missing_samples"], 0, "{r}");
    assert_eq!(r["gaps"], 0, "{r}");
    let samples = r["samples"].as_u64().unwrap();
    assert!(samples > 1500, "{r}");
    assert_eq!(r["files"][0]["path"], file.to_str().unwrap());
    assert!(r["stats_samples"].as_u64().unwrap() >= 1, "{r}");

    let o = rtd_log(&["info", "--json", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let i = json(&o);
    assert_eq!(i["clean"], true, "{i}");
    assert_eq!(
        (i["samples"].as_u64(), i["gaps"].as_u64()),
        (Some(samples), Some(0)),
        "{i}"
    );
    assert_eq!(i["joints"], serde_json::json!(["wrist"]));
    assert_eq!(i["period_ns"], 1_000_000);
    assert_eq!(i["instance"], sim.instance.as_str());
    let o = rtd_log(&["info", file.to_str().unwrap()]);
    assert!(
        stdout(&o).contains("closed:    cleanly") && stdout(&o).contains("gaps:      0"),
        "{}",
        stdout(&o)
    );

    // The CSV holds the same numbers the parallel subscriber saw.
    let csv = dir.join("move.csv");
    let o = rtd_log(&["export", file.to_str().unwrap(), "--out", csv.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (mut matched, mut peak, mut rows) = (0u64, f64::NEG_INFINITY, 0u64);
    for line in lines {
        rows += 1;
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[col("joint")], "wrist");
        let num = |n: &str| f[col(n)].parse::<f64>().unwrap();
        peak = peak.max(num("position_rad"));
        let seq: u64 = f[col("seq")].parse().unwrap();
        if let Some(s) = seen.get(&seq) {
            let j = &s.joints()[0];
            assert_eq!(f[col("t_ns")].parse::<u64>().unwrap(), s.t_ns, "seq {seq}");
            assert_eq!(num("position_rad"), j.position_rad, "seq {seq}");
            assert_eq!(num("setpoint_position_rad"), j.setpoint_position_rad, "seq {seq}");
            assert_eq!(num("following_error_rad"), j.following_error_rad, "seq {seq}");
            assert_eq!(num("iq_command_a"), j.iq_command_a, "seq {seq}");
            assert_eq!(num("iq_measured_a"), j.iq_measured_a, "seq {seq}");
            assert_eq!(f[col("mode")], j.mode().unwrap().as_str(), "seq {seq}");
            matched += 1;
        }
    }
    assert_eq!(rows, samples);
    assert!(
        matched > 1000,
        "only {matched} rows matched the parallel subscriber's samples"
    );
    assert!(
        (peak - TARGET).abs() < 0.02 * TARGET,
        "the move is in the file: peak {peak}"
    );

    let png = dir.join("move.png");
    let o = rtd_log(&[
        "plot",
        file.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
        "--joint",
        "wrist",
    ]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).unwrap();
    assert_eq!((frame.width, frame.height), (1200, 960));
    // Not a blank canvas: curves and text in colours other than white.
    let non_white = buf[..frame.buffer_size()]
        .chunks(3)
        .filter(|p| p != &[255, 255, 255])
        .count();
    assert!(non_white > 10_000, "{non_white} non-white pixels");

    let o = rtd_log(&["plot", file.to_str().unwrap(), "--joint", "elbow"]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(
        stderr(&o).contains("no joint elbow in the recording (joints: wrist)"),
        "{}",
        stderr(&o)
    );
}

/// The recorder's default `--flush-interval` (`rtd_log::cli`, the one source of the default).
fn default_flush_interval() -> Duration {
    use clap::Parser;
    let cli = rtd_log::cli::Cli::try_parse_from(["rtd-log", "record"]).unwrap();
    let rtd_log::cli::LogCommand::Record(r) = cli.command else {
        panic!("not record")
    };
    r.flush_interval
}

/// Scheduling noise of this shared machine (threads stall 10–25 ms): twice the worst seen.
const SCHEDULING_ALLOWANCE: Duration = Duration::from_millis(50);

/// "A killed recorder loses at most the last flush interval" at the default interval. The file grows only
/// when the recorder flushes a chunk, so the test sees each flush and checks none is skipped (each comes
/// within two intervals of the previous one: their punctuality is the writer thread's scheduling, which a
/// loaded 2-CPU machine delays by up to ~0.3 s, so it is printed, not bounded tighter). It kills the
/// recorder (SIGKILL) half an interval after a flush and counts what the file lacks against the daemon's
/// sequence at the kill: at most the interval (+ the allowance), which leaves half an interval for the
/// writer's lag behind the subscription when it flushed. (The kill never lands while a chunk is being
/// written, which would lose that chunk too.)
#[test]
fn a_killed_recorder_loses_at_most_the_last_flush_interval_under_the_default_flush() {
    let _one = lock();
    let interval = default_flush_interval();
    let sim = Sim::start("kill", &[]);
    let client = sim.client();
    let period = Duration::from_nanos(client.info(Duration::from_secs(5)).unwrap().period_ns);
    let sub = client.subscribe_state().unwrap();
    let dir = temp_dir("kill");
    let file = dir.join("killed.mcap");
    let mut recorder = spawn_recorder(&sim.instance, &["--out", file.to_str().unwrap()]);
    wait_for_file(&file, &mut recorder);

    let len = || std::fs::metadata(&file).map_or(0, |m| m.len());
    let mut size = len();
    let mut flushes = Vec::new();
    let deadline = Instant::now() + 4 * interval + Duration::from_secs(2);
    while flushes.len() < 3 {
        assert!(
            Instant::now() < deadline,
            "{} flush(es) seen within {:?}",
            flushes.len(),
            4 * interval
        );
        if let Ok(Some(status)) = recorder.try_wait() {
            panic!("rtd-log exited early with {status}");
        }
        // Keep this subscriber drained, so it holds the newest sample when the recorder is killed.
        while sub.try_recv().unwrap().is_some() {}
        let now = len();
        if now > size {
            flushes.push(Instant::now());
            size = now;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let gaps: Vec<Duration> = flushes.windows(2).map(|w| w[1] - w[0]).collect();
    eprintln!("flushes every {gaps:?} (default interval {interval:?})");
    for g in &gaps {
        assert!(
            *g < 2 * interval,
            "a flush came {g:?} after the previous one (one skipped); the interval is {interval:?}"
        );
    }

    // Half an interval after a flush: half an interval is unflushed, plus the writer's lag.
    let last_flush = *flushes.last().unwrap();
    std::thread::sleep((last_flush + interval / 2).saturating_duration_since(Instant::now()));
    let mut seq_at_kill = 0;
    while let Some(s) = sub.try_recv().unwrap() {
        seq_at_kill = s.seq;
    }
    signal(&recorder, "KILL");
    let killed_after = last_flush.elapsed();
    let _ = recorder.wait();

    let o = rtd_log(&["info", "--json", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let i = json(&o);
    eprintln!("after kill -9, {killed_after:?} after the last flush seen: {i}");
    assert_eq!(i["clean"], false, "{i}");
    assert_eq!(i["gaps"], 0, "{i}");
    assert_eq!(i["joints"], serde_json::json!(["wrist"]));
    let last = i["last_seq"].as_u64().expect("last_seq");
    assert!(
        seq_at_kill > last,
        "the daemon's seq {seq_at_kill} at the kill, the file's last {last}"
    );
    let lost = period * u32::try_from(seq_at_kill - last).unwrap();
    eprintln!("lost the last {lost:?} ({} samples)", seq_at_kill - last);
    assert!(
        lost <= interval + SCHEDULING_ALLOWANCE,
        "a kill {killed_after:?} after a flush lost {lost:?}: more than the flush interval {interval:?} (+ {SCHEDULING_ALLOWANCE:?})"
    );
    let o = rtd_log(&["export", file.to_str().unwrap(), "--out", "-"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert_eq!(
        stdout(&o).lines().count() as u64,
        i["samples"].as_u64().unwrap() + 1
    );
}

#[test]
fn rotation_splits_one_gapless_stream_into_numbered_files() {
    let _one = lock();
    let sim = Sim::start("rotate", &[]);
    let dir = temp_dir("rotate");
    let base = dir.join("rot.mcap");
    let recorder = spawn_recorder(
        &sim.instance,
        &[
            "--out",
            base.to_str().unwrap(),
            "--json",
            "--duration",
            "2.2",
            "--rotate-time",
            "0.5",
        ],
    );
    let out = recorder.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let r = json(&out);
    eprintln!("rotation every 0.5 s for 2.2 s: {r}");
    assert_eq!(r["missing_samples"], 0, "{r}");
    let files = r["files"].as_array().unwrap();
    assert!(files.len() >= 4, "{r}");
    let mut last_seq: Option<u64> = None;
    let mut total = 0;
    for (k, f) in files.iter().enumerate() {
        let path = f["path"].as_str().unwrap();
        assert!(path.ends_with(&format!("rot-{k:03}.mcap")), "{path}");
        let i = json(&rtd_log(&["info", "--json", path]));
        assert_eq!(i["clean"], true, "{i}");
        assert_eq!(i["gaps"], 0, "{i}");
        if let Some(prev) = last_seq {
            assert_eq!(
                i["first_seq"].as_u64(),
                Some(prev + 1),
                "files continue each other"
            );
        }
        last_seq = i["last_seq"].as_u64();
        total += i["samples"].as_u64().unwrap();
    }
    assert_eq!(total, r["samples"].as_u64().unwrap());
    assert!(!base.exists());
}

#[test]
fn no_daemon_is_a_clear_error_not_a_hang() {
    let started = Instant::now();
    let dir = temp_dir("nodaemon");
    let o = rtd_log(&[
        "record",
        "--instance",
        &support::unique_instance("none"),
        "--out",
        dir.join("x.mcap").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert!(
        stderr(&o).contains("no rtd daemon is running on instance"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("x.mcap").exists());
    // Bounds the wait only (a hang would be minutes); not a timing assertion on the machine.
    assert!(started.elapsed() < Duration::from_secs(30));
    let o = rtd_log(&[
        "record",
        "--json",
        "--instance",
        &support::unique_instance("none"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        json(&o)["error"].as_str().unwrap().contains("no rtd daemon"),
        "{o:?}"
    );
}

#[test]
fn unreadable_foreign_and_unknown_inputs_are_refused_with_reasons() {
    let dir = temp_dir("bad");
    let missing = dir.join("missing.mcap");
    let o = rtd_log(&["info", missing.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("cannot read") && stderr(&o).contains("missing.mcap"),
        "{}",
        stderr(&o)
    );

    let text = dir.join("notes.txt");
    std::fs::write(&text, "time,position\n0,1\n").unwrap();
    for cmd in ["info", "export", "plot"] {
        let o = rtd_log(&[cmd, text.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {o:?}");
        assert!(
            stderr(&o).contains("is not an MCAP file"),
            "{cmd}: {}",
            stderr(&o)
        );
    }

    // A recording with two joints (written by the library), then a joint it does not have.
    let file = dir.join("two.mcap");
    let mut w = RecordingWriter::create(
        &file,
        Rotation::default(),
        Default::default(),
        vec!["shoulder".into(), "wrist".into()],
    )
    .unwrap();
    for seq in 1..=50 {
        let mut s = StateSample::ZERO;
        s.seq = seq;
        s.t_ns = seq * 1_000_000;
        s.joint_count = 2;
        s.joints_mut()[1].position_rad = seq as f64;
        w.write_state(&s).unwrap();
    }
    w.finish().unwrap();
    for joint in ["elbow", "2", "9"] {
        let o = rtd_log(&["plot", file.to_str().unwrap(), "--joint", joint]);
        assert_eq!(o.status.code(), Some(2), "{joint}: {o:?}");
        assert!(stderr(&o).contains("(joints: shoulder, wrist)"), "{}", stderr(&o));
    }
    let o = rtd_log(&["plot", "--json", file.to_str().unwrap(), "--joint", "1"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let v = json(&o);
    assert_eq!(
        (v["joint"].as_str(), v["points"].as_u64()),
        (Some("wrist"), Some(50))
    );
    let o = rtd_log(&["record", "--rotate-size", "0"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_daemon_that_stops_ends_the_recording_with_a_clean_file_and_exit_1() {
    let _one = lock();
    let sim = Sim::start("stops", &[]);
    let dir = temp_dir("stops");
    let file = dir.join("stops.mcap");
    let mut recorder = spawn_recorder(
        &sim.instance,
        &["--out", file.to_str().unwrap(), "--json", "--idle-timeout", "1"],
    );
    wait_for_file(&file, &mut recorder);
    std::thread::sleep(Duration::from_millis(500));
    drop(sim); // SIGTERM: the daemon stops publishing
    let out = recorder.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("the daemon stopped or hangs"),
        "{}",
        stderr(&out)
    );
    let r = json(&out);
    assert_eq!(r["stop_reason"], "daemon-silent", "{r}");
    let i = json(&rtd_log(&["info", "--json", file.to_str().unwrap()]));
    assert_eq!(i["clean"], true, "{i}");
    assert_eq!(i["samples"], r["samples"], "{i}");
    assert!(i["samples"].as_u64().unwrap() > 100, "{i}");
}
