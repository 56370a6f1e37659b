//! `rtd --sim --sim-protocol cia402`: the embedded simulated arm ([`super::SIM_DEFAULT_TOML`]) with each joint
//! on a simulated CiA 402 drive (rtd-joint-sim's `SimDrive`, CST) instead of the paper's two boards. The plant,
//! limits and controller stay the file's; only `drive` changes: the drive takes the joint's resolver node id,
//! and the encoder resolution and rated torque are the simulated drive's own defaults, so rtd's scaling and the
//! simulator's agree by construction.
//!
//! What it does not do: CSP, or drives with an EDS (the simulated drive has no file to check).

use rtd_joint_sim::SimDriveConfig;

use super::raw::{RawConfig, RawDrive};
use super::{Config, ConfigError, Mode, SIM_DEFAULT_TOML, validate};

/// Which protocol the `--sim` arm speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SimProtocol {
    /// The paper's resolver board and FOC motor board per joint (rtd's own CAN protocol).
    #[default]
    Boards,
    /// A CANopen CiA 402 servo drive per joint, in cyclic synchronous torque.
    Cia402,
}

impl SimProtocol {
    /// The command line's names.
    pub const NAMES: [&'static str; 2] = ["boards", "cia402"];

    /// The protocol called `name` (`boards`, `cia402`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "boards" => Some(Self::Boards),
            "cia402" => Some(Self::Cia402),
            _ => None,
        }
    }
}

impl Config {
    /// The embedded `--sim` default with its joints on `protocol`, in [`Mode::Sim`].
    ///
    /// # Errors
    /// Only if the shipped file is broken (a test guarantees it is not).
    pub fn sim_default_with(protocol: SimProtocol) -> Result<Self, ConfigError> {
        if protocol == SimProtocol::Boards {
            return Self::sim_default();
        }
        let mut raw: RawConfig =
            toml::from_str(SIM_DEFAULT_TOML).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let drive = SimDriveConfig::default();
        for j in &mut raw.joints {
            let node = j.resolver_node.take().unwrap_or(1);
            j.motor_node = None;
            j.drive = Some(RawDrive::Cia402 {
                node,
                mode: Some("cst".to_owned()),
                eds: None,
                counts_per_turn: i64::from(drive.increments_per_motor_rev),
                rated_torque_nm: f64::from(drive.rated_torque_mnm) / 1000.0,
                heartbeat_ms: None,
                heartbeat_timeout_ms: None,
                pdo_miss_cycles: None,
                enable_timeout_ms: None,
            });
        }
        validate::validate(&raw, Mode::Sim).map_err(ConfigError::Invalid)
    }
}
