//! The command line of `rtd-log` (clap derive). Parsing only: no I/O happens here.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use rtd_ipc_types::service::{DEFAULT_INSTANCE, INSTANCE_ENV};

/// rtd-log: record the rtd daemon's state and statistics to MCAP, and look at recordings.
///
/// Recordings open in Foxglove (MCAP, CDR messages with ros2msg schemas, LZ4 chunks). Exit codes:
/// 0 done, 1 failed (no daemon, unreadable or foreign file, write error), 2 usage (including an
/// unknown joint).
#[derive(Debug, Parser)]
#[command(name = "rtd-log", version, about, long_about)]
pub struct Cli {
    /// Print a machine-readable JSON object on stdout instead of text.
    #[arg(long, global = true)]
    pub json: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: LogCommand,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum LogCommand {
    /// Record every state sample and statistics snapshot until Ctrl-C, SIGTERM or --duration.
    Record(RecordArgs),
    /// Write the state samples of a recording as CSV (one row per sample and joint).
    Export {
        /// The recording (.mcap).
        file: PathBuf,
        /// Output CSV file (default: FILE with the extension .csv; `-` for stdout).
        #[arg(long, value_name = "CSV")]
        out: Option<PathBuf>,
    },
    /// Draw position and setpoint, following error and i_q of one joint against time (PNG).
    Plot {
        /// The recording (.mcap).
        file: PathBuf,
        /// Output PNG file (default: FILE with the extension .png).
        #[arg(long, value_name = "PNG")]
        out: Option<PathBuf>,
        /// The joint, by name or index (default: the first joint).
        #[arg(long, value_name = "NAME|ID")]
        joint: Option<String>,
    },
    /// What a recording holds: duration, samples, joints, gaps, whether it was closed cleanly.
    Info {
        /// The recording (.mcap).
        file: PathBuf,
    },
}

/// Arguments of `rtd-log record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The daemon instance to record (as given to `rtd --instance`).
    #[arg(long, env = INSTANCE_ENV, default_value = DEFAULT_INSTANCE, value_parser = rtd_cli_support::parse_instance)]
    pub instance: String,
    /// Output file, or an existing directory to put `rtd-<instance>-<UTC time>.mcap` in (default: the
    /// current directory). With rotation, files are numbered `<stem>-000.mcap`, `<stem>-001.mcap`, ….
    /// Existing files are never overwritten.
    #[arg(long, value_name = "FILE|DIR")]
    pub out: Option<PathBuf>,
    /// Stop after this many seconds (default: until Ctrl-C or SIGTERM).
    #[arg(long, value_name = "S", value_parser = parse_seconds)]
    pub duration: Option<Duration>,
    /// Start a new file once the current one reaches this size, MB (10^6 bytes; checked at each flush).
    #[arg(long, value_name = "MB", value_parser = parse_positive)]
    pub rotate_size: Option<f64>,
    /// Start a new file once the current one spans this much recorded time, s.
    #[arg(long, value_name = "S", value_parser = parse_seconds)]
    pub rotate_time: Option<Duration>,
    /// Close the open chunk and write it out this often, s: a killed recorder loses at most this much.
    #[arg(long, value_name = "S", default_value = "1", value_parser = parse_seconds)]
    pub flush_interval: Duration,
    /// How long to wait for the daemon's info and first sample, s.
    #[arg(long, value_name = "S", default_value = "5", value_parser = parse_seconds)]
    pub timeout: Duration,
    /// End (closing the file cleanly, exit 1) when no state sample arrives for this long, s.
    #[arg(long, value_name = "S", default_value = "5", value_parser = parse_seconds)]
    pub idle_timeout: Duration,
    /// SCHED_FIFO priority of the thread that drains the subscription, 1..=99, or 0 for ordinary
    /// scheduling. Refused (no CAP_SYS_NICE, RLIMIT_RTPRIO too low): a warning, and recording goes on
    /// at ordinary priority.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u8).range(0..=99))]
    pub priority: u8,
    /// Record through the daemon's rtd-bridge at this Zenoh endpoint (e.g. tcp/10.0.0.2:7447), from the topside.
    #[arg(long, value_name = "ENDPOINT")]
    pub remote: Option<String>,
    /// With --remote: a Zenoh configuration file (JSON5; see config/zenoh/).
    #[arg(long, value_name = "FILE", requires = "remote")]
    pub zenoh_config: Option<PathBuf>,
}

fn parse_positive(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err("must be a finite number > 0".into())
    }
}

fn parse_seconds(s: &str) -> Result<Duration, String> {
    let v = parse_positive(s)?;
    if v <= 1e7 {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err("must be a number of seconds in (0, 1e7]".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn definitions_are_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn record_parses_rotation_and_duration() {
        let cli = Cli::try_parse_from([
            "rtd-log",
            "record",
            "--out",
            "x.mcap",
            "--duration",
            "2.5",
            "--rotate-size",
            "0.5",
            "--rotate-time",
            "60",
            "--instance",
            "a-1",
        ])
        .unwrap();
        let LogCommand::Record(r) = cli.command else {
            panic!("not record")
        };
        assert_eq!(r.duration, Some(Duration::from_millis(2500)));
        assert_eq!(r.rotate_size, Some(0.5));
        assert_eq!(r.rotate_time, Some(Duration::from_secs(60)));
        assert_eq!(r.instance, "a-1");
        assert_eq!(r.flush_interval, Duration::from_secs(1));
        assert_eq!(r.priority, 10);
    }

    #[test]
    fn bad_values_are_usage_errors() {
        for args in [
            &["rtd-log"][..],
            &["rtd-log", "record", "--duration", "0"],
            &["rtd-log", "record", "--duration", "nan"],
            &["rtd-log", "record", "--rotate-size", "-1"],
            &["rtd-log", "record", "--instance", "a/b"],
            &["rtd-log", "record", "--priority", "100"],
            &["rtd-log", "export"],
            &["rtd-log", "frobnicate"],
        ] {
            let e = Cli::try_parse_from(args).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{args:?}");
        }
    }
}
