//! The soak's files: `soak.json` (every observation and the summary), `proc.csv` (the daemon's
//! `/proc` samples, one a second) and `soak.md` (the short summary a person reads). Formatting only.

use std::fmt::Write as _;
use std::path::Path;

use crate::report::Summary;
use crate::soak::Observed;

/// Write `soak.json` (observations and summary) and `soak.md` into `out`.
///
/// # Errors
/// Writing the files.
pub fn write(out: &Path, obs: &Observed, sum: &Summary) -> anyhow::Result<()> {
    let json = serde_json::json!({ "summary": sum, "observed": obs });
    std::fs::write(out.join("soak.json"), serde_json::to_string_pretty(&json)?)?;
    let mut csv = String::from("t_s,rss_kib,fds,threads,load1\n");
    for s in &obs.samples {
        let _ = writeln!(
            csv,
            "{:.1},{},{},{},{:.2}",
            s.t_s, s.rss_kib, s.fds, s.threads, s.load1
        );
    }
    std::fs::write(out.join("proc.csv"), csv)?;
    std::fs::write(out.join("soak.md"), markdown(obs, sum))?;
    Ok(())
}

/// The short markdown summary.
pub fn markdown(obs: &Observed, sum: &Summary) -> String {
    let p = &obs.plan;
    let mut m = String::new();
    let missed = sum.missed().count();
    let _ = writeln!(
        m,
        "# rtd-soak: {} s, {}\n",
        p.duration_s,
        if missed == 0 {
            "all goals met".to_string()
        } else {
            format!("{missed} goal(s) missed")
        }
    );
    let _ = writeln!(
        m,
        "Config `{}`, stress-ng --cpu {}, {} viewers, kills every ~{} s, seed {}. Load average (1 min) over the run: mean {:.2}, max {:.2}; at the start {:?}, at the end {:?}.\n",
        p.config.display(),
        p.stress_cpus,
        p.viewers,
        p.kill_every_s,
        p.seed,
        sum.load1_mean_max.0,
        sum.load1_mean_max.1,
        obs.loadavg.0,
        obs.loadavg.1
    );
    let _ = writeln!(m, "| goal | target | measured | met |\n|---|---|---|---|");
    for g in &sum.goals {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} |",
            g.name,
            g.target,
            g.measured.replace('|', "\\|"),
            if g.met { "yes" } else { "**no**" }
        );
    }
    let o = &sum.overruns;
    let _ = writeln!(
        m,
        "\nOverruns: {} in {} cycles ({} periods skipped), {} longer than the watchdog; wake-up lateness p50 {} µs, p99 {} µs, p99.9 {} µs, max {} µs.\n",
        o.count,
        o.cycles,
        o.skipped_periods,
        o.beyond_watchdog,
        o.lateness_ns[0] / 1000,
        o.lateness_ns[1] / 1000,
        o.lateness_ns[2] / 1000,
        o.lateness_ns[3] / 1000
    );
    let _ = writeln!(m, "| stall (late + busy) | overruns |\n|---|---:|");
    for (k, v) in &o.by_stall {
        let _ = writeln!(m, "| {} | {v} |", &k[3..]);
    }
    let _ = writeln!(m, "\nFaults: {}.", sum.faults.len());
    for f in &sum.faults {
        let stall = f.preceding.map_or("no overrun before it".into(), |s| {
            format!(
                "{} a {:.1} ms stall at cycle {}",
                if f.attributed {
                    "attributed to"
                } else {
                    "not attributed (shorter than the watchdog); after"
                },
                s.stall_ns() as f64 * 1e-6,
                s.cycle
            )
        });
        let _ = writeln!(m, "- {:.1} s, joint {}: {} ({stall})", f.t_s, f.joint, f.faults);
    }
    let c = &obs.churn;
    let _ = writeln!(
        m,
        "\nClients: {} viewer attaches, {} detaches, {} viewer kills, {} recorder kills; planner {} runs, {} setpoints ({:.0} Hz).\n",
        c.viewer_attaches,
        c.viewer_detaches,
        c.viewer_kills,
        c.recorder_kills,
        c.planner_runs,
        c.planner_setpoints,
        if c.planner_seconds > 0.0 {
            c.planner_setpoints as f64 / c.planner_seconds
        } else {
            0.0
        }
    );
    let _ = writeln!(
        m,
        "| file | ended by | clean | samples | seq | gaps inside | tail lost s | start delay s |\n|---|---|---|---:|---|---:|---:|---:|"
    );
    for f in &sum.recorder.files {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            f.file,
            f.ended_by,
            f.clean,
            f.samples,
            f.seq.map_or("-".into(), |(a, b)| format!("{a}..{b}")),
            f.missing,
            f.tail_lost_s.map_or("-".into(), |v| format!("{v:.3}")),
            f.start_delay_s.map_or("-".into(), |v| format!("{v:.3}")),
        );
    }
    let _ = writeln!(
        m,
        "\n| kill after | samples missing until the next file | unflushed tail s | kill to next first sample s | explained |\n|---|---:|---:|---:|---|"
    );
    for b in &sum.recorder.boundaries {
        let _ = writeln!(
            m,
            "| {} | {} | {:.3} | {:.3} | {} |",
            b.after, b.missing, b.tail_s, b.outage_s, b.explained
        );
    }
    let _ = writeln!(
        m,
        "\nRSS (KiB): start {}, after warm-up {}, max after {}, end {}.",
        sum.rss_kib[0], sum.rss_kib[1], sum.rss_kib[2], sum.rss_kib[3]
    );
    // Over time: about ten evenly spaced samples (all of them are in proc.csv).
    let step = (obs.samples.len() / 10).max(1);
    let points: Vec<String> = obs
        .samples
        .iter()
        .step_by(step)
        .chain(obs.samples.last())
        .map(|s| {
            format!(
                "{:.0} s: {} KiB, {} fds, load {:.1}",
                s.t_s, s.rss_kib, s.fds, s.load1
            )
        })
        .collect();
    let _ = writeln!(m, "\nOver time: {}.", points.join("; "));
    let per_minute: Vec<String> = sum.overruns.per_minute.iter().map(u64::to_string).collect();
    let _ = writeln!(m, "\nOverruns per minute: {}.", per_minute.join(" "));
    m
}
