//! The command line of `jog` (clap derive). Parsing only: no I/O happens here.
//!
//! Completions and the man page are generated from these definitions ([`crate::run`] handles
//! `jog completions SHELL` and `jog man`), so they cannot drift from the parser.

use std::time::Duration;

use clap::{Args, Parser, Subcommand, ValueEnum};
use rtd_control::excitation::ExcitationOptions;
use rtd_ipc_types::service::{DEFAULT_INSTANCE, INSTANCE_ENV};

/// jog: operate the joints of a running rtd daemon (status, enable, move, jog, home).
///
/// Talks to the daemon over its iceoryx2 services only, never to CAN. Exit codes: 0 done,
/// 1 rejected or faulted (or no daemon), 2 usage.
#[derive(Debug, Parser)]
#[command(name = "jog", version, about, long_about)]
pub struct Cli {
    /// Options every command takes.
    #[command(flatten)]
    pub global: GlobalArgs,
    /// What to do.
    #[command(subcommand)]
    pub command: JogCommand,
}

/// Options every command takes.
#[derive(Debug, Args)]
pub struct GlobalArgs {
    /// The daemon instance to talk to (as given to `rtd --instance`).
    #[arg(long, global = true, env = INSTANCE_ENV, default_value = DEFAULT_INSTANCE, value_parser = rtd_cli_support::parse_instance)]
    pub instance: String,
    /// The joint, by name or index (needed when the daemon has several joints).
    #[arg(long, global = true, value_name = "NAME|ID")]
    pub joint: Option<String>,
    /// Print machine-readable JSON on stdout instead of text.
    #[arg(long, global = true)]
    pub json: bool,
    /// How long to wait for the daemon's reply or first sample, s.
    #[arg(long, global = true, value_name = "S", default_value = "2", value_parser = parse_seconds)]
    pub timeout: Duration,
    /// Reach the daemon through its rtd-bridge at this Zenoh endpoint (e.g. tcp/10.0.0.2:7447), not locally.
    #[arg(long, global = true, value_name = "ENDPOINT")]
    pub remote: Option<String>,
    /// With --remote: a Zenoh configuration file (JSON5: TLS, user/password; see config/zenoh/).
    #[arg(long, global = true, value_name = "FILE", requires = "remote")]
    pub zenoh_config: Option<std::path::PathBuf>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum JogCommand {
    /// A table of all joints: mode, homed, position, setpoint, error, i_q, faults, loop statistics.
    Status,
    /// A live view of the same at about 20 Hz, with the fault history, until Ctrl-C.
    Watch {
        /// Stop after this many seconds (default: until Ctrl-C).
        #[arg(long = "for", value_name = "S", value_parser = parse_seconds)]
        for_: Option<Duration>,
    },
    /// Enable a joint (all joints if none is named).
    Enable(JointArg),
    /// Disable a joint (all joints if none is named).
    Disable(JointArg),
    /// Quick-stop a joint: decelerate and hold (all joints if none is named).
    Stop(JointArg),
    /// Clear the latched faults of a joint (all joints if none is named).
    Clear(JointArg),
    /// Profiled move to POS (rad; absolute needs a homed joint).
    Move(MoveArgs),
    /// Move at VEL rad/s while running: keeps the deadman fed; Ctrl-C stops the joint.
    Jog(JogArgs),
    /// Homing (set-zero): the current position becomes --at (default 0 rad).
    Home {
        /// The value the current position becomes, rad.
        #[arg(
            long,
            value_name = "POS",
            default_value_t = 0.0,
            allow_negative_numbers = true
        )]
        at: f64,
    },
    /// Play a trajectory file through the setpoint service at the loop's rate (joints enabled and homed).
    ///
    /// CSV: a header `t,<joint>,...` (each joint by name or index, as --joint), then rows of t (s, increasing)
    /// and one position (rad) per joint; positions are interpolated linearly to each cycle, velocities are the
    /// finite differences. Every position is checked against the soft limits and every segment against the
    /// velocity limit before anything is sent.
    Stream(StreamArgs),
    /// A bounded excitation of one joint for `joint-design identify`: a position multisine, then sweeps at
    /// constant velocity both ways; checked against the joint's limits first; Ctrl-C brakes to rest and releases.
    Excite(ExciteArgs),
    /// Print a shell completion script (e.g. `jog completions bash > /etc/bash_completion.d/jog`).
    Completions {
        /// The shell.
        shell: Shell,
    },
    /// Print the man page (roff) on stdout (e.g. `jog man > /usr/local/share/man/man1/jog.1`).
    Man,
}

/// An optional joint named as a positional argument (overrides `--joint`).
#[derive(Debug, Args)]
pub struct JointArg {
    /// The joint, by name or index (default: `--joint`, else every joint).
    #[arg(id = "joint_positional", value_name = "JOINT")]
    pub joint: Option<String>,
}

/// Arguments of `jog move`.
#[derive(Debug, Args)]
pub struct MoveArgs {
    /// Target position, rad (an offset from the current setpoint with --rel).
    #[arg(value_name = "POS", allow_negative_numbers = true, value_parser = parse_finite)]
    pub position: f64,
    /// POS is relative to the current position setpoint (allowed unhomed).
    #[arg(long)]
    pub rel: bool,
    /// Velocity limit of the profile, rad/s (default: the joint's limit).
    #[arg(long, value_name = "V", value_parser = parse_positive)]
    pub vel: Option<f64>,
    /// Acceleration limit of the profile, rad/s² (default: the joint's limit).
    #[arg(long, value_name = "A", value_parser = parse_positive)]
    pub acc: Option<f64>,
    /// Block until the move ends and print what it achieved.
    #[arg(long)]
    pub wait: bool,
    /// With --wait: give up after this many seconds.
    #[arg(long, value_name = "S", default_value = "60", value_parser = parse_seconds, requires = "wait")]
    pub wait_timeout: Duration,
}

/// Arguments of `jog jog`.
#[derive(Debug, Args)]
pub struct JogArgs {
    /// Joint velocity, rad/s (any sign).
    #[arg(value_name = "VEL", allow_negative_numbers = true, value_parser = parse_finite)]
    pub velocity: f64,
    /// Acceleration limit, rad/s² (default: the joint's limit).
    #[arg(long, value_name = "A", value_parser = parse_positive)]
    pub acc: Option<f64>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long = "for", value_name = "S", value_parser = parse_seconds)]
    pub for_: Option<Duration>,
}

/// Arguments of `jog stream`.
#[derive(Debug, Args)]
pub struct StreamArgs {
    /// The trajectory file (CSV: `t,<joint>,...`; see `jog stream --help`).
    #[arg(value_name = "FILE.csv")]
    pub file: std::path::PathBuf,
}

/// Shells with completion scripts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Shell {
    /// GNU bash.
    Bash,
    /// Z shell.
    Zsh,
    /// fish.
    Fish,
}

fn parse_finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err("must be a finite number".into())
    }
}

fn parse_positive(s: &str) -> Result<f64, String> {
    let v = parse_finite(s)?;
    if v > 0.0 { Ok(v) } else { Err("must be > 0".into()) }
}

fn parse_seconds(s: &str) -> Result<Duration, String> {
    let v = parse_finite(s)?;
    if (0.0..=1e6).contains(&v) {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err("must be a number of seconds in 0..=1e6".into())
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
    fn move_parses_negative_targets_and_limits() {
        let cli = Cli::try_parse_from([
            "jog", "move", "-1.5", "--rel", "--vel", "0.5", "--wait", "--joint", "wrist",
        ])
        .unwrap();
        let JogCommand::Move(m) = cli.command else {
            panic!("not a move")
        };
        assert_eq!(
            (m.position, m.rel, m.vel, m.acc, m.wait),
            (-1.5, true, Some(0.5), None, true)
        );
        assert_eq!(cli.global.joint.as_deref(), Some("wrist"));
    }

    #[test]
    fn bad_values_are_usage_errors() {
        for args in [
            &["jog", "move"][..],
            &["jog", "move", "x"],
            &["jog", "move", "1", "--vel", "-1"],
            &["jog", "move", "1", "--wait-timeout", "3"],
            &["jog", "jog", "inf"],
            &["jog", "status", "--instance", "a/b"],
            &["jog", "frobnicate"],
            &["jog", "completions", "powershell"],
        ] {
            let e = Cli::try_parse_from(args).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{args:?}");
        }
    }
}

/// Arguments of `jog excite`.
#[derive(Debug, Args)]
pub struct ExciteArgs {
    /// The joint, by name or index (default: `--joint`, else the only joint).
    #[arg(value_name = "JOINT")]
    pub joint: Option<String>,
    /// Peak position of the multisine about the joint's setpoint, rad.
    #[arg(long, value_name = "RAD", default_value_t = ExcitationOptions::default().amplitude_rad)]
    pub amplitude: f64,
    /// The multisine's band, Hz: LOW:HIGH.
    #[arg(long, value_name = "LOW:HIGH", default_value = "0.2:8", value_parser = parse_band)]
    pub band: (f64, f64),
    /// Length of the multisine (its 1 s fades included), s.
    #[arg(long, value_name = "S", default_value_t = ExcitationOptions::default().duration_s)]
    pub duration: f64,
    /// Sine components, log-spaced over the band.
    #[arg(long, value_name = "N", default_value_t = ExcitationOptions::default().components)]
    pub components: u32,
    /// Cruise velocity of the fast sweeps (the slow ones run at half), rad/s; 0: no sweeps.
    #[arg(long, value_name = "RAD/S", default_value_t = ExcitationOptions::default().sweep_velocity_rad_s)]
    pub sweep_velocity: f64,
    /// Distance of each sweep out and back, rad.
    #[arg(long, value_name = "RAD", default_value_t = ExcitationOptions::default().sweep_distance_rad)]
    pub sweep_distance: f64,
    /// Acceleration of the sweeps' ramps, rad/s².
    #[arg(long, value_name = "RAD/S²", default_value_t = ExcitationOptions::default().sweep_acceleration_rad_s2)]
    pub sweep_acceleration: f64,
}

fn parse_band(s: &str) -> Result<(f64, f64), String> {
    let (lo, hi) = s.split_once(':').ok_or("expected LOW:HIGH in Hz, e.g. 0.2:8")?;
    let f = |x: &str| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}"));
    Ok((f(lo)?, f(hi)?))
}
