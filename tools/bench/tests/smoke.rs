//! Smoke tests of every subcommand of the `rtd-bench` binary: tiny durations, the JSON parses and has
//! each measurement's keys, the summaries are consistent order statistics, a run as root is labelled
//! `SCHED_FIFO` and has a cyclictest baseline from a real cyclictest run, and an unprivileged run is
//! labelled `SCHED_OTHER`. No timing assertions (the machines are shared and noisy).
//!
//! Every child runs under a watchdog ([`CHILD_TIMEOUT`]) and is killed if it does not finish, so a
//! regression that hangs the harness fails the test instead of hanging CI. Tests that need
//! root, `cyclictest` (Debian `rt-tests`), `stress-ng` or `setpriv` skip with a printed reason when not
//! root or the tool is missing, and fail instead under `CI` (`rtd-test-support`; CI runs as root and
//! installs them).

use std::io::Read;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Longest a single `rtd-bench` invocation may take here (debug build, 2 busy cores).
const CHILD_TIMEOUT: Duration = Duration::from_secs(120);

/// Runs `cmd` to completion or kills it after [`CHILD_TIMEOUT`]; stdout and stderr are read on
/// threads so a full pipe cannot block the child.
fn run_bounded(mut cmd: Command) -> Output {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rtd-bench starts");
    let mut out = child.stdout.take().expect("stdout piped");
    let mut err = child.stderr.take().expect("stderr piped");
    let out_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let err_reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err.read_to_end(&mut v);
        v
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            break status;
        }
        if start.elapsed() > CHILD_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            let stderr = err_reader.join().unwrap_or_default();
            panic!(
                "{cmd:?} did not finish within {CHILD_TIMEOUT:?} (killed); stderr:\n{}",
                String::from_utf8_lossy(&stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Output {
        status,
        stdout: out_reader.join().unwrap_or_default(),
        stderr: err_reader.join().unwrap_or_default(),
    }
}

fn bench(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rtd-bench"));
    c.args(args);
    c
}

/// `rtd-bench WHICH --duration 0.2 --json [extra]`, which must succeed; its JSON.
fn run_json(which: &str, extra: &[&str]) -> Value {
    let mut args = vec![which, "--duration", "0.2", "--json"];
    args.extend_from_slice(extra);
    let out = run_bounded(bench(&args));
    assert!(
        out.status.success(),
        "rtd-bench {args:?} failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    assert_eq!(v["errors"].as_array().map(Vec::len), Some(0), "{}", v["errors"]);
    v
}

fn have(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

use rtd_test_support::skip;

/// True if this process runs as root (effective uid 0), where every FIFO request must be granted.
fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Uid:"))
                .map(|l| l.split_whitespace().nth(1) == Some("0"))
        })
        .unwrap_or(false)
}

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} is a number in {v}"))
}

/// A summary is a consistent set of order statistics of `count` samples.
fn check_summary(s: &Value) -> u64 {
    let count = u(s, "count");
    let order = ["min_ns", "p50_ns", "p90_ns", "p99_ns", "p999_ns", "max_ns"].map(|k| u(s, k));
    assert!(
        order.windows(2).all(|w| w[0] <= w[1]),
        "percentiles out of order: {s}"
    );
    let buckets = s["buckets"].as_array().expect("buckets");
    let total: u64 = buckets.iter().map(|b| b[1].as_u64().expect("bucket count")).sum();
    assert_eq!(total, count, "buckets hold every sample: {s}");
    if count > 0 {
        let mean = s["mean_ns"].as_f64().expect("mean");
        assert!(
            (order[0] as f64) <= mean && mean <= order[5] as f64,
            "mean inside [min, max]: {s}"
        );
        // Upper bounds are increasing powers of two and the largest covers the maximum.
        let last = buckets.last().and_then(|b| b[0].as_u64()).expect("bound");
        assert!(last.is_power_of_two() && last > order[5], "{s}");
    }
    count
}

/// The label of a measurement that asked for SCHED_FIFO: granted as root (with a priority and nothing
/// refused), else SCHED_OTHER, priority 0 (outside CI only: not being root is a skip).
fn check_fifo_label(test: &str, l: &Value) {
    if is_root() {
        assert_eq!(l["policy"], "SCHED_FIFO", "root asked for SCHED_FIFO: {l}");
        assert!(
            l["priority"].as_u64().is_some_and(|p| (1..=99).contains(&p)),
            "{l}"
        );
        return;
    }
    skip(
        test,
        "not root: SCHED_FIFO is refused, so only the SCHED_OTHER label is checked",
    );
    check_other_label(l);
}

/// The label of a SCHED_OTHER measurement (or a refused FIFO request).
fn check_other_label(l: &Value) {
    // Regression: a thread that inherited SCHED_FIFO was labelled SCHED_OTHER with priority 80.
    assert_eq!(
        (l["policy"].as_str(), l["priority"].as_u64()),
        (Some("SCHED_OTHER"), Some(0)),
        "{l}"
    );
}

#[test]
fn cost_reports_every_joint_count_with_a_replay_that_matches() {
    let v = run_json("cost", &[]);
    let points = v["cost"]["points"].as_array().expect("points");
    let joints: Vec<u64> = points.iter().map(|p| u(p, "joints")).collect();
    assert_eq!(joints, [1, 2, 4, 8, 16, 32, 64]);
    for p in points {
        assert_eq!(p["replay_mismatches"], 0, "{p}");
        assert_eq!(p["faulted_joints"], 0, "{p}");
        assert!(check_summary(&p["engine"]) >= 50);
        check_summary(&p["engine_with_sim"]);
        for k in [
            "p50_fraction_of_period",
            "p99_fraction_of_period",
            "p50_per_joint_ns",
        ] {
            assert!(p[k].as_f64().is_some_and(|x| x > 0.0), "{k} in {p}");
        }
    }
    let g = &v["cost"]["growth"];
    for k in ["slope_ns_per_joint", "intercept_ns", "r_squared"] {
        assert!(g[k].as_f64().is_some(), "{k} in {g}");
    }
    for k in ["kernel", "kernel_version", "preemption", "cpu_model", "governor"] {
        assert!(v["machine"][k].as_str().is_some(), "machine.{k}");
    }
    assert!(v["machine"]["can_fifo"].is_boolean());
}

#[test]
fn wakeup_reports_ours_and_cyclictest_or_why_not() {
    let v = run_json("wakeup", &["--period", "500"]);
    let w = &v["wakeup"];
    assert_eq!(w["period_ns"], 500_000);
    assert!(check_summary(&w["ours"]) > 0);
    assert_eq!(u(&w["ours"], "count"), u(&w["ours_us"], "count"));
    let test = "wakeup_reports_ours_and_cyclictest_or_why_not";
    check_fifo_label(test, &w["sched"]);
    if !have("cyclictest") {
        skip(test, "cyclictest not installed (apt-get install rt-tests)");
        let e = w["cyclictest_error"]
            .as_str()
            .expect("the missing baseline is reported");
        assert!(e.contains("rt-tests"), "{e}");
        return;
    }
    if !is_root() {
        // cyclictest refuses SCHED_FIFO without privileges: its own complaint is reported.
        let e = w["cyclictest_error"].as_str().expect("the refusal is reported");
        assert!(e.starts_with("cyclictest ") && e.contains(" failed: "), "{e}");
        return;
    }
    // As root: a real cyclictest run at the same period and FIFO priority, its histogram parsed.
    assert!(w["cyclictest_error"].is_null(), "{w}");
    let n = check_summary(&w["cyclictest"]);
    // 0.2 s at 500 µs: ~400 loops (at least half, whatever the machine's load).
    assert!(n >= 200, "{n} cyclictest samples: {w}");
    assert!(u(&w["cyclictest"], "max_ns") > 0, "a real run waits > 0 ns: {w}");
    let c = w["cyclictest_command"].as_str().expect("command");
    let priority = w["sched"]["priority"].as_u64().unwrap();
    assert!(
        c.starts_with("cyclictest ") && c.contains("-i500") && c.contains(&format!("-p{priority}")),
        "{c}"
    );
}

#[test]
fn ipc_reports_five_transports_for_both_payloads() {
    let v = run_json("ipc", &[]);
    let ipc = v["ipc"].as_array().expect("ipc");
    let payloads: Vec<&str> = ipc.iter().map(|r| r["payload"].as_str().unwrap()).collect();
    assert_eq!(payloads, ["JointState", "StateSample"]);
    for r in ipc {
        check_fifo_label(
            "ipc_reports_five_transports_for_both_payloads",
            &r["publisher_sched"],
        );
        let rows = r["rows"].as_array().unwrap();
        let names: Vec<&str> = rows.iter().map(|x| x["transport"].as_str().unwrap()).collect();
        assert_eq!(
            names,
            [
                "iceoryx2, 1 subscriber",
                "iceoryx2, 4 subscribers",
                "iceoryx2, 16 subscribers",
                "Unix datagram socket",
                "UDP, 127.0.0.1"
            ]
        );
        for x in rows {
            assert!(check_summary(&x["latency"]) > 0, "{x}");
            check_summary(&x["send_cost"]);
            assert!(x["lost"].as_u64().is_some());
        }
    }
}

#[test]
fn reaction_reports_three_buses_times_three_joint_counts() {
    let v = run_json("reaction", &[]);
    let rows = v["reaction"]["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 9);
    let joints: Vec<u64> = rows.iter().map(|r| u(r, "joints")).collect();
    assert_eq!(joints, [1, 6, 32, 1, 6, 32, 1, 6, 32]);
    for r in rows {
        check_summary(&r["reaction"]);
        check_fifo_label(
            "reaction_reports_three_buses_times_three_joint_counts",
            &r["sched"],
        );
        assert!(r["unmatched"].as_u64().is_some());
        assert!(r["board"]["stale_syncs"].as_u64().is_some() && r["board"]["tx_full"].as_u64().is_some());
    }
}

#[test]
fn load_reports_both_policies_and_the_load_or_why_not() {
    let v = run_json("load", &[]);
    let l = &v["load"];
    assert!(
        check_summary(&l["other"]) > 0 && check_summary(&l["fifo"]) > 0,
        "{l}"
    );
    check_other_label(&l["other_sched"]);
    check_fifo_label(
        "load_reports_both_policies_and_the_load_or_why_not",
        &l["fifo_sched"],
    );
    if have("stress-ng") {
        let c = l["stress_command"].as_str().expect("stress-ng ran");
        assert!(c.contains("--timeout"), "{c}");
        assert!(l["stress_error"].is_null(), "{l}");
    } else {
        skip(
            "load_reports_both_policies_and_the_load_or_why_not",
            "stress-ng not installed (apt-get install stress-ng)",
        );
        assert!(
            l["stress_error"]
                .as_str()
                .is_some_and(|e| e.contains("stress-ng"))
        );
    }
}

#[test]
fn markdown_is_the_default_output_and_report_writes_it() {
    let dir = std::env::temp_dir().join(format!("rtd-bench-smoke-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("report.md");
    let out = run_bounded(bench(&[
        "cost",
        "--duration",
        "0.05",
        "--report",
        file.to_str().unwrap(),
    ]));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(s.starts_with("# rtd-bench report") && s.contains("| 64 |"), "{s}");
    assert!(s.contains("| kernel |") && s.contains("| preemption |"), "{s}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), s);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_arguments_are_refused() {
    for args in [
        &["cost", "--duration", "0"][..],
        &["cost", "--period", "0"],
        &["wakeup", "--priority", "100"],
    ] {
        let out = run_bounded(bench(args));
        assert!(!out.status.success(), "{args:?} accepted");
    }
}

#[test]
fn an_unprivileged_run_is_labelled_sched_other() {
    if !is_root() || !have("setpriv") {
        skip(
            "an_unprivileged_run_is_labelled_sched_other",
            "needs root to drop to nobody with setpriv (util-linux)",
        );
        return;
    }
    let mut c = Command::new("setpriv");
    c.args([
        "--reuid=65534",
        "--regid=65534",
        "--clear-groups",
        "--inh-caps=-all",
        "--bounding-set=-all",
        "--",
        env!("CARGO_BIN_EXE_rtd-bench"),
        "wakeup",
        "--duration",
        "0.2",
        "--json",
    ]);
    let out = run_bounded(c);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && stderr.contains("Permission denied") {
        skip(
            "an_unprivileged_run_is_labelled_sched_other",
            &format!("nobody cannot execute the test binary: {stderr}"),
        );
        return;
    }
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("SCHED_FIFO will be refused"), "{stderr}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["machine"]["can_fifo"], false);
    let l = &v["wakeup"]["sched"];
    assert_eq!(l["policy"], "SCHED_OTHER", "{l}");
    assert_eq!(l["priority"], 0, "{l}");
    let refused = l["refused"].as_array().expect("refused");
    assert!(
        refused.iter().any(|r| r
            .as_str()
            .is_some_and(|r| r.contains("SCHED_FIFO priority 80 refused"))),
        "{l}"
    );
    assert!(check_summary(&v["wakeup"]["ours"]) > 0);
}

#[test]
fn plot_writes_a_png_per_measurement() {
    let font = std::env::var_os(rtd_bench::plot::FONT_ENV)
        .map_or_else(|| rtd_bench::plot::DEFAULT_FONT.into(), std::path::PathBuf::from);
    if !font.exists() {
        skip(
            "plot_writes_a_png_per_measurement",
            "no font (apt-get install fonts-dejavu-core)",
        );
        return;
    }
    let dir = std::env::temp_dir().join(format!("rtd-bench-plot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = run_bounded(bench(&[
        "cost",
        "--duration",
        "0.05",
        "--json",
        "--plot",
        dir.to_str().unwrap(),
    ]));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let png = std::fs::read(dir.join("cost.png")).expect("cost.png written");
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
        "{} bytes",
        png.len()
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["errors"].as_array().map(Vec::len), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn all_runs_every_measurement_in_one_process() {
    // The combination that once hung the machine: the earlier phases' SCHED_FIFO and mlockall leaked
    // into the main thread and from there into stress-ng. Every section must be there, and the load's
    // SCHED_OTHER row must really be SCHED_OTHER (priority 0).
    let v = run_json("all", &[]);
    for k in ["cost", "wakeup", "reaction", "load"] {
        assert!(v[k].is_object(), "{k} missing");
    }
    assert_eq!(v["ipc"].as_array().map(Vec::len), Some(2));
    check_other_label(&v["load"]["other_sched"]);
    check_fifo_label(
        "all_runs_every_measurement_in_one_process",
        &v["load"]["fifo_sched"],
    );
}

/// A reader that closes the pipe (`rtd-bench cost | head -1`) ends the run quietly with status 0 (the
/// progress lines on stderr still come), never a panic.
#[test]
fn a_closed_stdout_ends_quietly_with_status_0() {
    for json in [false, true] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let mut cmd = bench(&["cost", "--duration", "0.05"]);
        if json {
            cmd.arg("--json");
        }
        let out = cmd.stdout(writer).stderr(Stdio::piped()).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "json {json}: {stderr}");
        assert!(!stderr.contains("panicked"), "json {json}: {stderr}");
    }
}

/// A standard error that fails every write changes no exit code (it panicked with 101 before
/// rtd-cli-support's `errln!`): a measurement that fails (its plot cannot be written), a usage error.
#[test]
fn a_closed_stderr_keeps_every_exit_code() {
    use rtd_test_support::pipe::{Closed, into_closed_pipe};
    for (args, want) in [
        (
            &["cost", "--duration", "0.01", "--plot", "/proc/rtd-bench-cannot"][..],
            1,
        ),
        (&["frobnicate"], 2),
    ] {
        let (code, stdout) = into_closed_pipe(&mut bench(args), Closed::Stderr);
        assert_eq!(code, Some(want), "rtd-bench {args:?}: {stdout}");
    }
}
