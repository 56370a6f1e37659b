//! The whole run's results, as JSON (serde) and as a markdown report.
//!
//! Tables show µs with two decimals; every comparison is a ratio of two figures measured in the same
//! invocation, next to the absolute figures it is made of. Rendering only; nothing is measured here.

use std::fmt::Write as _;

use serde::Serialize;

use crate::cost::CostReport;
use crate::e2e::E2eReport;
use crate::hist::{PERCENTILES, Summary, ratios};
use crate::ipc::IpcReport;
use crate::machine::Machine;
use crate::reaction::ReactionReport;
#[cfg(feature = "topside")]
use crate::topside::TopsideReport;
use crate::wakeup::{LoadReport, WakeupReport};

/// The settings of the run.
#[derive(Clone, Debug, Serialize)]
pub struct RunSettings {
    /// The command line.
    pub command: String,
    /// `--duration`, s (per measurement).
    pub duration_s: f64,
    /// `--period`, ns.
    pub period_ns: u64,
    /// `--priority` (SCHED_FIFO).
    pub priority: u8,
    /// `--cpu`.
    pub cpu: Option<usize>,
}

/// Everything one invocation measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Schema of this JSON (bumped on incompatible changes).
    pub schema: u32,
    /// The host.
    pub machine: Machine,
    /// The run's settings.
    pub settings: RunSettings,
    /// Measurement 4.
    pub cost: Option<CostReport>,
    /// Measurement 1.
    pub wakeup: Option<WakeupReport>,
    /// Measurement 2, one per payload type.
    pub ipc: Vec<IpcReport>,
    /// Measurement 3.
    pub reaction: Option<ReactionReport>,
    /// Measurement 5.
    pub load: Option<LoadReport>,
    /// End to end: the daemon's paths beside bare iceoryx2 (`rtd-bench e2e`).
    pub e2e: Option<E2eReport>,
    /// rtd-bridge beside a plain UDP relay (`rtd-bench topside`).
    #[cfg(feature = "topside")]
    pub topside: Option<TopsideReport>,
    /// Measurements that failed, with the reason.
    pub errors: Vec<String>,
}

fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1000.0)
}

fn ratio(x: Option<f64>) -> String {
    x.map_or_else(|| "–".to_owned(), |r| format!("{r:.2}"))
}

fn header(out: &mut String, first: &str, extra: &[&str]) {
    let _ = write!(out, "| {first} |");
    for p in PERCENTILES {
        let _ = write!(out, " {p} µs |");
    }
    let _ = write!(out, " count |");
    for e in extra {
        let _ = write!(out, " {e} |");
    }
    out.push('\n');
    out.push('|');
    for _ in 0..(PERCENTILES.len() + 2 + extra.len()) {
        out.push_str("---|");
    }
    out.push('\n');
}

fn row(out: &mut String, name: &str, s: &Summary, extra: &[String]) {
    let _ = write!(out, "| {name} |");
    for p in PERCENTILES {
        let _ = write!(out, " {} |", us(s.get(p).unwrap_or(0)));
    }
    let _ = write!(out, " {} |", s.count);
    for e in extra {
        let _ = write!(out, " {e} |");
    }
    out.push('\n');
}

/// The header of a table of ratio rows only.
fn ratio_header(out: &mut String, first: &str) {
    let _ = write!(out, "| {first} |");
    for p in PERCENTILES {
        let _ = write!(out, " {p} |");
    }
    out.push_str(" |\n|");
    for _ in 0..(PERCENTILES.len() + 2) {
        out.push_str("---|");
    }
    out.push('\n');
}

fn ratio_row(out: &mut String, name: &str, a: &Summary, b: &Summary) {
    let _ = write!(out, "| {name} |");
    for (_, r) in ratios(a, b) {
        let _ = write!(out, " **{}** |", ratio(r));
    }
    out.push_str(" |\n");
}

impl Report {
    /// The markdown report.
    #[must_use]
    pub fn markdown(&self) -> String {
        let mut o = String::new();
        let m = &self.machine;
        let _ = writeln!(o, "# rtd-bench report\n");
        let _ = writeln!(o, "`{}`\n", self.settings.command);
        let _ = writeln!(o, "| machine | |\n|---|---|");
        let _ = writeln!(o, "| kernel | {} |", m.kernel);
        let _ = writeln!(o, "| uname -v | {} |", m.kernel_version);
        let _ = writeln!(o, "| preemption | {} |", m.preemption);
        let _ = writeln!(o, "| CPU | {} × {} |", m.cpus, m.cpu_model);
        let _ = writeln!(o, "| governor | {} |", m.governor);
        let _ = writeln!(
            o,
            "| SCHED_FIFO allowed | {} |",
            if m.can_fifo {
                "yes"
            } else {
                "no: runs are SCHED_OTHER, labelled"
            }
        );
        let _ = writeln!(
            o,
            "| settings | period {} µs, priority {}, CPU {}, {} s per measurement |\n",
            self.settings.period_ns / 1000,
            self.settings.priority,
            self.settings
                .cpu
                .map_or_else(|| "any".to_owned(), |c| c.to_string()),
            self.settings.duration_s
        );
        if let Some(c) = &self.cost {
            self.cost_md(&mut o, c);
        }
        if let Some(w) = &self.wakeup {
            wakeup_md(&mut o, w);
        }
        for i in &self.ipc {
            ipc_md(&mut o, i);
        }
        if let Some(r) = &self.reaction {
            reaction_md(&mut o, r);
        }
        if let Some(l) = &self.load {
            load_md(&mut o, l);
        }
        if let Some(e) = &self.e2e {
            crate::e2e::markdown(&mut o, e);
        }
        #[cfg(feature = "topside")]
        if let Some(t) = &self.topside {
            crate::topside::markdown(&mut o, t);
        }
        for e in &self.errors {
            let _ = writeln!(o, "**failed:** {e}\n");
        }
        o
    }

    fn cost_md(&self, o: &mut String, c: &CostReport) {
        let _ = writeln!(
            o,
            "## Cost per cycle (Engine::cycle on a replay bus) vs joints, period {} µs\n",
            c.period_ns / 1000
        );
        header(
            o,
            "joints",
            &[
                "p50 % of period",
                "p99 % of period",
                "max % of period",
                "engine+sim p50 µs",
                "mismatch/faults",
            ],
        );
        for p in &c.points {
            row(
                o,
                &p.joints.to_string(),
                &p.engine,
                &[
                    format!("{:.2}", 100.0 * p.p50_fraction_of_period),
                    format!("{:.2}", 100.0 * p.p99_fraction_of_period),
                    format!("{:.2}", 100.0 * p.max_fraction_of_period),
                    us(p.engine_with_sim.p50_ns),
                    format!("{}/{}", p.replay_mismatches, p.faulted_joints),
                ],
            );
        }
        let g = c.growth;
        let _ = writeln!(
            o,
            "\nGrowth of p50: {:.0} ns + {:.0} ns/joint (R² = {:.4}).",
            g.intercept_ns, g.slope_ns_per_joint, g.r_squared
        );
        if let (Some(first), Some(last)) = (c.points.first(), c.points.last()) {
            let _ = writeln!(
                o,
                "p50 ratio {} joints / {} joint(s): **{:.1}**; goal for {} joints (< 10 % of the period at p99): **{}**.\n",
                last.joints,
                first.joints,
                last.engine.p50_ns as f64 / first.engine.p50_ns.max(1) as f64,
                last.joints,
                if last.p99_fraction_of_period < 0.10 {
                    "met"
                } else {
                    "NOT met"
                }
            );
        }
    }
}

fn wakeup_md(o: &mut String, w: &WakeupReport) {
    let _ = writeln!(
        o,
        "## Wake-up latency: rtd's Periodic vs cyclictest ({}), period {} µs, {} A/B segments each\n",
        w.sched.short(),
        w.period_ns / 1000,
        w.segments
    );
    header(o, "loop", &[]);
    row(o, "rtd (ns resolution)", &w.ours, &[]);
    row(o, "rtd (truncated to µs)", &w.ours_us, &[]);
    match &w.cyclictest {
        Some(ct) => {
            row(o, "cyclictest", ct, &[]);
            ratio_row(o, "ratio rtd(µs) / cyclictest", &w.ours_us, ct);
            if let Some(c) = &w.cyclictest_command {
                let _ = writeln!(o, "\nBaseline: `{c}` per segment.");
            }
        }
        None => {
            let _ = writeln!(
                o,
                "\ncyclictest: {}",
                w.cyclictest_error.as_deref().unwrap_or("did not run")
            );
        }
    }
    o.push('\n');
}

fn ipc_md(o: &mut String, r: &IpcReport) {
    let _ = writeln!(
        o,
        "## IPC latency of a {} ({} B), publish → receive, every {} µs, publisher {}\n",
        r.payload,
        r.payload_bytes,
        r.period_ns / 1000,
        r.publisher_sched.short()
    );
    header(o, "transport", &["lost", "send p50 µs", "send p99 µs"]);
    for x in &r.rows {
        row(
            o,
            &x.transport,
            &x.latency,
            &[x.lost.to_string(), us(x.send_cost.p50_ns), us(x.send_cost.p99_ns)],
        );
    }
    if let Some(base) = r.rows.first() {
        for x in r.rows.iter().skip(1) {
            ratio_row(
                o,
                &format!("ratio {} / {}", x.transport, base.transport),
                &x.latency,
                &base.latency,
            );
        }
    }
    o.push('\n');
}

fn reaction_md(o: &mut String, r: &ReactionReport) {
    let _ = writeln!(
        o,
        "## Reaction: boards' frames available → command written, period {} µs\n",
        r.period_ns / 1000
    );
    header(
        o,
        "bus, joints",
        &["unmatched cycles", "boards: stale SYNCs / tx full"],
    );
    for x in &r.rows {
        row(
            o,
            &format!("{}, {}", x.bus, x.joints),
            &x.reaction,
            &[
                x.unmatched.to_string(),
                format!("{} / {}", x.board.stale_syncs, x.board.tx_full),
            ],
        );
    }
    if let Some(s) = r.rows.first() {
        let _ = writeln!(o, "\nEngine thread: {}.\n", s.sched.short());
    }
    let n = crate::reaction::JOINTS.len();
    if r.rows.len() > n {
        ratio_header(o, "ratio (same percentile)");
    }
    for (i, b) in r.rows.iter().enumerate().skip(n) {
        if let Some(a) = r.rows.get(i % n) {
            ratio_row(
                o,
                &format!("ratio {} / {}, {} joints", b.bus, a.bus, a.joints),
                &b.reaction,
                &a.reaction,
            );
        }
    }
    o.push('\n');
}

fn load_md(o: &mut String, l: &LoadReport) {
    let _ = writeln!(
        o,
        "## Wake-up latency under load, period {} µs\n",
        l.period_ns / 1000
    );
    match (&l.stress_command, &l.stress_error) {
        (Some(c), _) => {
            let _ = writeln!(o, "Load: `{c}`\n");
        }
        (None, Some(e)) => {
            let _ = writeln!(o, "**No load**: {e}\n");
        }
        _ => {}
    }
    header(o, "policy", &[]);
    row(o, &l.other_sched.short(), &l.other, &[]);
    row(o, &l.fifo_sched.short(), &l.fifo, &[]);
    ratio_row(o, "ratio OTHER / FIFO", &l.other, &l.fifo);
    o.push('\n');
}
