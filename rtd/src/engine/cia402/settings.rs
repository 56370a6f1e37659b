//! What a joint is driven by ([`DriveSettings`]): the paper's two boards, or a CiA 402 drive with its node
//! id, mode of operation, scalings and supervision times ([`Cia402Settings`]). Plain data; the rules on it are
//! [`Cia402Settings::check`]'s, called by the engine's validation.

use core::time::Duration;

use rtd_canopen::NodeId;
use rtd_canopen::boot::{BootConfig, BootTimeouts, MasterWatch};

/// CiA 402's cyclic synchronous modes rtd runs (object 0x6060, modes of operation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cia402Mode {
    /// Cyclic synchronous torque (mode 10): rtd's loop closes the position loop and sends target torque.
    Cst,
    /// Cyclic synchronous position (mode 8): the drive closes the loop; rtd sends the target position.
    Csp,
}

impl Cia402Mode {
    /// rtd-canopen's mode (its 0x6060 value, its PDO map).
    #[must_use]
    pub const fn canopen(self) -> rtd_canopen::cia402::Mode {
        match self {
            Self::Cst => rtd_canopen::cia402::Mode::CyclicSyncTorque,
            Self::Csp => rtd_canopen::cia402::Mode::CyclicSyncPosition,
        }
    }

    /// The configuration's name (`"cst"`, `"csp"`).
    #[must_use]
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Cst => "cst",
            Self::Csp => "csp",
        }
    }
}

/// rtd as the CANopen master of a bus with drives: its node id, its heartbeat producer time, and the consumer
/// time each drive is told (0x1016) before its abort connection option (0x6007 = fault) quenches the torque.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MasterHeartbeat {
    /// rtd's node id on the bus, 1..=127 (its heartbeat is 0x700 + node), unique among the bus's nodes.
    pub node: u8,
    /// rtd's heartbeat producer time, ms (>= 1 control period).
    pub heartbeat_ms: u16,
    /// The drives' consumer time for it, ms (> `heartbeat_ms`).
    pub drive_timeout_ms: u16,
}

impl MasterHeartbeat {
    /// Node 127, a heartbeat every 10 ms, drives that fall silent after 50 ms (5 × the producer time).
    pub const DEFAULT: Self = Self {
        node: 127,
        heartbeat_ms: 10,
        drive_timeout_ms: 50,
    };
}

/// A CiA 402 drive on the joint's bus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cia402Settings {
    /// The drive's CANopen node id, 1..=127 (unique on its bus across both protocols).
    pub node: u8,
    /// Mode of operation.
    pub mode: Cia402Mode,
    /// Position actual value (0x6064) counts per motor turn (> 0); the gear ratio is the joint's.
    pub counts_per_turn: u32,
    /// The motor's rated torque (0x6076), N·m (> 0): target and actual torque are per mille of it.
    pub rated_torque_nm: f64,
    /// Heartbeat producer time written to the drive's 0x1017 at boot, ms (> 0).
    pub heartbeat_producer_ms: u16,
    /// No heartbeat for longer than this latches `drive-heartbeat-lost` (> the producer time).
    pub heartbeat_timeout: Duration,
    /// Consecutive cycles a TPDO may be missing before `pdo-missing` latches (>= 1; 1: the first missing one).
    pub pdo_miss_cycles: u8,
    /// How long the drive may take from rtd's enable to "operation enabled" before `drive-state` latches: three
    /// transitions (shutdown, switch on, enable operation), each an RPDO applied at the next SYNC and seen in the
    /// TPDO after it, so at least [`MIN_ENABLE_PERIODS`] periods.
    pub enable_timeout: Duration,
    /// rtd's own heartbeat on the bus, which the drive is told to watch; `None`: none is sent or watched.
    pub master: Option<MasterHeartbeat>,
}

/// The fewest periods [`Cia402Settings::enable_timeout`] may be: 3 transitions × 2 cycles each, and 2 to spare.
pub const MIN_ENABLE_PERIODS: u32 = 8;

/// A rule a [`Cia402Settings`] breaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Cia402Problem {
    /// `counts_per_turn` is 0.
    #[error("counts_per_turn must be > 0")]
    CountsPerTurn,
    /// `rated_torque_nm` is not finite and positive.
    #[error("rated_torque_nm must be finite and > 0")]
    RatedTorque,
    /// The heartbeat producer time is 0 or the consumer timeout is not longer than it.
    #[error("need 0 < heartbeat producer time < heartbeat timeout")]
    Heartbeat,
    /// `pdo_miss_cycles` is 0.
    #[error("pdo_miss_cycles must be >= 1")]
    PdoMissCycles,
    /// The enable timeout is zero.
    #[error("enable_timeout must be > 0")]
    EnableTimeout,
}

impl Cia402Settings {
    /// rtd-canopen's boot of this drive at control period `period` (its 0x1006) with `timeouts`: what the daemon
    /// sends at startup and what the configuration checks the drive's EDS against. `None` for a node outside
    /// 1..=127 (the configuration refuses it first).
    #[must_use]
    pub fn boot_config(&self, period: Duration, timeouts: BootTimeouts) -> Option<BootConfig> {
        Some(BootConfig {
            node: NodeId::new(self.node)?,
            mode: self.mode.canopen(),
            sync_period_us: u32::try_from(period.as_micros()).unwrap_or(u32::MAX),
            heartbeat_ms: self.heartbeat_producer_ms,
            master: match self.master {
                Some(m) => Some(MasterWatch {
                    node: NodeId::new(m.node)?,
                    timeout_ms: m.drive_timeout_ms,
                }),
                None => None,
            },
            timeouts,
        })
    }

    /// A CST drive at `node` with the defaults: 4096 counts per turn, 0.5 N·m rated, heartbeat every 10 ms
    /// and a 50 ms consumer timeout, a PDO missing in one cycle latches, 100 ms to reach operation enabled, rtd's
    /// heartbeat [`MasterHeartbeat::DEFAULT`].
    #[must_use]
    pub const fn cst(node: u8) -> Self {
        Self {
            node,
            mode: Cia402Mode::Cst,
            counts_per_turn: 4096,
            rated_torque_nm: 0.5,
            heartbeat_producer_ms: 10,
            heartbeat_timeout: Duration::from_millis(50),
            pdo_miss_cycles: 1,
            enable_timeout: Duration::from_millis(100),
            master: Some(MasterHeartbeat::DEFAULT),
        }
    }

    /// Every rule broken.
    pub fn check(&self, mut report: impl FnMut(Cia402Problem)) {
        if self.counts_per_turn == 0 {
            report(Cia402Problem::CountsPerTurn);
        }
        if !(self.rated_torque_nm.is_finite() && self.rated_torque_nm > 0.0) {
            report(Cia402Problem::RatedTorque);
        }
        let producer = Duration::from_millis(u64::from(self.heartbeat_producer_ms));
        if producer.is_zero() || self.heartbeat_timeout <= producer {
            report(Cia402Problem::Heartbeat);
        }
        if self.pdo_miss_cycles == 0 {
            report(Cia402Problem::PdoMissCycles);
        }
        if self.enable_timeout.is_zero() {
            report(Cia402Problem::EnableTimeout);
        }
    }
}

/// What drives a joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum DriveSettings {
    /// The paper's resolver board and FOC motor board (`JointSettings::resolver_node`, `motor_node`).
    #[default]
    Boards,
    /// A CiA 402 drive (`JointSettings::resolver_node` and `motor_node` both hold its node id).
    Cia402(Cia402Settings),
}

impl DriveSettings {
    /// The CiA 402 drive's settings, if this is one.
    #[must_use]
    pub const fn cia402(&self) -> Option<&Cia402Settings> {
        match self {
            Self::Boards => None,
            Self::Cia402(s) => Some(s),
        }
    }
}
