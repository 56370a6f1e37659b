//! rtd-log: the rtd daemon's state recorder, as a library so its pieces are tested without a daemon.
//!
//! `rtd-log record` subscribes to the daemon's state (every control cycle) and statistics over
//! `rtd_ipc::Viewer` (no command port) and writes every sample to MCAP ([`writer`], [`record`]); `info`, `export` (CSV)
//! and `plot` (PNG) read recordings back ([`reader`], [`export`], [`plot`]). The on-disk format is
//! [`schema`]: CDR messages with `ros2msg` schemas, which Foxglove opens, in LZ4 chunks. Sequence gaps
//! (lost samples) are counted by [`gap`] on what reaches the file.
//!
//! Exit codes: [`EXIT_OK`] done, [`EXIT_FAILED`] failed (no daemon, unreadable or foreign file,
//! write error, the daemon went silent), [`EXIT_USAGE`] usage (clap's errors, an unknown joint).
//!
//! What it deliberately does not do: send commands to the daemon (that is `jog`), talk to CAN, or
//! manage disk space (rotation makes numbered files; deleting old ones is the operator's job).

#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod cdr;
pub mod checked;
pub mod cli;
pub mod export;
pub mod gap;
pub mod plot;
pub mod reader;
pub mod record;
pub mod schema;
pub mod source;
pub mod stats_schema;
pub mod writer;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use rtd_cli_support::{StdoutError, escape, outln};
use rtd_ipc::IpcConfig;
use serde_json::json;

use crate::cli::{Cli, LogCommand, RecordArgs};
use crate::reader::{FileInfo, Recording};
use crate::record::{RecordOptions, RecordReport, StopReason};
use crate::writer::Rotation;

/// Done.
pub const EXIT_OK: u8 = rtd_cli_support::EXIT_OK;
/// Failed: no daemon, unreadable or foreign file, write error, daemon went silent.
pub const EXIT_FAILED: u8 = rtd_cli_support::EXIT_FAILED;
/// Bad command line (including a joint the recording does not have).
pub const EXIT_USAGE: u8 = rtd_cli_support::EXIT_USAGE;

/// A usage error found after parsing (e.g. an unknown joint): exit code [`EXIT_USAGE`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Run one parsed command line.
///
/// # Errors
/// Anything that kept the command from finishing; map it to an exit code with [`exit_code`].
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        LogCommand::Record(args) => record_command(args, cli.json),
        LogCommand::Info { file } => info_command(file, cli.json),
        LogCommand::Export { file, out } => export_command(file, out.as_deref(), cli.json),
        LogCommand::Plot { file, out, joint } => {
            plot_command(file, out.as_deref(), joint.as_deref(), cli.json)
        }
    }
}

/// [`EXIT_USAGE`] for a [`UsageError`], else [`EXIT_FAILED`].
pub fn exit_code(e: &anyhow::Error) -> ExitCode {
    if e.downcast_ref::<UsageError>().is_some() {
        ExitCode::from(EXIT_USAGE)
    } else {
        ExitCode::from(EXIT_FAILED)
    }
}

/// Print an error: `rtd-log: <message>` on stderr, and with `json` also `{"error": …}` on stdout; the
/// message's control characters (from a file name or a recording's strings) escaped. A closed standard
/// output is not reported: the caller ends quietly ([`rtd_cli_support::closed_stdout`]).
pub fn report_error(e: &anyhow::Error, json: bool) {
    let message = rtd_cli_support::error_message(e.as_ref());
    rtd_cli_support::errln!("rtd-log: {message}");
    if json {
        // Nothing more can be said if stdout fails too: stderr has the message.
        let _ = outln!("{}", json!({ "error": message }));
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

fn record_command(args: &RecordArgs, json_out: bool) -> anyhow::Result<ExitCode> {
    let config = IpcConfig::new(&args.instance)?;
    ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))
        .context("installing the SIGINT/SIGTERM handler")?;
    let opts = RecordOptions {
        out: args.out.clone(),
        duration: args.duration,
        rotation: Rotation {
            // MB are 10^6 bytes; the value is finite and positive (checked by the parser).
            max_bytes: args.rotate_size.map(|mb| (mb * 1e6).ceil() as u64),
            max_span_ns: args
                .rotate_time
                .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)),
        },
        flush_interval: args.flush_interval,
        timeout: args.timeout,
        idle_timeout: args.idle_timeout,
        priority: (args.priority > 0).then_some(args.priority),
        remote: args.remote.clone().map(|endpoint| source::RemoteSource {
            endpoint,
            zenoh_config: args.zenoh_config.clone(),
        }),
    };
    let report = record::record(&config, &opts, &STOP)?;
    if let Some(e) = &report.priority_error {
        rtd_cli_support::errln!(
            "rtd-log: SCHED_FIFO {} refused ({e}): recorded at ordinary priority, so a loaded machine may \
             cost samples (give the process CAP_SYS_NICE or RLIMIT_RTPRIO >= {0}, or pass --priority 0)",
            args.priority
        );
    }
    // The recording is on disk either way: a closed stdout does not change the outcome.
    if let Err(e) = print_record_report(&report, json_out)
        && !e.is_closed()
    {
        return Err(e.into());
    }
    if report.reason == StopReason::DaemonSilent {
        rtd_cli_support::errln!(
            "rtd-log: no state sample within the idle timeout: the daemon stopped or hangs (the file is closed)"
        );
    }
    Ok(ExitCode::from(if report.reason == StopReason::DaemonSilent {
        EXIT_FAILED
    } else {
        EXIT_OK
    }))
}

fn print_record_report(r: &RecordReport, json_out: bool) -> Result<(), StdoutError> {
    if json_out {
        let files: Vec<_> = r
            .files
            .iter()
            .map(|f| json!({ "path": f.path, "bytes": f.bytes, "samples": f.states.samples, "stats_samples": f.stats }))
            .collect();
        outln!(
            "{}",
            json!({
                "files": files,
                "samples": r.states.samples,
                "stats_samples": r.stats,
                "missing_samples": r.states.missing,
                "gaps": r.states.gaps,
                "restarts": r.states.restarts,
                "first_seq": r.states.first,
                "last_seq": r.states.last(),
                "bytes": r.bytes,
                "elapsed_s": r.elapsed_s,
                "mb_per_min": r.mb_per_min(),
                "daemon_state_drops": r.daemon_state_drops,
                "stop_reason": r.reason.as_str(),
                "priority": r.priority,
                "priority_error": r.priority_error,
            })
        )?;
        return Ok(());
    }
    for f in &r.files {
        outln!(
            "{}: {} samples, {} bytes",
            f.path.display(),
            f.states.samples,
            f.bytes
        )?;
    }
    outln!(
        "recorded {} samples and {} statistics in {:.1} s ({} file(s), {:.2} MB, {:.2} MB/min); \
         gaps: {} ({} samples missing); stopped by {}",
        r.states.samples,
        r.stats,
        r.elapsed_s,
        r.files.len(),
        r.bytes as f64 / 1e6,
        r.mb_per_min(),
        r.states.gaps,
        r.states.missing,
        r.reason.as_str()
    )?;
    Ok(())
}

fn open(file: &Path) -> anyhow::Result<(Recording, FileInfo)> {
    let rec = Recording::open(file)?;
    let info = rec.info()?;
    Ok((rec, info))
}

fn info_json(i: &FileInfo) -> serde_json::Value {
    json!({
        "path": i.path,
        "bytes": i.bytes,
        "clean": i.clean,
        "tail_error": i.tail_error,
        "duration_s": i.duration_s(),
        "samples": i.states.samples,
        "stats_samples": i.stats,
        "first_seq": i.states.first,
        "last_seq": i.states.last(),
        "missing_samples": i.states.missing,
        "gaps": i.states.gaps,
        "restarts": i.states.restarts,
        "joints": i.joints,
        "period_ns": i.period_ns(),
        "schema_version": i.info.get("schema_version"),
        "instance": i.info.get("instance"),
        "daemon_state_drops": i.last_stats.map(|s| s.state_drops),
    })
}

fn info_command(file: &Path, json_out: bool) -> anyhow::Result<ExitCode> {
    let (_, i) = open(file)?;
    if json_out {
        outln!("{}", info_json(&i))?;
        return Ok(ExitCode::from(EXIT_OK));
    }
    outln!("file:      {} ({} bytes)", i.path.display(), i.bytes)?;
    outln!(
        "closed:    {}",
        if i.clean {
            "cleanly".to_owned()
        } else {
            format!(
                "no (recorder killed?); read up to the last complete chunk{}",
                i.tail_error.as_ref().map_or(String::new(), |e| format!(": {e}"))
            )
        }
    )?;
    outln!(
        "instance:  {}  schema {}  period {}",
        escape(i.info.get("instance").map_or("?", String::as_str)),
        i.info.get("schema_version").map_or("?", String::as_str),
        i.period_ns()
            .map_or("?".into(), |p| format!("{} µs", p as f64 / 1e3)),
    )?;
    outln!("joints:    {}", escape(&i.joints.join(", ")))?;
    outln!("duration:  {:.3} s", i.duration_s())?;
    outln!(
        "samples:   {} state (seq {}..{}), {} statistics",
        i.states.samples,
        i.states.first.map_or("-".into(), |s| s.to_string()),
        i.states.last().map_or("-".into(), |s| s.to_string()),
        i.stats
    )?;
    outln!(
        "gaps:      {} ({} samples missing){}",
        i.states.gaps,
        i.states.missing,
        if i.states.restarts > 0 {
            format!(", {} daemon restart(s)", i.states.restarts)
        } else {
            String::new()
        }
    )?;
    Ok(ExitCode::from(EXIT_OK))
}

fn default_out(file: &Path, ext: &str) -> PathBuf {
    file.with_extension(ext)
}

fn export_command(file: &Path, out: Option<&Path>, json_out: bool) -> anyhow::Result<ExitCode> {
    let rec = Recording::open(file)?;
    let (rows, dest) = if out == Some(Path::new("-")) {
        // Write errors here are standard output's: a reader that closed the pipe ends the run quietly.
        let stdout_error = |e| match e {
            export::ExportError::Write(e) => anyhow::Error::from(StdoutError::new(e)),
            other => other.into(),
        };
        let mut w = std::io::BufWriter::new(std::io::stdout().lock());
        let rows = export::export_csv(&rec, &mut w).map_err(stdout_error)?;
        w.flush().map_err(StdoutError::new)?;
        (rows, PathBuf::from("-"))
    } else {
        let dest = out.map_or_else(|| default_out(file, "csv"), Path::to_owned);
        let f = std::fs::File::create(&dest).with_context(|| format!("cannot create {}", dest.display()))?;
        let mut w = std::io::BufWriter::new(f);
        (export::export_csv(&rec, &mut w)?, dest)
    };
    if dest != Path::new("-") {
        if json_out {
            outln!("{}", json!({ "out": dest, "rows": rows }))?;
        } else {
            outln!("{}: {rows} rows", dest.display())?;
        }
    }
    Ok(ExitCode::from(EXIT_OK))
}

/// Index of the joint `sel` (a name, else an index) among `joints`.
///
/// # Errors
/// [`UsageError`] naming the joints there are.
pub fn select_joint(joints: &[String], sel: Option<&str>) -> Result<usize, UsageError> {
    let unknown = || {
        UsageError(format!(
            "no joint {} in the recording (joints: {})",
            sel.unwrap_or("?"),
            joints.join(", ")
        ))
    };
    match sel {
        None if joints.is_empty() => Err(UsageError("the recording has no joints".into())),
        None => Ok(0),
        Some(s) => joints
            .iter()
            .position(|j| j == s)
            .or_else(|| s.parse::<usize>().ok().filter(|&i| i < joints.len()))
            .ok_or_else(unknown),
    }
}

fn plot_command(
    file: &Path,
    out: Option<&Path>,
    joint: Option<&str>,
    json_out: bool,
) -> anyhow::Result<ExitCode> {
    let (rec, info) = open(file)?;
    let index = select_joint(&info.joints, joint)?;
    let mut s = plot::JointSeries {
        name: info.joints.get(index).cloned().unwrap_or_default(),
        ..plot::JointSeries::default()
    };
    let mut t0 = None;
    rec.for_each_state(|r| {
        let t0 = *t0.get_or_insert(r.t_ns);
        if let Some(j) = r.joints.get(index) {
            s.t_s.push(r.t_ns.wrapping_sub(t0) as i64 as f64 * 1e-9);
            s.position_rad.push(j.state.position_rad);
            s.setpoint_rad.push(j.state.setpoint_position_rad);
            s.error_rad.push(j.state.following_error_rad);
            s.iq_command_a.push(j.state.iq_command_a);
            s.iq_measured_a.push(j.state.iq_measured_a);
        }
        Ok(())
    })?;
    let dest = out.map_or_else(|| default_out(file, "png"), Path::to_owned);
    plot::write_png(&dest, &s)?;
    if json_out {
        outln!(
            "{}",
            json!({ "out": dest, "joint": s.name, "points": s.t_s.len(), "width": plot::WIDTH, "height": 3 * plot::PANEL_HEIGHT })
        )?;
    } else {
        outln!("{}: joint {} ({} points)", dest.display(), s.name, s.t_s.len())?;
    }
    Ok(ExitCode::from(EXIT_OK))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_are_selected_by_name_or_index() {
        let joints = vec!["wrist".to_owned(), "3".to_owned()];
        assert_eq!(select_joint(&joints, None).unwrap(), 0);
        assert_eq!(select_joint(&joints, Some("wrist")).unwrap(), 0);
        assert_eq!(select_joint(&joints, Some("1")).unwrap(), 1);
        // A name wins over an index.
        assert_eq!(select_joint(&joints, Some("3")).unwrap(), 1);
        let e = select_joint(&joints, Some("elbow")).unwrap_err();
        assert!(e.0.contains("no joint elbow") && e.0.contains("wrist, 3"), "{e}");
        assert!(select_joint(&joints, Some("2")).is_err());
        assert!(select_joint(&[], None).is_err());
    }
}
