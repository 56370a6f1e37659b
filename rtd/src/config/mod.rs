//! The daemon's configuration: TOML in, a validated [`Config`] out, or *every* violation at once.
//!
//! Parsing ([`raw`]) rejects unknown keys and wrong types; validation ([`validate`]) checks ranges by
//! positive containment (so NaN fails), cross-field rules (min < max, unique names and node ids per bus,
//! timeouts against the period), that each bus carries its joints' frames within the period at its bit
//! rate (bit math from rtd-can), and that each controller is a proper transfer function (rtd-control); then the
//! engine's own rules (`EngineSettings::validate`), each reported at its key. Each [`Violation`] names its
//! key path, the offending value and the fix.
//!
//! Before parsing, the file's size is bounded ([`MAX_FILE_BYTES`], far above any real configuration), so
//! a huge or endless file (`/dev/zero`) is refused at once instead of being read and parsed into memory;
//! the parser bounds each array's length ([`raw`]).
//!
//! A [`Config`] only comes out of validation, so the rest of the daemon never re-checks it. This module
//! does no I/O beyond reading the file it is given and opens no bus; it does not know the engine's
//! internals either: [`Config::engine_settings`] hands the engine its validated settings.

mod deadline;
pub mod raw;
mod sim_protocol;
pub use sim_protocol::SimProtocol;
mod state_file;
mod validate;
pub use state_file::check_state_file;

pub use deadline::VALIDATION_TIME_LIMIT;

#[cfg(test)]
mod state_file_tests;
#[cfg(test)]
mod tests;

use core::fmt;
use core::time::Duration;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use rtd_can::bus::udp::UdpConfig;
use rtd_cli_support::escape;
pub use rtd_model::oil::OilCase;

#[cfg(test)]
use crate::engine::{Cia402Mode, DriveSettings};
use crate::engine::{JointSettings, OverrunBudget, ValidSettings};
use crate::rt::{RtThreadSettings, Strictness};

/// The embedded default configuration used by `rtd --sim` and printed by `--print-default-config`:
/// the paper's wrist joint simulated in-process.
pub const SIM_DEFAULT_TOML: &str = include_str!("../../../config/sim.toml");

/// Largest configuration file read, bytes (1 MiB). The shipped six-joint arm is 6 kB; anything near this
/// is the wrong file, and parsing it would cost time and memory out of all proportion.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Where a configuration is used: decides the defaults that differ between simulation and hardware.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// `--config FILE` / `--check-config FILE`: `rt.strictness` defaults to `fail`.
    Hardware,
    /// `--sim`: `rt.strictness` defaults to `warn`.
    Sim,
}

/// A validated configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    period: Duration,
    rx_window: Duration,
    /// `None`: the per-instance default (`persist::file::default_path`).
    state_file: Option<PathBuf>,
    rt: RtConfig,
    buses: Vec<BusConfig>,
    joints: Vec<JointConfig>,
    /// The engine's settings, validated by the engine's own rules.
    engine: ValidSettings,
}

/// Validated `[rt]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RtConfig {
    /// What the RT thread gets.
    pub thread: RtThreadSettings,
    /// What to do when it is refused.
    pub strictness: Strictness,
    /// Overruns tolerated within a window before the joints latch the `timing` fault.
    pub overrun_budget: OverrunBudget,
}

/// A validated bus.
#[derive(Clone, Debug, PartialEq)]
pub struct BusConfig {
    /// Unique name.
    pub name: String,
    /// Bit rate, bit/s (10 000..=1 000 000).
    pub bitrate_bit_s: u64,
    /// Transport.
    pub transport: Transport,
}

/// A `tcp` bus: which end rtd is, and how long startup waits for the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TcpConfig {
    /// Listen here and accept one peer, or connect there.
    pub role: TcpRole,
    /// How long startup waits for the peer's connection and banner.
    pub timeout: Duration,
}

/// Which end of the TCP connection rtd is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TcpRole {
    /// rtd listens on this address and accepts one peer (cannelloni's TCP server).
    Listen(std::net::SocketAddr),
    /// rtd connects to the peer at this address.
    Connect(std::net::SocketAddr),
}

/// How a bus reaches its joints.
#[derive(Clone, Debug, PartialEq)]
pub enum Transport {
    /// SocketCAN interface by name.
    SocketCan {
        /// Interface name (1..=15 bytes).
        interface: String,
    },
    /// CAN over UDP (cannelloni's format).
    Udp(UdpConfig),
    /// CAN over one TCP connection (cannelloni's TCP mode, rtd-can's `TcpBus`).
    Tcp(TcpConfig),
    /// In-process simulated joints.
    Sim {
        /// Seed of the simulated boards' noise.
        seed: u64,
        /// Resolver motor-angle noise, standard deviation in rad (0..=1).
        resolver_noise_rad: f64,
    },
}

/// A validated joint: the engine's settings plus, on a sim bus, its simulated plant.
#[derive(Clone, Debug, PartialEq)]
pub struct JointConfig {
    /// What the engine gets for this joint (`bus` is the index into [`Config::buses`]).
    pub settings: JointSettings,
    /// The simulated plant; `Some` exactly for joints on a sim bus.
    pub sim: Option<SimJointConfig>,
    /// A CiA 402 drive's EDS file (checked: it lists the mapped objects as mappable).
    pub eds: Option<PathBuf>,
}

/// The simulated plant of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimJointConfig {
    /// Oil-stirring loss (`oil_loss = "none"` is [`OilCase::Dry`]).
    pub oil_loss: OilCase,
    /// `Some((seed, index, rel))`: J, k_t, k_b drawn within ±rel (rtd-model's `JointParams::sample`);
    /// `None`: the paper's nominal plant.
    pub uncertainty: Option<(u64, u32, f64)>,
    /// Joint position at start, rad.
    pub initial_position_rad: f64,
}

/// One broken rule: where, what, and how to fix it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Violation {
    /// Key path, e.g. `joint[1].limits.max_velocity_rad_s`.
    pub key: String,
    /// The offending value as written (or as understood), e.g. `-3` or `NaN`.
    pub value: String,
    /// What is wrong and how to fix it.
    pub message: String,
}

/// `key = value: message`, each part with its control characters escaped (rtd-cli-support's
/// `escape`): the key and the value come from the file, the message may quote either.
impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} = {}: {}",
            escape(&self.key),
            escape(&self.value),
            escape(&self.message)
        )
    }
}

/// Why a configuration was not accepted.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_FILE_BYTES`]; nothing of it was parsed.
    #[error(
        "config file {path} is {} bytes, more than the limit of {limit} bytes (1 MiB; a configuration is a few kB): \
         check that it is the right file",
        size_text(*.bytes, *.limit)
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size, if the file system says (`None`: a device or pipe that gave more than the limit).
        bytes: Option<u64>,
        /// [`MAX_FILE_BYTES`].
        limit: u64,
    },
    /// Not valid TOML, an unknown key, or a value of the wrong type (serde stops at the first).
    #[error("{0}")]
    Parse(String),
    /// Loading and validation did not finish within [`VALIDATION_TIME_LIMIT`] (a bug, never a property
    /// of a real file).
    #[error(
        "validating {path} did not finish within {} s: this is a bug in rtd (please report it with the file); \
         nothing was started",
        limit.as_secs()
    )]
    TimedOut {
        /// The file.
        path: PathBuf,
        /// The bound that passed.
        limit: Duration,
    },
    /// Parsed, but one or more rules are broken; all of them are listed.
    #[error("{} configuration error(s):\n{}", .0.len(), ViolationList(.0))]
    Invalid(Vec<Violation>),
}

/// Longest excerpt of the offending line quoted in a parse error, characters.
const EXCERPT_CHARS: usize = 100;

/// toml's error as `TOML parse error at line L, column C: MESSAGE` and the line, cut to
/// [`EXCERPT_CHARS`]: toml's own rendering repeats the whole line and underlines the whole span, which
/// for a long array is megabytes and seconds.
fn parse_error(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim_end();
    let Some(start) = e.span().map(|s| s.start).filter(|&s| s <= text.len()) else {
        return format!("TOML parse error: {message}");
    };
    let before = text.get(..start).unwrap_or_default();
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_no = before.matches('\n').count() + 1;
    let column = before.get(line_start..).map_or(0, |l| l.chars().count()) + 1;
    let line = text
        .get(line_start..)
        .and_then(|rest| rest.lines().next())
        .unwrap_or_default();
    let mut excerpt: String = line.chars().take(EXCERPT_CHARS).collect();
    if line.chars().nth(EXCERPT_CHARS).is_some() {
        excerpt.push_str(" …");
    }
    format!("TOML parse error at line {line_no}, column {column}: {message}\n  {line_no} | {excerpt}")
}

/// A file's size for [`ConfigError::TooLarge`]: the number, or "at least" one past the limit when only
/// reading found out.
fn size_text(bytes: Option<u64>, limit: u64) -> String {
    bytes.map_or_else(|| format!("at least {}", limit + 1), |b| b.to_string())
}

struct ViolationList<'a>(&'a [Violation]);

impl fmt::Display for ViolationList<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, v) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "  {v}")?;
        }
        Ok(())
    }
}

impl Config {
    /// Parses and validates TOML text.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] or [`ConfigError::Invalid`] with every violation.
    pub fn from_toml_str(text: &str, mode: Mode) -> Result<Self, ConfigError> {
        let raw: raw::RawConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse(parse_error(text, &e)))?;
        validate::validate(&raw, mode).map_err(ConfigError::Invalid)
    }

    /// Reads, parses and validates a file.
    ///
    /// # Errors
    /// As [`Config::from_toml_str`], plus [`ConfigError::Read`] and [`ConfigError::TooLarge`] (checked
    /// before anything is parsed).
    pub fn from_file(path: &Path, mode: Mode) -> Result<Self, ConfigError> {
        let read_error = |source| ConfigError::Read {
            path: path.to_owned(),
            source,
        };
        let too_large = |bytes| ConfigError::TooLarge {
            path: path.to_owned(),
            bytes,
            limit: MAX_FILE_BYTES,
        };
        let file = std::fs::File::open(path).map_err(read_error)?;
        let bytes = file.metadata().map_err(read_error)?.len();
        if bytes > MAX_FILE_BYTES {
            return Err(too_large(Some(bytes)));
        }
        // The size said nothing for a device or a pipe, or the file grew: read one byte past the limit.
        let mut text = String::new();
        file.take(MAX_FILE_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(read_error)?;
        if text.len() as u64 > MAX_FILE_BYTES {
            return Err(too_large(None));
        }
        Self::from_toml_str(&text, mode)
    }

    /// [`Config::from_file`] within [`VALIDATION_TIME_LIMIT`]: what the command line uses, so that a file
    /// can never hang `--check-config` or the daemon's start.
    ///
    /// # Errors
    /// As [`Config::from_file`], plus [`ConfigError::TimedOut`].
    pub fn from_file_in_time(path: &Path, mode: Mode) -> Result<Self, ConfigError> {
        let owned = path.to_owned();
        deadline::within(VALIDATION_TIME_LIMIT, move || Self::from_file(&owned, mode)).unwrap_or_else(|| {
            Err(ConfigError::TimedOut {
                path: path.to_owned(),
                limit: VALIDATION_TIME_LIMIT,
            })
        })
    }

    /// The embedded `--sim` default ([`SIM_DEFAULT_TOML`]) in [`Mode::Sim`].
    ///
    /// # Errors
    /// Only if the shipped file is broken (a test guarantees it is not).
    pub fn sim_default() -> Result<Self, ConfigError> {
        Self::from_toml_str(SIM_DEFAULT_TOML, Mode::Sim)
    }

    /// Control period.
    #[must_use]
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Receive window after SYNC (< period).
    #[must_use]
    pub fn rx_window(&self) -> Duration {
        self.rx_window
    }

    /// The homing state file set by `state_file` (or `--state-file`); `None` for the default, one file per
    /// instance in the user's or the service's state directory (`persist::file::default_path`).
    #[must_use]
    pub fn state_file(&self) -> Option<&Path> {
        self.state_file.as_deref()
    }

    /// RT settings and strictness.
    #[must_use]
    pub fn rt(&self) -> &RtConfig {
        &self.rt
    }

    /// Overrides the RT strictness (the command line may force `warn` or `fail`).
    pub fn set_strictness(&mut self, strictness: Strictness) {
        self.rt.strictness = strictness;
    }

    /// Overrides the state file path (`--state-file`; tests put it in a temp dir). The caller checks it
    /// with [`check_state_file`] first.
    pub fn set_state_file(&mut self, path: PathBuf) {
        self.state_file = Some(path);
    }

    /// The buses, in file order (joint `bus` indices point here).
    #[must_use]
    pub fn buses(&self) -> &[BusConfig] {
        &self.buses
    }

    /// The joints, in file order (the order of the published joint states).
    #[must_use]
    pub fn joints(&self) -> &[JointConfig] {
        &self.joints
    }

    /// The engine's settings, validated (what `Engine::new` takes).
    #[must_use]
    pub fn engine_settings(&self) -> &ValidSettings {
        &self.engine
    }
}

/// The `--check-config` summary.
impl fmt::Display for Config {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let strict = match self.rt.strictness {
            Strictness::Fail => "fail",
            Strictness::Warn => "warn",
        };
        writeln!(
            f,
            "period {} us ({:.1} Hz), rx window {} us, state file {}",
            self.period.as_micros(),
            1.0 / self.period.as_secs_f64(),
            self.rx_window.as_micros(),
            match &self.state_file {
                Some(p) => p.display().to_string(),
                None => format!(
                    "{}/<instance>{} (the default)",
                    crate::persist::file::default_dir_from(
                        std::env::var_os("STATE_DIRECTORY"),
                        std::env::var_os("XDG_STATE_HOME"),
                        std::env::var_os("HOME")
                    )
                    .map_or_else(|| "<no state directory>".to_owned(), |d| d.display().to_string()),
                    crate::persist::file::STATE_FILE_SUFFIX
                ),
            }
        )?;
        writeln!(
            f,
            "rt: SCHED_FIFO {}, cpus {:?}, lock memory {}, strictness {strict}, timing fault past {} overrun(s) \
             or {} ms stalled in {} ms",
            self.rt.thread.priority,
            self.rt.thread.cpus,
            self.rt.thread.lock_memory,
            self.rt.overrun_budget.max_overruns,
            self.rt.overrun_budget.max_stalled.as_secs_f64() * 1e3,
            self.rt.overrun_budget.window.as_secs_f64() * 1e3
        )?;
        for (i, b) in self.buses.iter().enumerate() {
            let n = self.joints.iter().filter(|j| j.settings.bus == i).count();
            match &b.transport {
                Transport::SocketCan { interface } => {
                    writeln!(
                        f,
                        "bus {}: socketcan {interface}, {} bit/s, {n} joint(s)",
                        b.name, b.bitrate_bit_s
                    )?;
                }
                Transport::Udp(u) => {
                    writeln!(
                        f,
                        "bus {}: udp {} -> {} ({}), {} bit/s, {n} joint(s)",
                        b.name,
                        u.bind,
                        u.remote,
                        u.options.batching.name(),
                        b.bitrate_bit_s
                    )?;
                }
                Transport::Tcp(t) => {
                    let (role, addr) = match t.role {
                        TcpRole::Listen(a) => ("listen", a),
                        TcpRole::Connect(a) => ("connect", a),
                    };
                    writeln!(
                        f,
                        "bus {}: tcp (cannelloni) {role} {addr}, {} bit/s, {n} joint(s)",
                        b.name, b.bitrate_bit_s
                    )?;
                }
                Transport::Sim { seed, .. } => {
                    writeln!(
                        f,
                        "bus {}: sim (seed {seed}), {} bit/s, {n} joint(s)",
                        b.name, b.bitrate_bit_s
                    )?;
                }
            }
        }
        for j in &self.joints {
            let s = &j.settings;
            let bus = self.buses.get(s.bus).map_or("?", |b| b.name.as_str());
            let drive = match s.drive.cia402() {
                None => format!("resolver node {}, motor node {}", s.resolver_node, s.motor_node),
                Some(d) => format!(
                    "CiA 402 drive node {} ({}, {} counts/turn, rated {} N·m)",
                    d.node,
                    d.mode.as_str(),
                    d.counts_per_turn,
                    d.rated_torque_nm
                ),
            };
            writeln!(
                f,
                "joint {}: bus {bus}, {drive}, I = {}, position [{}, {}] rad, \
                 |v| <= {} rad/s, |a| <= {} rad/s^2, |i_q| <= {} A, feedforward {}",
                s.name,
                s.model.gear_ratio,
                s.limits.position_min_rad,
                s.limits.position_max_rad,
                s.limits.velocity_rad_s,
                s.limits.acceleration_rad_s2,
                s.limits.current_a,
                if s.feedforward { "on" } else { "off" }
            )?;
        }
        Ok(())
    }
}
