//! rtd-bench: the latency benchmark harness of rtd (issue 6). See the library docs and
//! `docs/benchmarks.md`.
//!
//! `rtd-bench [OPTIONS] <cost|wakeup|ipc|reaction|load|all|e2e|topside>`: runs the measurement(s), prints the
//! markdown report (or JSON with `--json`) on stdout, writes the markdown to `--report FILE` and the
//! histograms as PNG to `--plot DIR` if given.

use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use rtd_bench::report::{Report, RunSettings};
use rtd_bench::rtenv::Sched;
use rtd_bench::{cost, ipc, machine, reaction, wakeup};
use rtd_ipc_types::{JointState, StateSample};

/// Which measurement to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Which {
    /// Cost of Engine::cycle vs joints (1..64) on a replay bus, as a fraction of the period.
    Cost,
    /// Wake-up latency of rtd's periodic loop vs cyclictest (same priority, period, affinity).
    Wakeup,
    /// IPC latency: iceoryx2 (1, 4, 16 subscribers) vs Unix datagram vs UDP loopback.
    Ipc,
    /// Reaction: frames available -> command written, loopback vs CAN-over-UDP, 1/6/32 joints.
    Reaction,
    /// Wake-up latency under stress-ng load, SCHED_OTHER vs SCHED_FIFO.
    Load,
    /// All of the above (not e2e).
    All,
    /// End to end: the real daemon (`rtd --sim`) beside bare iceoryx2: cycle end -> subscriber
    /// (1/4/16, and the eventfd wake-up route), command request -> reply.
    E2e,
    /// Topside: rtd-bridge (Zenoh) beside a plain UDP relay, state vehicle -> topside and setpoint
    /// topside -> applying cycle, over loopback and between two network namespaces (root).
    Topside,
    /// The topside peer of `topside` (internal: its plan as JSON on stdin, its result on stdout).
    #[value(hide = true)]
    TopsidePeer,
}

/// The rtd latency benchmark harness.
#[derive(Debug, Parser)]
#[command(name = "rtd-bench", version, about)]
struct Cli {
    /// Measurement to run.
    which: Which,
    /// Seconds per measurement (cost: simulated seconds of cycles).
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Control period, µs.
    #[arg(long, default_value_t = 1000)]
    period: u64,
    /// SCHED_FIFO priority of the measured threads (1..=99).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: u8,
    /// CPU to pin the measured threads (and cyclictest) to.
    #[arg(long)]
    cpu: Option<usize>,
    /// Print JSON instead of markdown on stdout.
    #[arg(long)]
    json: bool,
    /// Also write the markdown report to this file.
    #[arg(long)]
    report: Option<std::path::PathBuf>,
    /// The rtd binary for `e2e` (default: the one beside rtd-bench).
    #[arg(long, value_name = "PATH")]
    rtd: Option<std::path::PathBuf>,
    /// Also render the histograms as PNG files into this directory (created if missing).
    #[arg(long, value_name = "DIR")]
    plot: Option<std::path::PathBuf>,
}

fn main() -> ExitCode {
    let cli: Cli = rtd_cli_support::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if rtd_cli_support::closed_stdout(e.as_ref()) => {
            ExitCode::from(rtd_cli_support::CLOSED_STDOUT_EXIT)
        }
        Err(e) => {
            rtd_cli_support::report_error("rtd-bench", e.as_ref());
            ExitCode::FAILURE
        }
    }
}

/// Why `topside` is refused by a build without its feature, and the fix.
#[cfg(not(feature = "topside"))]
const WITHOUT_TOPSIDE: &str = "this rtd-bench was built without its `topside` feature (Zenoh); \
     rebuild with `cargo build --release -p rtd-bench` (the feature is on by default)";

/// Runs the measurements `cli` asks for and prints the report.
fn run(cli: &Cli) -> anyhow::Result<()> {
    if cli.which == Which::TopsidePeer {
        #[cfg(feature = "topside")]
        return rtd_bench::topside::peer::serve_stdin();
        #[cfg(not(feature = "topside"))]
        anyhow::bail!("{WITHOUT_TOPSIDE}");
    }
    if !(cli.duration.is_finite() && cli.duration > 0.0) || cli.period == 0 {
        anyhow::bail!("--duration and --period must be positive");
    }
    let duration = Duration::from_secs_f64(cli.duration);
    let period = Duration::from_micros(cli.period);
    let machine = machine::describe();
    if !machine.can_fifo {
        rtd_cli_support::errln!(
            "rtd-bench: no root or CAP_SYS_NICE: SCHED_FIFO will be refused; runs are SCHED_OTHER and labelled so"
        );
    }
    let sched = Sched {
        fifo_priority: Some(cli.priority),
        cpu: cli.cpu,
        lock_memory: true,
    };
    let mut report = Report {
        schema: 1,
        machine,
        settings: RunSettings {
            command: std::env::args().collect::<Vec<_>>().join(" "),
            duration_s: cli.duration,
            period_ns: u64::try_from(period.as_nanos())?,
            priority: cli.priority,
            cpu: cli.cpu,
        },
        cost: None,
        wakeup: None,
        ipc: Vec::new(),
        reaction: None,
        load: None,
        e2e: None,
        #[cfg(feature = "topside")]
        topside: None,
        errors: Vec::new(),
    };
    let all = cli.which == Which::All;
    let want = |w: Which| all || cli.which == w;
    let mut fail = |what: &str, e: anyhow::Error| {
        rtd_cli_support::errln!("rtd-bench: {what}: {e:#}");
        report.errors.push(format!("{what}: {e:#}"));
    };
    if want(Which::Cost) {
        rtd_cli_support::errln!("rtd-bench: cost per cycle…");
        // The cost loop runs pinned and at the RT priority too, so it is not preempted by the desktop.
        let sched2 = Sched {
            lock_memory: false,
            ..sched.clone()
        };
        match rtd_bench::rtenv::run_on(&sched2, move || cost::measure(period, duration)) {
            Ok((_, Ok(c))) => report.cost = Some(c),
            Ok((_, Err(e))) | Err(e) => fail("cost", e),
        }
    }
    if want(Which::Wakeup) {
        rtd_cli_support::errln!("rtd-bench: wake-up vs cyclictest…");
        match wakeup::versus_cyclictest(&sched, period, duration, 2) {
            Ok(w) => report.wakeup = Some(w),
            Err(e) => fail("wakeup", e),
        }
    }
    if want(Which::Ipc) {
        rtd_cli_support::errln!("rtd-bench: IPC…");
        for r in [
            ipc::measure::<JointState>(&sched, period, duration / 2),
            ipc::measure::<StateSample>(&sched, period, duration / 2),
        ] {
            match r {
                Ok(i) => report.ipc.push(i),
                Err(e) => fail("ipc", e),
            }
        }
    }
    if want(Which::Reaction) {
        rtd_cli_support::errln!("rtd-bench: reaction…");
        match reaction::measure(&sched, period, duration) {
            Ok(r) => report.reaction = Some(r),
            Err(e) => fail("reaction", e),
        }
    }
    if want(Which::Load) {
        rtd_cli_support::errln!("rtd-bench: under load…");
        match wakeup::under_load(&sched, period, duration, 2) {
            Ok(l) => report.load = Some(l),
            Err(e) => fail("load", e),
        }
    }
    if cli.which == Which::E2e {
        eprintln!("rtd-bench: end to end…");
        match rtd_bench::e2e::measure(cli.rtd.as_deref(), &sched, period, duration) {
            Ok(e) => report.e2e = Some(e),
            Err(e) => fail("e2e", e),
        }
    }
    if cli.which == Which::Topside {
        rtd_cli_support::errln!("rtd-bench: topside…");
        #[cfg(feature = "topside")]
        match rtd_bench::topside::measure(cli.rtd.as_deref(), duration) {
            Ok(t) => report.topside = Some(t),
            Err(e) => fail("topside", e),
        }
        #[cfg(not(feature = "topside"))]
        fail("topside", anyhow::anyhow!("{WITHOUT_TOPSIDE}"));
    }
    if let Some(dir) = &cli.plot {
        match rtd_bench::plot::render(&report, dir) {
            Ok(files) => {
                for f in files {
                    rtd_cli_support::errln!("rtd-bench: wrote {}", f.display());
                }
            }
            Err(e) => {
                rtd_cli_support::errln!("rtd-bench: plot: {e}");
                report.errors.push(format!("plot: {e}"));
            }
        }
    }
    let md = report.markdown();
    if let Some(path) = &cli.report {
        std::fs::write(path, &md)?;
    }
    if cli.json {
        rtd_cli_support::outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        rtd_cli_support::out!("{md}")?;
    }
    if report.errors.is_empty() {
        Ok(())
    } else {
        anyhow::bail!("{} measurement(s) failed", report.errors.len())
    }
}
