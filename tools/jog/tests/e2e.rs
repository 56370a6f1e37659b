//! End to end: the real daemon (`rtd --sim`, the paper's wrist joint simulated in-process) driven by
//! the `jog` binary and the two examples. `jog move --wait`'s own figures of the paper's 3π/2 move must
//! meet the paper's goal (overshoot ≤ 0.5 %, settling ±0.5 % ≤ 0.76 s).
//!
//! The machines are shared: the RT thread can stall for 10–25 ms. A move that misses its goal is made once
//! more only if the daemon's own overrun log shows a stall *within that move's window* (the cycles between
//! the command and the verdict) long enough to explain it, and the retry says so on stderr; it starts from
//! the same position and is checked the same way.
//!
//! The `rtd` binary is taken from `RTD_BIN`, else from the same target directory as `jog` (a workspace
//! `cargo test` builds it for rtd's own tests). `cargo test -p rtd-jog` alone does not build it: run
//! `cargo build -p rtd --bin rtd` first, or this test fails and says so.

mod support;

use std::process::{Command, Output};

use support::paper::{Jogged, PAPER_MOVE_RAD, PERIOD_NS, WATCHDOG_NS, Windowed, paper_move};
use support::sim::Sim;
use support::{example_path, json, stderr, stdout};

/// The local daemon as the paper's move judges it (`support::paper`; `remote_netns.rs` drives one through
/// rtd-bridge).
impl Jogged for Sim {
    fn jog(&self, args: &[&str]) -> Output {
        Sim::jog(self, args)
    }

    fn log(&self) -> String {
        rtd_test_support::daemon::Daemon::log(self)
    }
}

#[test]
fn jog_and_the_examples_drive_rtd_sim() {
    let sim = Sim::start("e2e");

    let o = sim.jog(&["status"]);
    let out = stdout(&o);
    assert!(
        out.contains("wrist") && out.contains("disabled") && out.contains("not-homed"),
        "{out}"
    );

    let o = sim.jog(&["enable"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(stdout(&o).contains("wrist (0): enable accepted"));

    // Unhomed (fresh state file): the engine's typed rejection, exit 1.
    let o = sim.jog(&["move", "1.0", "--wait", "--json"]);
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert_eq!(json(&o)["reason_code"], "not-homed");

    let o = sim.jog(&["home"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");

    // The paper's experiment through jog: its own figures of the move meet the paper's goal.
    let v = paper_move(&sim);
    let duration = v["duration_s"].as_f64().unwrap();
    let settling = v["settling_time_s"].as_f64().unwrap();
    assert!(duration > 0.0 && settling > 0.0, "{v}");
    assert!(
        v["final_error_rad"].as_f64().unwrap().abs() <= 0.005 * PAPER_MOVE_RAD,
        "{v}"
    );
    assert!(v["peak_iq_a"].as_f64().unwrap() > 0.0, "{v}");

    let o = sim.jog(&["status", "--json"]);
    let v = json(&o);
    let wrist = &v["joints"][0];
    assert_eq!(
        (wrist["name"].as_str(), wrist["mode"].as_str()),
        (Some("wrist"), Some("enabled"))
    );
    assert_eq!(wrist["homed"], true);
    assert!(
        (wrist["position_rad"].as_f64().unwrap() - PAPER_MOVE_RAD).abs() < 0.01,
        "{v}"
    );
    assert!(v["stats"]["cycles"].as_u64().unwrap() > 100, "{v}");
    // The CAN counters of the bus and the joint: the simulated boards answered every cycle.
    assert!(v["stats"]["buses"][0]["rx_frames"].as_u64().unwrap() > 100, "{v}");
    let can = &v["stats"]["joints"][0];
    assert!(can["rx_frames"].as_u64().unwrap() > 100, "{v}");
    assert_eq!(can["crc_errors"], 0, "{v}");

    // Human form of the same, back by a relative move.
    let start = PAPER_MOVE_RAD.to_string();
    let back = format!("{:.4}", PAPER_MOVE_RAD - 0.5);
    let relative = || sim.windowed(&["move", "-0.5", "--rel", "--wait"]);
    let mut w = relative();
    let stalled = |w: &Windowed| {
        // The board's watchdog after a stall longer than it, or the daemon's own `timing` fault (a burst of
        // overruns beyond `[rt] overrun_budget`), with the overruns in this move's window as the evidence.
        let e = stderr(&w.out);
        (e.contains("watchdog") && w.longest_away_ns() + PERIOD_NS > WATCHDOG_NS)
            || (e.contains("timing") && w.longest_away_ns() > 0)
    };
    if w.out.status.code() == Some(1)
        && (stderr(&w.out).contains("watchdog") || stderr(&w.out).contains("timing"))
    {
        // The board disables itself when no command arrives within its watchdog, as a real one would: only a
        // stall of the RT thread in this move's own window, longer than the watchdog, explains that on the
        // simulated joint, and it says nothing about jog. Clear, go back to the start, and make the same move.
        assert!(
            stalled(&w),
            "the move faulted on the board's watchdog or the timing fault without an RT stall in its window \
             ({}):\n{}\n{}",
            w.evidence(),
            stderr(&w.out),
            sim.log()
        );
        eprintln!(
            "the relative move faulted on the board's watchdog or the timing fault after an RT stall in its own \
             window ({}): \
             clearing, back to {start} and once more",
            w.evidence()
        );
        assert_eq!(sim.jog(&["clear"]).status.code(), Some(0));
        assert_eq!(sim.jog(&["enable"]).status.code(), Some(0));
        let o = sim.jog(&["move", &start, "--wait"]);
        assert_eq!(o.status.code(), Some(0), "{o:?}");
        w = relative();
    }
    let o = w.out;
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let out = stdout(&o);
    assert!(
        out.contains(&format!("wrist (0): move {:.4} -> {back} rad", PAPER_MOVE_RAD))
            && out.contains("settling ±0.5%"),
        "{out}"
    );

    let o = sim.jog(&["watch", "--for", "0.4", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let frames: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(frames.len() >= 3, "{} frames", frames.len());
    let seqs: Vec<u64> = frames.iter().map(|f| f["seq"].as_u64().unwrap()).collect();
    assert!(
        seqs.windows(2).all(|w| w[0] < w[1]),
        "frames show the live state: {seqs:?}"
    );
    assert_eq!(frames[0]["joints"][0]["name"], "wrist");
    assert_eq!(frames[0]["fault_history"].as_array().map(Vec::len), Some(0));

    let o = Command::new(example_path("subscriber"))
        .args(["--instance", &sim.instance, "--count", "3", "--every", "50"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert_eq!(
        stdout(&o)
            .lines()
            .filter(|l| l.contains(" wrist enabled "))
            .count(),
        3,
        "{}",
        stdout(&o)
    );

    let o = Command::new(example_path("planner"))
        .args([
            "--instance",
            &sim.instance,
            "--seconds",
            "1",
            "--amplitude",
            "0.2",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}\n{}", stderr(&o));
    eprintln!("planner on rtd --sim: {}", stdout(&o));
    assert!(stdout(&o).contains("streamed "), "{}", stdout(&o));

    let o = sim.jog(&["jog", "0.2", "--for", "0.3", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(json(&o)["renewals"].as_u64().unwrap() >= 2);

    assert_eq!(sim.jog(&["stop"]).status.code(), Some(0));
    let o = sim.jog(&["move", "0.5", "--rel"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not allowed in mode quick-stop"),
        "{}",
        stderr(&o)
    );
    assert_eq!(sim.jog(&["disable"]).status.code(), Some(0));
    assert_eq!(sim.jog(&["clear"]).status.code(), Some(0));
}
