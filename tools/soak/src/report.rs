//! From what the run observed to figures and goals: sequence gaps (subscriber and recorder), faults
//! and their attribution to RT stalls, overruns and their distribution, RSS growth, `/dev/shm`, the
//! iceoryx2 root and fds before and after, the recorder's files; then `soak.json`, `soak.md` and
//! the list of missed goals (each with by how much). No I/O except writing those two files.

use std::collections::BTreeMap;

use rtd_ipc_types::FaultBits;
use serde::Serialize;

use crate::daemon_log::{self, DaemonLog, Overrun};
use crate::driver::StatsDelta;
use crate::probe;
use crate::recordings::{self, RecorderAccount};
use crate::soak::Observed;

/// A fault within this many cycles after an RT stall longer than the board watchdog is the stall's.
pub const ATTRIBUTION_WINDOW_CYCLES: u64 = 200;
/// A restarted recorder's first sample must come within this long of its spawn, s.
pub const RECORDER_START_BOUND_S: f64 = 5.0;
/// Slack on top of the flush interval for a killed recorder's lost tail, s.
pub const TAIL_SLACK_S: f64 = 0.25;
/// The name ending of iceoryx2's per-domain node counter in `/dev/shm`.
pub const GLOBAL_MGMT_SUFFIX: &str = "global_mgmt";
/// RSS growth after the warm-up, KiB (goal: under 1 MB).
pub const RSS_GROWTH_BOUND_KIB: u64 = 1024;

/// One goal.
#[derive(Clone, Debug, Serialize)]
pub struct Goal {
    /// What.
    pub name: String,
    /// The target.
    pub target: String,
    /// What was measured.
    pub measured: String,
    /// Met.
    pub met: bool,
}

/// A fault with its attribution.
#[derive(Clone, Debug, Serialize)]
pub struct FaultAccount {
    /// Seconds since the load started.
    pub t_s: f64,
    /// Joint index.
    pub joint: u16,
    /// Fault names.
    pub faults: String,
    /// The cycle.
    pub seq: u64,
    /// The longest overrun within the window before it, if any.
    pub preceding: Option<Overrun>,
    /// That overrun left more than the board watchdog between two commands: the stall's fault.
    pub attributed: bool,
}

/// The overruns during the load.
#[derive(Clone, Debug, Default, Serialize)]
pub struct OverrunAccount {
    /// Overruns logged by the daemon during the load.
    pub count: u64,
    /// Periods skipped in total.
    pub skipped_periods: u64,
    /// Count by stall length (lateness + busy), bucket label → count.
    pub by_stall: BTreeMap<String, u64>,
    /// Count by periods skipped.
    pub by_skipped: BTreeMap<String, u64>,
    /// The ten longest stalls.
    pub longest: Vec<Overrun>,
    /// Overruns per minute of the load.
    pub per_minute: Vec<u64>,
    /// Stalls longer than the board watchdog.
    pub beyond_watchdog: u64,
    /// Cycles executed during the load (statistics delta).
    pub cycles: u64,
    /// Wake-up lateness over the load, ns: p50, p99, p99.9, max.
    pub lateness_ns: [u64; 4],
    /// The daemon's own count of dropped state samples during the load.
    pub state_drops: u64,
}

/// The summary.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Goals, in order.
    pub goals: Vec<Goal>,
    /// Faults.
    pub faults: Vec<FaultAccount>,
    /// Overruns.
    pub overruns: OverrunAccount,
    /// The recorder's files.
    pub recorder: RecorderAccount,
    /// RSS, KiB: at the start of the load, at the end of the warm-up, max after it, at the end.
    pub rss_kib: [u64; 4],
    /// Load average over the load: mean and max of the 1-minute figure.
    pub load1_mean_max: (f64, f64),
    /// The board watchdog the attribution used, ms.
    pub watchdog_ms: f64,
    /// What the daemon logged (counts).
    pub log_records_lost: u64,
    /// Faults the daemon logged as latched during the load.
    pub log_faults: usize,
    /// ERROR lines of the daemon's log.
    pub log_errors: Vec<String>,
}

impl Summary {
    /// The missed goals.
    pub fn missed(&self) -> impl Iterator<Item = &Goal> {
        self.goals.iter().filter(|g| !g.met)
    }
}

fn stall_bucket(ns: u64) -> &'static str {
    match ns / 1_000_000 {
        0..2 => "a: < 2 ms",
        2..5 => "b: 2-5 ms",
        5..10 => "c: 5-10 ms",
        10..20 => "d: 10-20 ms",
        20..50 => "e: 20-50 ms",
        50..100 => "f: 50-100 ms",
        _ => "g: >= 100 ms",
    }
}

fn skipped_bucket(n: u64) -> &'static str {
    match n {
        0..=1 => "1",
        2 => "2",
        3..=5 => "3-5",
        6..=20 => "6-20",
        _ => "> 20",
    }
}

fn overruns(
    log: &DaemonLog,
    stats: Option<StatsDelta>,
    span: (u64, u64),
    watchdog_ns: u64,
    period_ns: u64,
) -> OverrunAccount {
    let (c0, c1) = span;
    let during: Vec<Overrun> = log
        .overruns
        .iter()
        .filter(|o| (c0..=c1).contains(&o.cycle))
        .copied()
        .collect();
    let mut acc = OverrunAccount {
        count: during.len() as u64,
        ..OverrunAccount::default()
    };
    for o in &during {
        acc.skipped_periods += o.skipped;
        *acc.by_stall.entry(stall_bucket(o.stall_ns()).into()).or_insert(0) += 1;
        *acc.by_skipped
            .entry(skipped_bucket(o.skipped).into())
            .or_insert(0) += 1;
        acc.beyond_watchdog += u64::from(o.stall_ns() + period_ns > watchdog_ns);
    }
    let mut longest = during.clone();
    longest.sort_by_key(|o| std::cmp::Reverse(o.stall_ns()));
    longest.truncate(10);
    acc.longest = longest;
    if let Some(st) = stats {
        acc.cycles = st.cycles;
        acc.state_drops = st.state_drops;
        acc.lateness_ns = st.lateness_ns;
    }
    acc
}

fn goal(name: &str, target: impl Into<String>, measured: impl Into<String>, met: bool) -> Goal {
    Goal {
        name: name.into(),
        target: target.into(),
        measured: measured.into(),
        met,
    }
}

fn diff_map(a: &BTreeMap<String, u64>, b: &BTreeMap<String, u64>) -> String {
    let mut out = Vec::new();
    for k in a
        .keys()
        .chain(b.keys())
        .collect::<std::collections::BTreeSet<_>>()
    {
        let (x, y) = (a.get(k), b.get(k));
        if x != y {
            out.push(format!("{k}: {x:?} -> {y:?}"));
        }
    }
    if out.is_empty() {
        "unchanged".into()
    } else {
        out.join("; ")
    }
}

/// Judge the run. `log_text` is the daemon's stderr; `watchdog_ms` the joints' board watchdog,
/// `period_ns` the control period.
#[allow(clippy::too_many_lines)]
pub fn summarize(obs: &Observed, log_text: &str, watchdog_ms: f64, period_ns: u64) -> Summary {
    let log = daemon_log::parse(log_text);
    let d = &obs.driver;
    let watchdog_ns = (watchdog_ms * 1e6) as u64;
    let load_t0 = obs.load_ns.0;
    let t_s = |t_ns: u64| (t_ns as f64 - load_t0 as f64) * 1e-9;
    // Seq span of the load: from the driver's first to last sample.
    let span = (d.sequence.first.unwrap_or(0), d.sequence.last.unwrap_or(u64::MAX));
    let faults: Vec<FaultAccount> = d
        .faults
        .iter()
        .map(|f| FaultAccount {
            t_s: t_s(f.t_ns),
            joint: f.joint,
            faults: FaultBits::from_bits_retain(f.bits).to_string(),
            seq: f.seq,
            preceding: daemon_log::longest_before(&log.overruns, f.seq, ATTRIBUTION_WINDOW_CYCLES),
            // The stall's: a stall that left the board more than its watchdog between two commands, or the
            // daemon's own `timing` verdict (more overruns than `[rt] overrun_budget` in its window) with
            // those overruns in the log before it.
            attributed: daemon_log::stall_before(
                &log.overruns,
                f.seq,
                ATTRIBUTION_WINDOW_CYCLES,
                watchdog_ns,
                period_ns,
            )
            .is_some()
                || (FaultBits::from_bits_retain(f.bits).contains(FaultBits::TIMING)
                    && daemon_log::longest_before(&log.overruns, f.seq, ATTRIBUTION_WINDOW_CYCLES).is_some()),
        })
        .collect();
    let mut ov = overruns(&log, d.stats, span, watchdog_ns, period_ns);
    let minutes = ((obs.load_ns.1.saturating_sub(load_t0)) as f64 / 60e9).ceil() as usize;
    ov.per_minute = vec![0; minutes.max(1)];
    if let Some(first) = d.sequence.first {
        // Cycle → time: the period is 1 ms of daemon time per executed cycle plus the skipped ones;
        // the per-minute split uses the cycle's position between the span's ends instead.
        let total = span.1.saturating_sub(first).max(1) as f64;
        for o in log
            .overruns
            .iter()
            .filter(|o| (span.0..=span.1).contains(&o.cycle))
        {
            let i = ((o.cycle - first) as f64 / total * minutes as f64) as usize;
            if let Some(slot) = ov.per_minute.get_mut(i.min(minutes.saturating_sub(1))) {
                *slot += 1;
            }
        }
    }
    let plan = &obs.plan;
    let recorder = recordings::account(
        &obs.recorders,
        plan.flush_interval_s + TAIL_SLACK_S,
        RECORDER_START_BOUND_S,
    );

    let after_warm: Vec<&probe::ProcSample> = obs.samples.iter().filter(|s| s.t_s >= plan.warmup_s).collect();
    let rss_start = obs.samples.first().map_or(0, |s| s.rss_kib);
    let rss_warm = after_warm.first().map_or(rss_start, |s| s.rss_kib);
    let rss_max = after_warm.iter().map(|s| s.rss_kib).max().unwrap_or(rss_warm);
    let rss_end = obs.samples.last().map_or(0, |s| s.rss_kib);
    let growth = rss_max.saturating_sub(rss_warm);
    let n = obs.samples.len().max(1) as f64;
    let load1_mean = obs.samples.iter().map(|s| s.load1).sum::<f64>() / n;
    let load1_max = obs.samples.iter().map(|s| s.load1).fold(0.0, f64::max);

    let mut goals = Vec::new();
    goals.push(goal(
        "daemon ran throughout and stopped cleanly",
        "alive for the whole load; exit 0 on SIGTERM",
        format!(
            "{}; {}",
            if obs.daemon_died {
                "died during the load"
            } else {
                "alive"
            },
            obs.daemon_exit
        ),
        !obs.daemon_died && obs.daemon_exit == "exit 0",
    ));
    goals.push(goal(
        "sequence gaps seen by the subscriber",
        "0",
        format!(
            "{} gaps, {} samples missing, of {} samples (the daemon itself dropped {} before publishing)",
            d.sequence.gaps, d.sequence.missing, d.sequence.samples, ov.state_drops
        ),
        d.sequence.missing == 0 && d.sequence.samples > 0,
    ));
    goals.push(goal(
        "sequence gaps inside the recorder's files",
        "0",
        format!(
            "{} missing in {} files",
            recorder.missing_inside_files,
            recorder.files.len()
        ),
        recorder.missing_inside_files == 0 && !recorder.files.is_empty(),
    ));
    let unexplained = recorder.boundaries.iter().filter(|b| !b.explained).count();
    let unreadable = recorder.files.iter().filter(|f| f.error.is_some()).count();
    let last_clean = recorder.files.last().is_some_and(|f| f.clean);
    goals.push(goal(
        "recorder files: every sample accounted for",
        format!(
            "every file readable, the last closed cleanly, each kill's loss within the unflushed tail (≤ {:.2} s) and the restart (≤ {RECORDER_START_BOUND_S} s), counts balance",
            plan.flush_interval_s + TAIL_SLACK_S
        ),
        format!(
            "{} files, {unreadable} unreadable, last clean: {last_clean}; {} samples + {} missing inside + {} missing at {} kills = span {} ({}); {unexplained} kills unexplained",
            recorder.files.len(),
            recorder.samples,
            recorder.missing_inside_files,
            recorder.missing_at_kills,
            recorder.boundaries.len(),
            recorder.span,
            if recorder.balanced { "balanced" } else { "NOT balanced" }
        ),
        unreadable == 0 && last_clean && unexplained == 0 && recorder.balanced,
    ));
    let stall_faults = faults.iter().filter(|f| f.attributed).count();
    let other_faults = faults.len() - stall_faults;
    goals.push(goal(
        "faults",
        format!(
            "0 (a fault within {ATTRIBUTION_WINDOW_CYCLES} cycles after an RT stall that left more than the {watchdog_ms} ms board watchdog between two commands is counted apart, as the stall's)"
        ),
        format!("{} faults: {other_faults} not after such a stall, {stall_faults} after one", faults.len()),
        other_faults == 0,
    ));
    goals.push(goal(
        "daemon state drops",
        "0",
        format!("{}", ov.state_drops),
        ov.state_drops == 0,
    ));
    goals.push(goal(
        "daemon RSS growth after the warm-up",
        format!("< {RSS_GROWTH_BOUND_KIB} KiB after {} s", plan.warmup_s),
        format!(
            "{growth} KiB ({rss_warm} -> max {rss_max} KiB; {rss_start} at the start, {rss_end} at the end)"
        ),
        growth < RSS_GROWTH_BOUND_KIB && !after_warm.is_empty(),
    ));
    let shm = diff_map(&obs.before.shm, &obs.after.shm);
    goals.push(goal(
        "/dev/shm files of the instance, before and after the clients",
        "unchanged (names and sizes)",
        format!(
            "{} files before, {} after: {shm}",
            obs.before.shm.len(),
            obs.after.shm.len()
        ),
        shm == "unchanged",
    ));
    let (gone, added) = probe::diff(&obs.before.root_files, &obs.after.root_files);
    goals.push(goal(
        "iceoryx2 root files (nodes, services), before and after the clients",
        "unchanged",
        format!(
            "{} before, {} after; added {added:?}, removed {gone:?}",
            obs.before.root_files.len(),
            obs.after.root_files.len()
        ),
        gone.is_empty() && added.is_empty(),
    ));
    let fds = diff_map(&obs.before.fds, &obs.after.fds);
    goals.push(goal(
        "daemon fds, before and after the clients",
        "unchanged",
        format!(
            "{} before, {} after: {fds}",
            obs.before.fd_count(),
            obs.after.fd_count()
        ),
        fds == "unchanged",
    ));
    // iceoryx2 keeps its domain's node-id counter (`…global_mgmt`) after the last node is gone, by
    // design; it is reported here and removed by the soak, the other files are judged.
    let left: Vec<&String> = obs.after_exit.shm.keys().collect();
    let judged: Vec<&&String> = left.iter().filter(|n| !n.ends_with(GLOBAL_MGMT_SUFFIX)).collect();
    goals.push(goal(
        "instance files left in /dev/shm after the daemon exited",
        format!("none besides iceoryx2's `…{GLOBAL_MGMT_SUFFIX}` node counter (kept by iceoryx2, reported)"),
        format!("{left:?}"),
        judged.is_empty(),
    ));
    let joint0_faults = faults.iter().filter(|f| f.joint == 0).count();
    let unexplained_failures: Vec<String> = obs
        .churn
        .failures
        .iter()
        .filter(|f| f.who != "planner")
        .map(|f| {
            format!(
                "{} at {:.1} s: {} {}",
                f.who,
                f.t_s,
                f.status,
                f.stderr.replace('\n', " / ")
            )
        })
        .collect();
    let planner_failures = obs.churn.failures.iter().filter(|f| f.who == "planner").count();
    goals.push(goal(
        "clients: every attach, restart and detach worked (no leaked slots)",
        "0 failures (a planner run may end early only after a fault on its joint)",
        format!(
            "{} failures of viewers/recorders {:?}; {planner_failures} planner runs failed ({joint0_faults} faults on its joint)",
            unexplained_failures.len(),
            unexplained_failures
        ),
        unexplained_failures.is_empty() && planner_failures <= joint0_faults,
    ));
    Summary {
        goals,
        faults,
        overruns: ov,
        recorder,
        rss_kib: [rss_start, rss_warm, rss_max, rss_end],
        load1_mean_max: (load1_mean, load1_max),
        watchdog_ms,
        log_records_lost: log.records_lost,
        log_faults: log
            .faults
            .iter()
            .filter(|f| (span.0..=span.1).contains(&f.cycle))
            .count(),
        log_errors: log.errors,
    }
}
