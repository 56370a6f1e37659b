//! The motor control board's messages: command (daemon -> board), status and health (board -> daemon).
//!
//! The board runs FOC with PI(D) current loops (i_d held at 0) and takes an i_q set-point. It is the
//! last line of defence when the daemon dies: every command carries a watchdog timeout, and a board
//! whose watchdog expires (no valid command for `watchdog_ms`) sets i_q to zero, disables the bridge,
//! latches [`MotorFaults::WATCHDOG_EXPIRED`] and reports [`MotorState::Fault`].

use super::bits::bit_set;
use super::error::Signal;
use super::scaling::{
    CURRENT_A_PER_LSB, TEMPERATURE_C_PER_LSB, VBUS_V_PER_LSB, from_i16, from_u16, to_i16, to_u16,
};
use super::{DecodeError, EncodeError, FRAME_LEN, MessageKind, NodeId, seal};
use crate::frame::CanFrame;

/// Motor command byte 4: bit 0 requests the power stage enabled.
pub const CMD_FLAG_ENABLE: u8 = 0x01;
/// Motor command byte 4: bit 1 asks the board to clear its latched faults (edge not required; the board
/// clears on every command with the bit set whose fault causes are gone).
pub const CMD_FLAG_CLEAR_FAULTS: u8 = 0x02;

/// i_q set-point and keep-alive for one motor board. Sent once per period, after the SYNC.
///
/// Wire layout (DLC 8, little-endian): bytes 0-1 `iq` (i16, 0.001 A), bytes 2-3 `watchdog_ms` (u16, ms),
/// byte 4 flags (bit 0 enable, bit 1 clear faults, bits 2-7 reserved 0), byte 5 reserved 0,
/// byte 6 counter, byte 7 CRC-8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorCommand {
    /// Quadrature-current set-point, A, ±32.767 (saturating; NaN is an encode error). Ignored unless `enable`.
    pub iq_a: f32,
    /// Request the power stage enabled; `false` disables it (current to zero, bridge off).
    pub enable: bool,
    /// Ask the board to clear latched faults whose causes are gone.
    pub clear_faults: bool,
    /// Command watchdog, ms, 0..=65535: the board disables itself and latches
    /// [`MotorFaults::WATCHDOG_EXPIRED`] if no valid command arrives for this long. 0 means "already
    /// expired" (the board never drives the motor); a watchdog cannot be switched off.
    pub watchdog_ms: u16,
    /// Rolling counter, incremented by one (wrapping) per command sent to this board.
    pub counter: u8,
}

impl MotorCommand {
    /// The frame for motor board `node`.
    ///
    /// # Errors
    /// [`EncodeError::NotANumber`] if `iq_a` is NaN.
    pub fn encode(&self, node: NodeId) -> Result<CanFrame, EncodeError> {
        let [i0, i1] = to_i16(self.iq_a, CURRENT_A_PER_LSB, Signal::IqCommand)?.to_le_bytes();
        let [w0, w1] = self.watchdog_ms.to_le_bytes();
        let mut flags = 0;
        if self.enable {
            flags |= CMD_FLAG_ENABLE;
        }
        if self.clear_faults {
            flags |= CMD_FLAG_CLEAR_FAULTS;
        }
        let data = [i0, i1, w0, w1, flags, 0, self.counter, 0];
        Ok(seal(MessageKind::MotorCommand.cob_id(node), data, FRAME_LEN))
    }

    pub(crate) fn decode_body(d: &[u8; 8]) -> MotorCommand {
        let [i0, i1, w0, w1, flags, _, counter, _] = *d;
        MotorCommand {
            iq_a: from_i16(i16::from_le_bytes([i0, i1]), CURRENT_A_PER_LSB),
            enable: flags & CMD_FLAG_ENABLE != 0,
            clear_faults: flags & CMD_FLAG_CLEAR_FAULTS != 0,
            watchdog_ms: u16::from_le_bytes([w0, w1]),
            counter,
        }
    }
}

/// The motor board's power-stage state (CiA 402 reduced to what the daemon needs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum MotorState {
    /// Bridge off, no current (after power-up and after `enable = false`).
    #[default]
    Disabled = 0,
    /// Bridge on, i_q follows the command.
    Enabled = 1,
    /// A fault is latched; bridge off until cleared. See [`MotorStatus::faults`].
    Fault = 2,
}

impl MotorState {
    /// The wire value (byte 4 of [`MotorStatus`]).
    #[must_use]
    pub const fn raw(self) -> u8 {
        self as u8
    }

    /// The state for a wire value, `None` for 3..=255.
    #[must_use]
    pub const fn from_raw(raw: u8) -> Option<MotorState> {
        match raw {
            0 => Some(MotorState::Disabled),
            1 => Some(MotorState::Enabled),
            2 => Some(MotorState::Fault),
            _ => None,
        }
    }
}

bit_set! {
    /// Latched fault bits of the motor board (byte 5 of [`MotorStatus`]). Bits stay set until a command
    /// with `clear_faults` arrives and the cause is gone.
    pub struct MotorFaults;
    /// Phase current exceeded the board's hardware or software limit.
    OVER_CURRENT = 0, "over-current";
    /// DC bus voltage above the board's maximum (regeneration, supply fault).
    OVER_VOLTAGE = 1, "over-voltage";
    /// DC bus voltage below the board's minimum.
    UNDER_VOLTAGE = 2, "under-voltage";
    /// Power stage or winding temperature above its limit.
    OVER_TEMPERATURE = 3, "over-temperature";
    /// No valid command within the commanded watchdog time.
    WATCHDOG_EXPIRED = 4, "watchdog expired";
    /// The gate driver reported a fault (desaturation, under-voltage lockout, shoot-through protection).
    DRIVER_FAULT = 5, "driver fault";
    /// A command was rejected (bad CRC, repeated or skipped counter beyond the board's tolerance).
    COMMAND_ERROR = 6, "command error";
    /// Board-internal fault (current-sense offset calibration, ADC, self-test).
    INTERNAL = 7, "internal";
}

/// The motor board's answer to every SYNC: measured currents, state and faults.
///
/// Wire layout (DLC 8, little-endian): bytes 0-1 measured `iq` (i16, 0.001 A), bytes 2-3 measured `id`
/// (i16, 0.001 A), byte 4 state (0 disabled, 1 enabled, 2 fault), byte 5 fault bits, byte 6 counter,
/// byte 7 CRC-8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorStatus {
    /// Measured quadrature current, A, ±32.767.
    pub iq_a: f32,
    /// Measured direct-axis current, A, ±32.767 (held at 0 by the board's i_d loop).
    pub id_a: f32,
    /// Power-stage state.
    pub state: MotorState,
    /// Latched faults.
    pub faults: MotorFaults,
    /// Rolling counter, incremented by one (wrapping) per status frame.
    pub counter: u8,
}

impl MotorStatus {
    /// The frame motor board `node` sends.
    ///
    /// # Errors
    /// [`EncodeError::NotANumber`] if `iq_a` or `id_a` is NaN.
    pub fn encode(&self, node: NodeId) -> Result<CanFrame, EncodeError> {
        let [q0, q1] = to_i16(self.iq_a, CURRENT_A_PER_LSB, Signal::IqMeasured)?.to_le_bytes();
        let [d0, d1] = to_i16(self.id_a, CURRENT_A_PER_LSB, Signal::IdMeasured)?.to_le_bytes();
        let data = [
            q0,
            q1,
            d0,
            d1,
            self.state.raw(),
            self.faults.bits(),
            self.counter,
            0,
        ];
        Ok(seal(MessageKind::MotorStatus.cob_id(node), data, FRAME_LEN))
    }

    pub(crate) fn decode_body(id: u16, d: &[u8; 8]) -> Result<MotorStatus, DecodeError> {
        let [q0, q1, d0, d1, state, faults, counter, _] = *d;
        Ok(MotorStatus {
            iq_a: from_i16(i16::from_le_bytes([q0, q1]), CURRENT_A_PER_LSB),
            id_a: from_i16(i16::from_le_bytes([d0, d1]), CURRENT_A_PER_LSB),
            state: MotorState::from_raw(state).ok_or(DecodeError::BadMotorState { id, raw: state })?,
            faults: MotorFaults::from_bits(faults),
            counter,
        })
    }
}

/// Slow telemetry of the motor board, sent in answer to every [`super::HEALTH_EVERY_SYNCS`]-th SYNC
/// (see [`super::health_due`]).
///
/// Wire layout (DLC 8, little-endian): bytes 0-1 `vbus` (u16, 0.01 V), bytes 2-3 `temperature`
/// (i16, 0.1 °C), bytes 4-5 reserved 0, byte 6 counter, byte 7 CRC-8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorHealth {
    /// DC bus voltage, V, 0..=655.35 (saturating).
    pub vbus_v: f32,
    /// Hottest of power stage and winding temperature, °C, ±3276.7 (saturating).
    pub temperature_c: f32,
    /// Rolling counter, incremented by one (wrapping) per health frame.
    pub counter: u8,
}

impl MotorHealth {
    /// The frame motor board `node` sends.
    ///
    /// # Errors
    /// [`EncodeError::NotANumber`] if `vbus_v` or `temperature_c` is NaN.
    pub fn encode(&self, node: NodeId) -> Result<CanFrame, EncodeError> {
        let [v0, v1] = to_u16(self.vbus_v, VBUS_V_PER_LSB, Signal::BusVoltage)?.to_le_bytes();
        let [t0, t1] = to_i16(self.temperature_c, TEMPERATURE_C_PER_LSB, Signal::Temperature)?.to_le_bytes();
        let data = [v0, v1, t0, t1, 0, 0, self.counter, 0];
        Ok(seal(MessageKind::MotorHealth.cob_id(node), data, FRAME_LEN))
    }

    pub(crate) fn decode_body(d: &[u8; 8]) -> MotorHealth {
        let [v0, v1, t0, t1, _, _, counter, _] = *d;
        MotorHealth {
            vbus_v: from_u16(u16::from_le_bytes([v0, v1]), VBUS_V_PER_LSB),
            temperature_c: from_i16(i16::from_le_bytes([t0, t1]), TEMPERATURE_C_PER_LSB),
            counter,
        }
    }
}
