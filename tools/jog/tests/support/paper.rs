//! The paper's move as a test judges it, for every way jog reaches a daemon (locally in `e2e.rs`, through
//! rtd-bridge between two network namespaces in `remote_netns.rs`): the goal (overshoot ≤ 0.5 %, settling
//! ±0.5 % ≤ 0.76 s) and the one retry rule (a move that misses it is made once more only if the daemon's own
//! overrun log shows a stall within that move's window long enough to explain it, saying so on stderr).
#![allow(dead_code)] // each test binary uses a different subset

use std::f64::consts::PI;
use std::process::Output;
use std::time::{Duration, Instant};

use super::json;

/// A daemon that `jog` drives: how to run `jog <args>` against it and read its log.
pub trait Jogged {
    /// `jog <args>` against the daemon, to completion.
    fn jog(&self, args: &[&str]) -> Output;
    /// The daemon's log so far.
    fn log(&self) -> String;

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

    /// The overruns the daemon logged for cycles `from_seq + 1 ..= to_seq`, and how they read as evidence.
    fn stalls_between(&self, from_seq: u64, to_seq: u64) -> Stalls {
        Stalls {
            from_seq,
            to_seq,
            overruns: self
                .logged_overruns()
                .into_iter()
                .filter(|o| o.cycle > from_seq && o.cycle <= to_seq)
                .collect(),
        }
    }

    /// `jog <args>`, which must exit 0; if it failed on a latched watchdog or timing fault that an RT stall
    /// logged since cycle `since_seq` explains, once more after `clear` and `enable`, saying so on stderr.
    fn ok_unless_stalled(&self, args: &[&str], since_seq: u64) -> Output {
        let o = self.jog(args);
        if o.status.code() == Some(0) {
            return o;
        }
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        let (to_seq, _) = self.seq_and_overruns();
        let stalls = self.stalls_between(since_seq, to_seq);
        let explained = (e.contains("watchdog") && stalls.longest_away_ns() + PERIOD_NS > WATCHDOG_NS)
            || (e.contains("timing") && stalls.longest_away_ns() > 0);
        assert!(
            explained,
            "jog {args:?} failed and no RT stall since cycle {since_seq} explains it ({}): {o:?}\n{}",
            stalls.evidence(),
            self.log()
        );
        eprintln!(
            "jog {args:?} failed on a fault after an RT stall ({}): clear, enable and once more",
            stalls.evidence()
        );
        for again in [&["clear"][..], &["enable"], args] {
            let o = self.jog(again);
            assert_eq!(
                o.status.code(),
                Some(0),
                "retry: jog {again:?}: {o:?}\n{}",
                self.log()
            );
            if again == args {
                return o;
            }
        }
        unreachable!("the loop returns on its last command")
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
        let overruns = all
            .into_iter()
            .filter(|o| o.cycle > from_seq && o.cycle <= to_seq)
            .collect();
        Windowed {
            out,
            stalls: Stalls {
                from_seq,
                to_seq,
                overruns,
            },
        }
    }
}

/// One overrun of the RT thread, as the daemon logged it.
#[derive(Clone, Copy, Debug)]
pub struct Overrun {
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

/// The overruns the daemon logged in a window of cycles.
pub struct Stalls {
    pub from_seq: u64,
    pub to_seq: u64,
    pub overruns: Vec<Overrun>,
}

impl Stalls {
    /// The longest time the RT thread was away in the window, ns (0: no overrun).
    pub fn longest_away_ns(&self) -> u64 {
        self.overruns.iter().map(Overrun::away_ns).max().unwrap_or(0)
    }

    /// What the stderr note of a retry says about the evidence.
    pub fn evidence(&self) -> String {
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

/// A `jog` call and the overruns in its window.
pub struct Windowed {
    pub out: Output,
    pub stalls: Stalls,
}

impl Windowed {
    /// The longest time the RT thread was away in the window, ns (0: no overrun).
    pub fn longest_away_ns(&self) -> u64 {
        self.stalls.longest_away_ns()
    }

    /// What the stderr note of a retry says about the evidence.
    pub fn evidence(&self) -> String {
        self.stalls.evidence()
    }
}

/// The loop period of `rtd --sim` (`period_us` in config/sim.toml), ns.
pub const PERIOD_NS: u64 = 1_000_000;
/// The simulated motor board's command watchdog (`watchdog_ms` in config/sim.toml), ns.
pub const WATCHDOG_NS: u64 = 20_000_000;
/// The paper's move, rad (3π/2).
pub const PAPER_MOVE_RAD: f64 = 1.5 * PI;
/// The paper's goal for it: overshoot, % of the step, and settling within ±0.5 %, s.
pub const MAX_OVERSHOOT_PCT: f64 = 0.5;
pub const MAX_SETTLING_S: f64 = 0.76;
/// A cycle missed for longer than this lets the simulated plant (which runs on in real time) drift
/// without control, which can cost the figures (as in `rtd/tests/daemon_move.rs`), ns.
pub const STALL_NS: u64 = 2_000_000;

/// Why the paper's move, reported by `jog move --wait --json` as `v`, misses the paper's goal.
pub fn paper_goal(v: &serde_json::Value) -> Result<(), String> {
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
pub fn paper_move(sim: &impl Jogged) -> serde_json::Value {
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
