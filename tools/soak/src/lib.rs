//! `rtd-soak`: the endurance run of issue 14 as one command. `rtd-soak run --duration 3600 --out DIR`
//! starts a daemon on a six-joint 1 kHz simulated configuration under `stress-ng` on every CPU,
//! keeps five joints in continuous moves and streams a trajectory to the sixth, runs the recorder,
//! attaches and detaches viewers at random, SIGKILLs and restarts the recorder and a viewer every
//! few minutes, samples `/proc`, then checks the goals (sequence gaps, faults, RSS growth, `/dev/shm`
//! files and fds unchanged, every recorded sample accounted for), writes `soak.json` and `soak.md`
//! into DIR and exits 1 if a goal was missed, naming it and by how much.
//!
//! It is its own crate rather than an `rtd-bench` subcommand: rtd-bench measures latencies and costs
//! against baselines, in-process and short; the soak orchestrates the shipped binaries as separate
//! processes for an hour and judges pass/fail goals. Different inputs, outputs and reasons to change.
//!
//! Modules: [`soak`] runs it, [`driver`] is the in-process client, [`children`] the processes,
//! [`probe`] the `/proc` and file listings, [`daemon_log`] the daemon's overrun and fault log,
//! [`recordings`] the recorder's files, [`report`] the goals and the summary, [`output`] the files.

pub mod children;
pub mod daemon_log;
pub mod driver;
pub mod output;
pub mod probe;
pub mod recordings;
pub mod report;
pub mod soak;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::{Parser, Subcommand};

/// rtd-soak: run rtd for a long time under load and client churn, and check that nothing leaks,
/// nothing is lost and nothing faults.
#[derive(Debug, Parser)]
#[command(name = "rtd-soak", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the soak and check its goals (exit 0: all met; 1: a goal missed; 2: usage or setup).
    Run(RunArgs),
    /// Judge a finished run's directory again (its soak.json and rtd.log) with this build's rules;
    /// the first judgement is kept as soak-run.json / soak-run.md.
    Analyze {
        /// The run's --out directory.
        dir: PathBuf,
    },
}

/// `rtd-soak run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Length of the loaded phase, s.
    #[arg(long, default_value_t = 3600.0)]
    pub duration: f64,
    /// Output directory (new or empty): soak.json, soak.md, proc.csv, rtd.log, recorder/.
    #[arg(long)]
    pub out: PathBuf,
    /// Daemon configuration (default: tools/log/bench/six-joint-1khz.toml of this checkout).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Directory of rtd, rtd-log, jog and examples/planner (default: this program's directory).
    #[arg(long)]
    pub bin: Option<PathBuf>,
    /// Viewers (`jog watch`) attached and detached at random.
    #[arg(long, default_value_t = 4)]
    pub viewers: usize,
    /// Mean interval of the recorder's and a viewer's SIGKILL, s.
    #[arg(long, default_value_t = 180.0)]
    pub kill_every: f64,
    /// RSS growth counts after this, s.
    #[arg(long, default_value_t = 60.0)]
    pub warmup: f64,
    /// stress-ng --cpu N (default: the number of CPUs; 0: no load).
    #[arg(long)]
    pub stress_cpus: Option<u32>,
    /// Seed of the random schedule.
    #[arg(long, default_value_t = 14)]
    pub seed: u64,
    /// The recorder's --flush-interval, s.
    #[arg(long, default_value_t = 1.0)]
    pub flush_interval: f64,
    /// A goal (its name, or the start of it) that is judged and reported as a known miss without failing
    /// the run; repeatable. For CI on a shared VM, where the daemon's known real-time misses (state drops
    /// when its ordinary-priority IPC thread starves, faults after stalls) are issue 12's to fix: they stay
    /// visible in the output and in soak.json, and every other goal still fails the run.
    #[arg(long = "known-miss", value_name = "GOAL")]
    pub known_miss: Vec<String>,
}

const DEFAULT_CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../log/bench/six-joint-1khz.toml");

/// The configuration's timing: the smallest `watchdog_ms` of its joints (the board's command
/// watchdog), ms, and `period_us` as ns.
///
/// # Errors
/// Unreadable or not TOML, no `period_us`, or no joint with a `watchdog_ms`.
pub fn timing(config: &Path) -> anyhow::Result<(f64, u64)> {
    let text =
        std::fs::read_to_string(config).with_context(|| format!("cannot read {}", config.display()))?;
    let v: toml::Value =
        toml::from_str(&text).with_context(|| format!("{} is not TOML", config.display()))?;
    let number = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    let watchdog = v
        .get("joint")
        .and_then(|j| j.as_array())
        .into_iter()
        .flatten()
        .filter_map(|j| j.get("watchdog_ms").and_then(number))
        .reduce(f64::min)
        .with_context(|| format!("{}: no [[joint]] with watchdog_ms", config.display()))?;
    let period_us = v
        .get("period_us")
        .and_then(number)
        .with_context(|| format!("{}: no period_us", config.display()))?;
    Ok((watchdog, (period_us * 1e3) as u64))
}

/// Judge `obs` (the daemon's log is `out/rtd.log`), write the files, print the summary; exit 1 if a
/// goal was missed.
fn judge(out: &Path, obs: &soak::Observed, known_miss: &[String]) -> anyhow::Result<ExitCode> {
    let (watchdog, period_ns) = timing(&obs.plan.config)?;
    let log = std::fs::read_to_string(out.join("rtd.log")).unwrap_or_default();
    let sum = report::summarize(obs, &log, watchdog, period_ns);
    output::write(out, obs, &sum)?;
    print!("{}", output::markdown(obs, &sum));
    let (known, missed): (Vec<_>, Vec<_>) = sum
        .missed()
        .partition(|g| known_miss.iter().any(|k| g.name.starts_with(k.as_str())));
    for g in &known {
        rtd_cli_support::errln!(
            "rtd-soak: KNOWN MISS (--known-miss) {}: wanted {}, measured {}",
            g.name,
            g.target,
            g.measured
        );
    }
    if missed.is_empty() {
        rtd_cli_support::errln!(
            "rtd-soak: all {} goals met ({})",
            sum.goals.len(),
            out.join("soak.md").display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        for g in &missed {
            rtd_cli_support::errln!(
                "rtd-soak: MISSED {}: wanted {}, measured {}",
                g.name,
                g.target,
                g.measured
            );
        }
        Ok(ExitCode::FAILURE)
    }
}

/// `rtd-soak analyze DIR`.
fn analyze(dir: &Path) -> anyhow::Result<ExitCode> {
    let path = dir.join("soak.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let mut obs: soak::Observed = serde_json::from_value(v["observed"].clone())
        .with_context(|| format!("{}: no run's observations", path.display()))?;
    if obs.driver.stats.is_none() {
        // A run from before the statistics were kept with the observations: its summary has them.
        obs.driver.stats = serde_json::from_value(v["summary"]["overruns"].clone()).ok();
    }
    for (from, to) in [("soak.json", "soak-run.json"), ("soak.md", "soak-run.md")] {
        if !dir.join(to).exists() {
            std::fs::copy(dir.join(from), dir.join(to))?;
        }
    }
    judge(dir, &obs, &[])
}

/// Run the command line.
///
/// # Errors
/// Setup failures (exit 2 in `main`).
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let a = match cli.command {
        Command::Run(a) => a,
        Command::Analyze { dir } => return analyze(&dir),
    };
    let exe_dir = std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let config = std::path::absolute(a.config.unwrap_or_else(|| PathBuf::from(DEFAULT_CONFIG)))?;
    let out = std::path::absolute(&a.out)?;
    let plan = soak::Plan {
        duration_s: a.duration,
        out: out.clone(),
        config: config.clone(),
        bin: std::path::absolute(a.bin.unwrap_or(exe_dir))?,
        viewers: a.viewers,
        kill_every_s: a.kill_every,
        warmup_s: a.warmup,
        stress_cpus: a
            .stress_cpus
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get() as u32)),
        seed: a.seed,
        instance: format!("soak{}", std::process::id()),
        flush_interval_s: a.flush_interval,
    };
    timing(&config)?;
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let i = Arc::clone(&interrupted);
        ctrlc::set_handler(move || i.store(true, Ordering::SeqCst)).context("Ctrl-C handler")?;
    }
    rtd_cli_support::errln!(
        "rtd-soak: {} s into {} (instance {})",
        plan.duration_s,
        out.display(),
        plan.instance
    );
    let obs = soak::run(&plan, &interrupted)?;
    if interrupted.load(Ordering::SeqCst) {
        let _ = judge(&out, &obs, &a.known_miss)?;
        rtd_cli_support::errln!("rtd-soak: interrupted before the end");
        return Ok(ExitCode::FAILURE);
    }
    judge(&out, &obs, &a.known_miss)
}
