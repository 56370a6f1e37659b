//! The CiA 402 drive profile: the power state machine's words (controlword commands, statusword
//! states), the modes of operation, rtd's process data (the PDO map both sides use), and the scaling of
//! increments and per-mille torque.
//!
//! - [`Command`] / [`State`]: the words on the wire, decoded both ways;
//! - [`master::PowerMaster`]: the controlword that moves a drive toward what rtd wants;
//! - [`drive::PowerStateMachine`]: the drive's side (the simulated drive runs it);
//! - [`process`]: rtd's PDO map and the cyclic frames' codecs;
//! - [`scaling::Scaling`]: increments ↔ rad, per mille ↔ N·m.
//!
//! What it does not do: the profile's homing, profile-position/velocity/torque modes or the
//! interpolated mode (rtd runs the cyclic synchronous modes), or the quick-stop option codes beyond
//! the default (2: stop, then "switch on disabled").

pub mod drive;
pub mod master;
pub mod process;
pub mod scaling;

/// Controlword bit 0: switch on.
pub const CW_SWITCH_ON: u16 = 1 << 0;
/// Controlword bit 1: enable voltage.
pub const CW_ENABLE_VOLTAGE: u16 = 1 << 1;
/// Controlword bit 2: quick stop (active low: 0 requests the quick stop).
pub const CW_QUICK_STOP: u16 = 1 << 2;
/// Controlword bit 3: enable operation.
pub const CW_ENABLE_OPERATION: u16 = 1 << 3;
/// Controlword bit 7: fault reset (on its rising edge).
pub const CW_FAULT_RESET: u16 = 1 << 7;

/// Statusword bit 4: voltage enabled.
pub const SW_VOLTAGE_ENABLED: u16 = 1 << 4;
/// Statusword bit 7: warning.
pub const SW_WARNING: u16 = 1 << 7;
/// Statusword bit 9: remote (the controlword is obeyed).
pub const SW_REMOTE: u16 = 1 << 9;
/// Statusword bit 10: target reached.
pub const SW_TARGET_REACHED: u16 = 1 << 10;
/// Statusword bit 12 in the cyclic synchronous modes: the drive follows the command value.
pub const SW_FOLLOWS_COMMAND: u16 = 1 << 12;

/// 0x6007 abort connection option code "fault signal": a drive that loses its master (a lost heartbeat) goes
/// to "fault", its torque off, and stays there until a fault reset. What rtd writes at boot.
pub const ABORT_CONNECTION_FAULT: i16 = 1;
/// 0x6007 "disable voltage": the power stage off, no fault.
pub const ABORT_CONNECTION_DISABLE: i16 = 2;
/// 0x6007 "quick stop".
pub const ABORT_CONNECTION_QUICK_STOP: i16 = 3;
/// The EMCY error code of a heartbeat consumer's timeout (CiA 301: life guard or heartbeat error).
pub const EMCY_HEARTBEAT_ERROR: u16 = 0x8130;

/// A controlword command (CiA 402 Table 25).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Command {
    /// Shutdown: to "ready to switch on" (transitions 2, 6, 8).
    Shutdown,
    /// Switch on: to "switched on" (3); from "operation enabled" this is "disable operation" (5).
    SwitchOn,
    /// Switch on + enable operation: to "operation enabled" (4; 3 then 4 from "ready to switch on").
    EnableOperation,
    /// Disable voltage: to "switch on disabled" (7, 9, 10, 12).
    DisableVoltage,
    /// Quick stop: "operation enabled" to "quick stop active" (11), others to "switch on disabled".
    QuickStop,
    /// Fault reset (its rising edge): "fault" to "switch on disabled" (15).
    FaultReset,
}

impl Command {
    /// The controlword rtd sends for it.
    #[must_use]
    pub const fn word(self) -> u16 {
        match self {
            Command::Shutdown => CW_ENABLE_VOLTAGE | CW_QUICK_STOP,
            Command::SwitchOn => CW_SWITCH_ON | CW_ENABLE_VOLTAGE | CW_QUICK_STOP,
            Command::EnableOperation => {
                CW_SWITCH_ON | CW_ENABLE_VOLTAGE | CW_QUICK_STOP | CW_ENABLE_OPERATION
            }
            Command::DisableVoltage => 0,
            Command::QuickStop => CW_ENABLE_VOLTAGE,
            Command::FaultReset => CW_FAULT_RESET,
        }
    }

    /// The command a controlword carries (bits 0-3 and 7 as CiA 402 Table 25 reads them; the fault
    /// reset is the edge of bit 7, so it needs the previous word).
    #[must_use]
    pub const fn decode(word: u16, previous: u16) -> Command {
        if word & CW_FAULT_RESET != 0 && previous & CW_FAULT_RESET == 0 {
            return Command::FaultReset;
        }
        if word & CW_ENABLE_VOLTAGE == 0 {
            Command::DisableVoltage
        } else if word & CW_QUICK_STOP == 0 {
            Command::QuickStop
        } else if word & CW_SWITCH_ON == 0 {
            Command::Shutdown
        } else if word & CW_ENABLE_OPERATION == 0 {
            Command::SwitchOn
        } else {
            Command::EnableOperation
        }
    }

    /// The command's name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Command::Shutdown => "shutdown",
            Command::SwitchOn => "switch on",
            Command::EnableOperation => "enable operation",
            Command::DisableVoltage => "disable voltage",
            Command::QuickStop => "quick stop",
            Command::FaultReset => "fault reset",
        }
    }
}

/// A state of the power state machine (CiA 402 Figure 6), as the statusword shows it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum State {
    /// Not ready to switch on (self-test; the drive moves on by itself).
    NotReadyToSwitchOn,
    /// Switch on disabled (no high voltage to the motor).
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on (power stage ready, no torque).
    SwitchedOn,
    /// Operation enabled: the drive follows its targets.
    OperationEnabled,
    /// Quick stop active.
    QuickStopActive,
    /// Fault reaction active.
    FaultReactionActive,
    /// Fault: latched until a fault reset.
    Fault,
}

impl State {
    /// The state a statusword shows (CiA 402 Table 30's masks), `None` for a pattern it defines not.
    #[must_use]
    pub const fn from_statusword(sw: u16) -> Option<State> {
        Some(match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => State::NotReadyToSwitchOn,
            (0x40, _) => State::SwitchOnDisabled,
            (0x0F, _) => State::FaultReactionActive,
            (0x08, _) => State::Fault,
            (_, 0x21) => State::ReadyToSwitchOn,
            (_, 0x23) => State::SwitchedOn,
            (_, 0x27) => State::OperationEnabled,
            (_, 0x07) => State::QuickStopActive,
            _ => return None,
        })
    }

    /// The state's bits 0-3, 5 and 6 of the statusword (bit 4, 7, 9 and up are the drive's to add).
    #[must_use]
    pub const fn statusword_bits(self) -> u16 {
        match self {
            State::NotReadyToSwitchOn => 0x00,
            State::SwitchOnDisabled => 0x40,
            State::ReadyToSwitchOn => 0x21,
            State::SwitchedOn => 0x23,
            State::OperationEnabled => 0x27,
            State::QuickStopActive => 0x07,
            State::FaultReactionActive => 0x0F,
            State::Fault => 0x08,
        }
    }

    /// The state's name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            State::NotReadyToSwitchOn => "not ready to switch on",
            State::SwitchOnDisabled => "switch on disabled",
            State::ReadyToSwitchOn => "ready to switch on",
            State::SwitchedOn => "switched on",
            State::OperationEnabled => "operation enabled",
            State::QuickStopActive => "quick stop active",
            State::FaultReactionActive => "fault reaction active",
            State::Fault => "fault",
        }
    }
}

/// A mode of operation (object 0x6060 / 0x6061). rtd runs the three cyclic synchronous ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Cyclic synchronous position (8): the drive closes the position loop.
    CyclicSyncPosition = 8,
    /// Cyclic synchronous velocity (9).
    CyclicSyncVelocity = 9,
    /// Cyclic synchronous torque (10): rtd's μ loop commands the torque.
    CyclicSyncTorque = 10,
}

impl Mode {
    /// The mode of a 0x6060/0x6061 value, `None` for a mode rtd does not run.
    #[must_use]
    pub const fn from_raw(raw: i8) -> Option<Mode> {
        Some(match raw {
            8 => Mode::CyclicSyncPosition,
            9 => Mode::CyclicSyncVelocity,
            10 => Mode::CyclicSyncTorque,
            _ => return None,
        })
    }

    /// The object value.
    #[must_use]
    pub const fn raw(self) -> i8 {
        self as i8
    }

    /// The mode's short name (CSP, CSV, CST).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Mode::CyclicSyncPosition => "CSP",
            Mode::CyclicSyncVelocity => "CSV",
            Mode::CyclicSyncTorque => "CST",
        }
    }
}

#[cfg(test)]
mod tests;
