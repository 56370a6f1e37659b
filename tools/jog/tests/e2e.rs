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

use std::f64::consts::PI;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use support::sim::Sim;
use support::{example_path, json, stderr, stdout};

/// The overruns the daemon logged while a `jog` call ran (`Sim` is the shared harness, `support::sim`).
trait Windows {
    fn seq_and_overruns(&self) -> (u64, u64);
    fn logged_overruns(&self) -> Vec<Overrun>;
    fn windowed(&self, args: &[&str]) -> Windowed;
}

impl Windows for Sim {
    /// The latest state's sequence number and the daemon's overrun count at it (`jog status --json`).
    fn seq_and_overruns(&self) -> (u64, u64) {
        let v = json(&self.jog(&["status", "--json"]));
        (
            v["seq"].as_u64().expect("seq"),
            v["overruns"].as_u64().expect("overruns"),
        )
    }

    /// Every overrun the daemon logged (`cycle N: overrun, B period(s) skipped (late L ns, busy D ns)`).
    fn logged_overruns(&self) -> Vec<Overrun> {
        self.log().lines().filter_map(Overrun::parse).collect()
    }

    /// `jog <args>` and the overruns the daemon logged in its window: after the state seen just before the
    /// call, up to the state seen just after it.
    fn windowed(&self, args: &[&str]) -> Windowed {
        let (from_seq, _) = self.seq_and_overruns();
        let out = self.jog(args);
        let (to_seq, overruns) = self.seq_and_overruns();
        // The daemon logs from a non-RT thread every 20 ms: wait until its log holds every overrun counted
        // so far (bounded: a flooded log ring drops records, and then the window is what was logged).
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut all = self.logged_overruns();
        while (all.len() as u64) < overruns && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
            all = self.logged_overruns();
        }
        let in_window = all
            .into_iter()
            .filter(|o| o.cycle > from_seq && o.cycle <= to_seq)
            .collect();
        Windowed {
            out,
            from_seq,
            to_seq,
            overruns: in_window,
        }
    }
}

/// One overrun of the RT thread, as the daemon logged it.
#[derive(Clone, Copy, Debug)]
struct Overrun {
    cycle: u64,
    skipped: u64,
    late_ns: u64,
    busy_ns: u64,
}

impl Overrun {
    fn parse(line: &str) -> Option<Self> {
        let rest = line.split("cycle ").nth(1)?;
        let (cycle, rest) = rest.split_once(": overrun, ")?;
        let (skipped, rest) = rest.split_once(" period(s) skipped (late ")?;
        let (late, rest) = rest.split_once(" ns, busy ")?;
        let busy = rest.split(' ').next()?;
        Some(Self {
            cycle: cycle.parse().ok()?,
            skipped: skipped.parse().ok()?,
            late_ns: late.parse().ok()?,
            busy_ns: busy.parse().ok()?,
        })
    }

    /// How long no cycle ran (no command went to the board, no control was applied): from this cycle's due
    /// time to the next cycle that ran, ns.
    fn away_ns(&self) -> u64 {
        (self.skipped + 1) * PERIOD_NS
    }
}

/// A `jog` call and the overruns in its window.
struct Windowed {
    out: Output,
    from_seq: u64,
    to_seq: u64,
    overruns: Vec<Overrun>,
}

impl Windowed {
    /// The longest time the RT thread was away in the window, ns (0: no overrun).
    fn longest_away_ns(&self) -> u64 {
        self.overruns.iter().map(Overrun::away_ns).max().unwrap_or(0)
    }

    /// What the stderr note of a retry says about the evidence.
    fn evidence(&self) -> String {
        let each: Vec<String> = self
            .overruns
            .iter()
            .map(|o| {
                format!(
                    "cycle {}: {} skipped, late {:.1} ms, busy {:.1} ms",
                    o.cycle,
                    o.skipped,
                    o.late_ns as f64 * 1e-6,
                    o.busy_ns as f64 * 1e-6
                )
            })
            .collect();
        format!(
            "cycles {}..={}: {} overrun(s), longest {:.1} ms away [{}]",
            self.from_seq,
            self.to_seq,
            self.overruns.len(),
            self.longest_away_ns() as f64 * 1e-6,
            each.join("; ")
        )
    }
}

/// The loop period of `rtd --sim` (`period_us` in config/sim.toml), ns.
const PERIOD_NS: u64 = 1_000_000;
/// The simulated motor board's command watchdog (`watchdog_ms` in config/sim.toml), ns.
const WATCHDOG_NS: u64 = 20_000_000;
/// The paper's move, rad (3π/2).
const PAPER_MOVE_RAD: f64 = 1.5 * PI;
/// The paper's goal for it: overshoot, % of the step, and settling within ±0.5 %, s.
const MAX_OVERSHOOT_PCT: f64 = 0.5;
const MAX_SETTLING_S: f64 = 0.76;
/// A cycle missed for longer than this lets the simulated plant (which runs on in real time) drift
/// without control, which can cost the figures (as in `rtd/tests/daemon_move.rs`), ns.
const STALL_NS: u64 = 2_000_000;

/// Why the paper's move, reported by `jog move --wait --json` as `v`, misses the paper's goal.
fn paper_goal(v: &serde_json::Value) -> Result<(), String> {
    let overshoot = v["overshoot_pct"].as_f64();
    let settling = v["settling_time_s"].as_f64();
    match (v["status"].as_str(), overshoot, settling) {
        (Some("settled"), Some(o), Some(t)) if o <= MAX_OVERSHOOT_PCT && t <= MAX_SETTLING_S => Ok(()),
        _ => Err(format!(
            "the paper's goal is overshoot ≤ {MAX_OVERSHOOT_PCT} % and settling ≤ {MAX_SETTLING_S} s, settled: {v}"
        )),
    }
}

/// The paper's move from 0 (the joint is homed and at rest there) as `jog move --wait --json` reports it;
/// once more from 0 if it missed the goal and its window holds a stall longer than [`STALL_NS`].
fn paper_move(sim: &Sim) -> serde_json::Value {
    let target = PAPER_MOVE_RAD.to_string();
    let attempt = || {
        let w = sim.windowed(&["move", &target, "--wait", "--json"]);
        let v = json(&w.out);
        eprintln!("jog move {target} --wait --json on rtd --sim: {v}");
        // Where it started: the setpoint at rest at 0 (homed there, or back there for a retry).
        assert!(v["start_rad"].as_f64().is_some_and(|x| x.abs() < 1e-3), "{v}");
        assert_eq!(v["target_rad"], PAPER_MOVE_RAD, "{v}");
        (w, v)
    };
    let (w, v) = attempt();
    let Err(why) = paper_goal(&v) else { return v };
    assert!(
        w.longest_away_ns() > STALL_NS,
        "{why}\nno RT stall in the move's window to explain it ({})\n{}",
        w.evidence(),
        sim.log()
    );
    eprintln!(
        "the paper's move missed its goal after an RT stall in its own window ({}): back to 0 and once more",
        w.evidence()
    );
    if w.out.status.code() != Some(0) {
        assert_eq!(sim.jog(&["clear"]).status.code(), Some(0));
        assert_eq!(sim.jog(&["enable"]).status.code(), Some(0));
    }
    let o = sim.jog(&["move", "0", "--wait"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let (w, v) = attempt();
    if let Err(why) = paper_goal(&v) {
        panic!("retry: {why}\n({})\n{}", w.evidence(), sim.log());
    }
    v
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
