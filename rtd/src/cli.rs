//! The command line: what `rtd` was asked to do, and the exit code it ends with.
//!
//! Parsing (clap derive) only validates; side effects start in [`Cli::execute`]. Exit codes follow the
//! usual daemon convention: 0 clean stop, 1 runtime fault, 2 configuration or usage error (clap's own
//! usage errors exit 2 as well). An RT setting refused under `strictness = "fail"` is reported with
//! exit 2 too: it is a deployment setting (the unit's `LimitRTPRIO`/`LimitMEMLOCK`) that a restart
//! will not fix, so `RestartPreventExitStatus=2` can keep systemd from looping.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{ArgGroup, Parser};
use rtd_cli_support::{CLOSED_STDOUT_EXIT, StdoutError, escape_lines, escape_path, out, outln};
use rtd_ipc_types::service::{DEFAULT_INSTANCE, INSTANCE_ENV};

use crate::config::{Config, ConfigError, Mode, SIM_DEFAULT_TOML, SimProtocol};
use crate::rt::Strictness;
use crate::run::{RunError, RunOptions};

/// Clean stop.
pub const EXIT_OK: u8 = rtd_cli_support::EXIT_OK;
/// The daemon could not go on (bus lost, RT thread died, ...).
pub const EXIT_FAULT: u8 = rtd_cli_support::EXIT_FAILED;
/// Bad configuration, bad command line, or an RT right refused under `strictness = "fail"`.
pub const EXIT_CONFIG: u8 = rtd_cli_support::EXIT_USAGE;

/// rtd: real-time position control of oil-filled underwater manipulator joints over CAN.
#[derive(Debug, Parser)]
#[command(name = "rtd", version, about, long_about = None)]
#[command(group(ArgGroup::new("action").required(true).args(["config", "sim", "check_config", "print_default_config"])))]
pub struct Cli {
    /// Run with the configuration in FILE (real buses, or sim buses if the file says so).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Run the embedded default: the paper's wrist joint simulated in-process (no root, no file).
    #[arg(long)]
    pub sim: bool,
    /// With --sim: the simulated joints' protocol, `boards` (the paper's resolver and motor boards, the default)
    /// or `cia402` (a CiA 402 servo drive per joint, cyclic synchronous torque).
    #[arg(long, value_name = "PROTOCOL", value_parser = parse_sim_protocol)]
    pub sim_protocol: Option<SimProtocol>,
    /// Validate FILE: print a summary and exit 0, or every violation and exit 2.
    #[arg(long, value_name = "FILE")]
    pub check_config: Option<PathBuf>,
    /// Print the embedded default configuration (annotated TOML) and exit.
    #[arg(long)]
    pub print_default_config: bool,
    /// iceoryx2 instance name: daemons and clients of different instances do not see each other.
    #[arg(long, env = INSTANCE_ENV, default_value = DEFAULT_INSTANCE, value_parser = rtd_cli_support::parse_instance)]
    pub instance: String,
    /// Stop cleanly after this many seconds (tests, benchmarks).
    #[arg(long, value_name = "S", value_parser = parse_duration)]
    pub duration: Option<Duration>,
    /// Override the config's homing state file.
    #[arg(long, value_name = "FILE")]
    pub state_file: Option<PathBuf>,
    /// Override the config's RT strictness when SCHED_FIFO or mlockall is refused.
    #[arg(long, value_name = "POLICY", value_parser = parse_strictness)]
    pub rt_strictness: Option<Strictness>,
}

fn parse_duration(s: &str) -> Result<Duration, String> {
    let secs: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if (0.0..=1e9).contains(&secs) {
        Ok(Duration::from_secs_f64(secs))
    } else {
        Err("must be a number of seconds >= 0".into())
    }
}

fn parse_sim_protocol(s: &str) -> Result<SimProtocol, String> {
    SimProtocol::from_name(s).ok_or_else(|| format!("must be one of {}", SimProtocol::NAMES.join(", ")))
}

fn parse_strictness(s: &str) -> Result<Strictness, String> {
    match s {
        "fail" => Ok(Strictness::Fail),
        "warn" => Ok(Strictness::Warn),
        _ => Err("must be fail or warn".into()),
    }
}

impl Cli {
    /// Does what the command line asks and returns the process exit code.
    #[must_use]
    pub fn execute(self) -> ExitCode {
        if self.sim_protocol.is_some() && !self.sim {
            rtd_cli_support::errln!(
                "rtd: --sim-protocol chooses the protocol of --sim's simulated joints; a --config file says its own \
                 (joint.drive): add --sim, or leave --sim-protocol out"
            );
            return ExitCode::from(EXIT_CONFIG);
        }
        if self.print_default_config {
            return printed(out!("{SIM_DEFAULT_TOML}"));
        }
        if let Some(path) = &self.check_config {
            return match Config::from_file_in_time(path, Mode::Hardware) {
                Ok(cfg) => printed(outln!(
                    "{}",
                    escape_lines(&format!(
                        "{}: OK
{cfg}",
                        escape_path(path)
                    ))
                )),
                Err(e) => {
                    rtd_cli_support::errln!("{}", escape_lines(&format!("{}: {e}", escape_path(path))));
                    ExitCode::from(EXIT_CONFIG)
                }
            };
        }
        let loaded = match &self.config {
            Some(path) => Config::from_file_in_time(path, Mode::Hardware),
            None => Config::sim_default_with(self.sim_protocol.unwrap_or_default()),
        };
        let mut cfg = match loaded {
            Ok(cfg) => cfg,
            Err(e) => return config_error(&e),
        };
        if let Some(s) = self.rt_strictness {
            cfg.set_strictness(s);
        }
        if let Some(p) = self.state_file {
            if let Err(message) = crate::config::check_state_file(&p) {
                rtd_cli_support::errln!("rtd: --state-file {:?}: {message}", p);
                return ExitCode::from(EXIT_CONFIG);
            }
            cfg.set_state_file(p);
        }
        let opts = RunOptions {
            instance: self.instance,
            duration: self.duration,
        };
        match crate::run::run(&cfg, &opts) {
            Ok(()) => ExitCode::from(EXIT_OK),
            Err(e) => {
                let message = e.to_string();
                tracing::error!("{}", escape_lines(&message));
                rtd_cli_support::errln!("rtd: {}", escape_lines(&message));
                ExitCode::from(exit_code(&e))
            }
        }
    }
}

/// The exit code after printing to standard output: 0, also when the reader closed the pipe
/// (rtd-cli-support's `stdout` module says why); 1 for another write error, said on stderr.
fn printed(result: Result<(), StdoutError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::from(EXIT_OK),
        Err(e) if e.is_closed() => ExitCode::from(CLOSED_STDOUT_EXIT),
        Err(e) => {
            rtd_cli_support::errln!("rtd: {e}");
            ExitCode::from(EXIT_FAULT)
        }
    }
}

fn config_error(e: &ConfigError) -> ExitCode {
    rtd_cli_support::errln!("rtd: {}", escape_lines(&e.to_string()));
    ExitCode::from(EXIT_CONFIG)
}

/// The exit code of a failed run.
#[must_use]
pub fn exit_code(e: &RunError) -> u8 {
    if e.is_config() { EXIT_CONFIG } else { EXIT_FAULT }
}

/// Installs the `tracing` subscriber: human-readable lines on stderr (coloured only on a terminal),
/// level from `RUST_LOG` (default `info`).
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Colours only on a terminal: the journal and test logs get plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exactly_one_action_is_required() {
        assert!(Cli::try_parse_from(["rtd"]).is_err());
        assert!(Cli::try_parse_from(["rtd", "--sim", "--config", "x.toml"]).is_err());
        let c = Cli::try_parse_from(["rtd", "--sim", "--instance", "t1", "--duration", "1.5"]).unwrap();
        assert!(c.sim);
        assert_eq!(c.instance, "t1");
        assert_eq!(c.duration, Some(Duration::from_millis(1500)));
    }

    #[test]
    fn bad_instance_names_and_durations_are_usage_errors() {
        let e = Cli::try_parse_from(["rtd", "--sim", "--instance", "a/b"]).unwrap_err();
        assert_eq!(e.exit_code(), i32::from(EXIT_CONFIG));
        assert!(Cli::try_parse_from(["rtd", "--sim", "--duration", "-1"]).is_err());
        assert!(Cli::try_parse_from(["rtd", "--sim", "--rt-strictness", "maybe"]).is_err());
    }
}
