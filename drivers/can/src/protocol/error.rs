//! Errors of the codecs. Both are `Copy` and carry values, never strings: they are produced on the RT path.

/// A scaled signal of the protocol, named in [`EncodeError`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Signal {
    /// `MotorCommand::iq_a`.
    IqCommand,
    /// `MotorStatus::iq_a`.
    IqMeasured,
    /// `MotorStatus::id_a`.
    IdMeasured,
    /// `MotorHealth::vbus_v`.
    BusVoltage,
    /// `MotorHealth::temperature_c`.
    Temperature,
}

impl core::fmt::Display for Signal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Signal::IqCommand => "i_q command",
            Signal::IqMeasured => "measured i_q",
            Signal::IdMeasured => "measured i_d",
            Signal::BusVoltage => "DC bus voltage",
            Signal::Temperature => "temperature",
        })
    }
}

/// Why a message could not be encoded. Out-of-range values saturate and are not errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// The signal's value was NaN, which has no raw representation.
    #[error("cannot encode {0}: value is NaN")]
    NotANumber(Signal),
}

/// Why a frame is not a valid protocol message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The identifier is not one the protocol uses (foreign traffic, or node id 0 on a node message).
    #[error("CAN id {0:#05x} is not a joint-board protocol id")]
    UnknownId(u16),
    /// The frame has the wrong data length code for its id.
    #[error("CAN id {id:#05x}: length {actual}, expected {expected}")]
    BadLength {
        /// The frame's identifier.
        id: u16,
        /// The DLC this message must have.
        expected: u8,
        /// The DLC received.
        actual: u8,
    },
    /// The CRC-8 in the last byte does not match the frame.
    #[error("CAN id {id:#05x}: CRC {actual:#04x}, expected {expected:#04x}")]
    BadCrc {
        /// The frame's identifier.
        id: u16,
        /// The CRC computed over the received id and bytes.
        expected: u8,
        /// The CRC byte received.
        actual: u8,
    },
    /// The motor state byte holds a value that names no [`super::MotorState`].
    #[error("CAN id {id:#05x}: invalid motor state {raw}")]
    BadMotorState {
        /// The frame's identifier.
        id: u16,
        /// The state byte received.
        raw: u8,
    },
}
