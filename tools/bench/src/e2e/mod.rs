//! `rtd-bench e2e`: the real daemon's paths beside bare iceoryx2, in the same run, as ratios.
//!
//! Starts `rtd --sim` under a unique instance ([`daemon`]) and measures each path of [`PATHS`] on
//! both sides: [`state`] (cycle end → subscriber for 1, 4 and 16 subscribers, plus the eventfd
//! wake-up route), [`setpoint`] (a planner's setpoint → the cycle that applies it), [`command`]
//! (request → reply). Each row holds the bare baseline, the measured
//! sides and their ratios to the baseline per percentile; a side that could not run (the daemon
//! refusing a 16th subscriber, say) carries its error instead of figures and the run goes on.
//!
//! Adding a path is one function of type [`PathFn`] and one line in [`PATHS`].

pub mod applied;
mod command;
mod daemon;
mod setpoint;
mod state;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde::Serialize;

use crate::hist::{PERCENTILES, Samples, Summary, ratios};
use crate::rtenv::{Sched, SchedLabel};

pub use daemon::{Daemon, locate};

/// How long the daemon runs before the first measurement.
const SETTLE: Duration = Duration::from_millis(500);

/// Subscriber counts of the state path.
pub const SUBSCRIBERS: [usize; 3] = [1, 4, 16];

/// Rounds per row: the sides take turns, `duration / ROUNDS` each, and each side's rounds are pooled. On a
/// shared 2-CPU VM a row's ratio moved 0.5–2.1× between runs when each side ran once for the whole duration
/// (which CPU each thread landed on, what else ran that second); alternating spreads that over every side.
pub const ROUNDS: u32 = 5;

/// What a path measures with.
#[derive(Debug)]
pub struct Ctx<'a> {
    /// The running daemon.
    pub daemon: &'a Daemon,
    /// The RT thread's scheduling (the daemon's priority).
    pub rt: Sched,
    /// The control period.
    pub period: Duration,
    /// How long each side of each row runs.
    pub duration: Duration,
}

/// One path: its rows, measured.
pub type PathFn = fn(&Ctx<'_>) -> Vec<Row>;

/// The paths, in report order.
pub const PATHS: &[(&str, PathFn)] = &[
    ("state", state_rows),
    ("setpoint", setpoint_rows),
    ("command", command_rows),
];

/// A measured side's raw result.
#[derive(Debug)]
pub struct SideResult {
    /// Latencies, ns.
    pub lat: Samples,
    /// Messages lost (sequence gaps, requests without a reply).
    pub lost: u64,
    /// What the side's publishing (or client) thread got from the kernel.
    pub sched: Option<SchedLabel>,
}

/// One side of a row.
#[derive(Clone, Debug, Serialize)]
pub struct Side {
    /// Which side.
    pub name: String,
    /// Its latency, ns; `None` if it failed.
    pub latency: Option<Summary>,
    /// Messages lost.
    pub lost: u64,
    /// The scheduling its own thread got, if it has one.
    pub sched: Option<String>,
    /// Why it has no figures.
    pub error: Option<String>,
}

impl Side {
    /// A side from its rounds, pooled: every latency, the losses summed; the first error, if any, makes the
    /// side's figures void (a round that failed is not silently left out).
    #[must_use]
    pub fn pooled(name: &str, rounds: Vec<anyhow::Result<SideResult>>) -> Self {
        let mut pooled: Option<SideResult> = None;
        for r in rounds {
            match r {
                Err(e) => return Self::from_result(name, Err(e)),
                Ok(r) => match &mut pooled {
                    None => pooled = Some(r),
                    Some(p) => {
                        p.lat.extend(&r.lat);
                        p.lost += r.lost;
                        p.sched = r.sched.or(p.sched.take());
                    }
                },
            }
        }
        Self::from_result(name, pooled.ok_or_else(|| anyhow::anyhow!("no round ran")))
    }

    /// A side from its result.
    #[must_use]
    pub fn from_result(name: &str, r: anyhow::Result<SideResult>) -> Self {
        match r {
            Ok(r) if r.lat.is_empty() => Self {
                name: name.to_owned(),
                latency: None,
                lost: r.lost,
                sched: r.sched.map(|s| s.short()),
                error: Some("no sample received".to_owned()),
            },
            Ok(r) => Self {
                name: name.to_owned(),
                latency: Some(Summary::from_samples(r.lat.as_slice())),
                lost: r.lost,
                sched: r.sched.map(|s| s.short()),
                error: None,
            },
            Err(e) => Self {
                name: name.to_owned(),
                latency: None,
                lost: 0,
                sched: None,
                error: Some(format!("{e:#}")),
            },
        }
    }
}

/// A measured side beside the baseline.
#[derive(Clone, Debug, Serialize)]
pub struct Compared {
    /// The side.
    #[serde(flatten)]
    pub side: Side,
    /// Its percentiles divided by the baseline's (`p50`, `p90`, `p99`, `p99.9`, `max`); empty when
    /// either has no figures.
    pub ratios: Vec<(String, Option<f64>)>,
}

/// One row: a path (and subscriber count), its bare baseline and the measured sides.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The path.
    pub path: String,
    /// Subscribers, for the state path.
    pub subscribers: Option<usize>,
    /// Bare iceoryx2, the baseline.
    pub baseline: Side,
    /// The daemon (first) and other routes.
    pub measured: Vec<Compared>,
}

impl Row {
    fn new(path: &str, subscribers: Option<usize>, baseline: Side, measured: Vec<Side>) -> Self {
        let measured = measured
            .into_iter()
            .map(|side| {
                let ratios = match (&side.latency, &baseline.latency) {
                    (Some(a), Some(b)) => ratios(a, b).into_iter().map(|(p, r)| (p.to_owned(), r)).collect(),
                    _ => Vec::new(),
                };
                Compared { side, ratios }
            })
            .collect();
        Self {
            path: path.to_owned(),
            subscribers,
            baseline,
            measured,
        }
    }
}

impl Ctx<'_> {
    /// How long each round of a side runs.
    fn round(&self) -> Duration {
        self.duration / ROUNDS
    }
}

/// Runs `sides` in turn, [`ROUNDS`] times, and pools each side's rounds.
fn alternated(sides: &[(&str, &dyn Fn() -> anyhow::Result<SideResult>)]) -> Vec<Side> {
    let mut rounds: Vec<Vec<anyhow::Result<SideResult>>> = sides.iter().map(|_| Vec::new()).collect();
    for _ in 0..ROUNDS {
        for ((_, run), acc) in sides.iter().zip(&mut rounds) {
            acc.push(run());
        }
    }
    sides
        .iter()
        .zip(rounds)
        .map(|((name, _), r)| Side::pooled(name, r))
        .collect()
}

fn state_rows(c: &Ctx<'_>) -> Vec<Row> {
    SUBSCRIBERS
        .iter()
        .map(|&n| {
            eprintln!("rtd-bench: e2e state, {n} subscriber(s), {ROUNDS} alternated rounds…");
            let t = c.round();
            let mut sides = alternated(&[
                (state::BARE, &|| state::bare(&c.rt, c.period, t, n)),
                (state::DAEMON, &|| {
                    state::daemon(&c.daemon.config, &c.rt, c.period, t, n)
                }),
                (state::EVENTFD, &|| state::eventfd(&c.rt, c.period, t, n)),
            ])
            .into_iter();
            let bare = sides.next().expect("three sides");
            Row::new("cycle end → subscriber", Some(n), bare, sides.collect())
        })
        .collect()
}

fn setpoint_rows(c: &Ctx<'_>) -> Vec<Row> {
    eprintln!("rtd-bench: e2e setpoint, {ROUNDS} alternated rounds…");
    let t = c.round();
    let mut sides = alternated(&[
        (setpoint::BARE, &|| setpoint::bare(&c.rt, c.period, t)),
        (setpoint::DAEMON, &|| setpoint::daemon(c.daemon, &c.rt, t)),
    ])
    .into_iter();
    let bare = sides.next().expect("two sides");
    vec![Row::new(
        "planner setpoint → applying cycle",
        None,
        bare,
        sides.collect(),
    )]
}

fn command_rows(c: &Ctx<'_>) -> Vec<Row> {
    eprintln!("rtd-bench: e2e command, {ROUNDS} alternated rounds…");
    let t = c.round();
    let mut sides = alternated(&[
        (command::BARE, &|| command::bare(&c.rt, c.period, t)),
        (command::DAEMON, &|| {
            command::daemon(&c.daemon.config, &c.rt, c.period, t)
        }),
    ])
    .into_iter();
    let bare = sides.next().expect("two sides");
    vec![Row::new("command request → reply", None, bare, sides.collect())]
}

/// The e2e measurement's result.
#[derive(Clone, Debug, Serialize)]
pub struct E2eReport {
    /// The daemon binary.
    pub rtd: PathBuf,
    /// Its instance.
    pub instance: String,
    /// Period, ns.
    pub period_ns: u64,
    /// Seconds each side of each row ran.
    pub duration_s: f64,
    /// The rows, path by path.
    pub rows: Vec<Row>,
}

/// Starts the daemon and measures every path of [`PATHS`].
///
/// # Errors
/// The daemon could not be found or started (a side that fails is reported in its row instead).
pub fn measure(
    rtd: Option<&std::path::Path>,
    rt: &Sched,
    period: Duration,
    duration: Duration,
) -> anyhow::Result<E2eReport> {
    let rtd = locate(rtd)?;
    let instance = format!("bench-e2e-{}", std::process::id());
    eprintln!(
        "rtd-bench: e2e: starting {} --sim --instance {instance}…",
        rtd.display()
    );
    // The setpoint path homes the joint: its state file goes to a directory of the run's own.
    let dir = std::env::temp_dir().join(format!("rtd-bench-{instance}"));
    std::fs::create_dir_all(&dir)?;
    let state_file = dir.join("homing.toml");
    let daemon = Daemon::start_with(
        &rtd,
        &instance,
        &["--state-file".as_ref(), state_file.as_os_str()],
    );
    let daemon = match daemon {
        Ok(d) => d,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(e);
        }
    };
    // Let its first cycles (page faults, connection set-up, the recorder of nothing) pass unmeasured.
    std::thread::sleep(SETTLE);
    let ctx = Ctx {
        daemon: &daemon,
        rt: rt.clone(),
        period,
        duration,
    };
    let rows = PATHS.iter().flat_map(|(_, f)| f(&ctx)).collect();
    drop(daemon);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(E2eReport {
        rtd,
        instance,
        period_ns: u64::try_from(period.as_nanos())?,
        duration_s: duration.as_secs_f64(),
        rows,
    })
}

/// Sets the flag when dropped: "this side is done", on every path out of a thread.
pub(crate) struct SetOnDrop(pub(crate) Arc<AtomicBool>);

impl Drop for SetOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1000.0)
}

/// The markdown (text) table of an e2e report.
pub fn markdown(o: &mut String, r: &E2eReport) {
    let _ = writeln!(
        o,
        "## End to end: the daemon's paths beside bare iceoryx2\n\n`{} --sim --instance {}`, period {} µs, {} s per side and row in {ROUNDS} \
         alternated rounds (the sides take turns, each side's rounds pooled). Ratio = side / bare iceoryx2 at the \
         same percentile, same run.\n",
        r.rtd.display(),
        r.instance,
        r.period_ns / 1000,
        r.duration_s
    );
    let _ = write!(o, "| path | N | side |");
    for p in PERCENTILES.iter().filter(|p| **p != "p99.9") {
        let _ = write!(o, " {p} µs |");
    }
    let _ = writeln!(
        o,
        " count | lost | ratio p50 | ratio p90 | ratio p99 | ratio max |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let line = |o: &mut String, path: &str, n: &str, side: &Side, ratios: &[(String, Option<f64>)]| {
        let _ = write!(o, "| {path} | {n} | {} |", side.name);
        match &side.latency {
            Some(s) => {
                for v in [s.p50_ns, s.p90_ns, s.p99_ns, s.max_ns] {
                    let _ = write!(o, " {} |", us(v));
                }
                let _ = write!(o, " {} | {} |", s.count, side.lost);
            }
            None => {
                let _ = write!(
                    o,
                    " {} | | | | | |",
                    side.error.as_deref().unwrap_or("no figures")
                );
            }
        }
        for p in ["p50", "p90", "p99", "max"] {
            let v = ratios.iter().find(|(q, _)| q == p).and_then(|(_, r)| *r);
            let _ = write!(
                o,
                " {} |",
                v.map_or_else(|| "–".to_owned(), |x| format!("**{x:.2}×**"))
            );
        }
        o.push('\n');
    };
    for row in &r.rows {
        let n = row.subscribers.map_or_else(String::new, |n| n.to_string());
        line(o, &row.path, &n, &row.baseline, &[]);
        for m in &row.measured {
            line(o, "", "", &m.side, &m.ratios);
        }
    }
    o.push('\n');
}
