//! SDO abort codes (CiA 301, 7.2.4.3.17) with their names: the one table rtd's errors quote.

use core::fmt;

/// An SDO abort code (u32 on the wire, little-endian in bytes 4..8 of the abort frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct AbortCode(pub u32);

/// Every abort code CiA 301 defines, with its meaning.
pub const ABORT_CODES: &[(u32, &str)] = &[
    (0x0503_0000, "toggle bit not alternated"),
    (0x0504_0000, "SDO protocol timed out"),
    (
        0x0504_0001,
        "client/server command specifier not valid or unknown",
    ),
    (0x0504_0002, "invalid block size"),
    (0x0504_0003, "invalid sequence number"),
    (0x0504_0004, "CRC error"),
    (0x0504_0005, "out of memory"),
    (0x0601_0000, "unsupported access to an object"),
    (0x0601_0001, "attempt to read a write only object"),
    (0x0601_0002, "attempt to write a read only object"),
    (0x0602_0000, "object does not exist in the object dictionary"),
    (0x0604_0041, "object cannot be mapped to the PDO"),
    (
        0x0604_0042,
        "the number and length of the objects to be mapped would exceed PDO length",
    ),
    (0x0604_0043, "general parameter incompatibility reason"),
    (0x0604_0047, "general internal incompatibility in the device"),
    (0x0606_0000, "access failed due to a hardware error"),
    (
        0x0607_0010,
        "data type does not match, length of service parameter does not match",
    ),
    (
        0x0607_0012,
        "data type does not match, length of service parameter too high",
    ),
    (
        0x0607_0013,
        "data type does not match, length of service parameter too low",
    ),
    (0x0609_0011, "sub-index does not exist"),
    (0x0609_0030, "invalid value for parameter (download only)"),
    (0x0609_0031, "value of parameter written too high (download only)"),
    (0x0609_0032, "value of parameter written too low (download only)"),
    (0x0609_0036, "maximum value is less than minimum value"),
    (0x060A_0023, "resource not available: SDO connection"),
    (0x0800_0000, "general error"),
    (
        0x0800_0020,
        "data cannot be transferred or stored to the application",
    ),
    (
        0x0800_0021,
        "data cannot be transferred or stored to the application because of local control",
    ),
    (
        0x0800_0022,
        "data cannot be transferred or stored to the application because of the present device state",
    ),
    (
        0x0800_0023,
        "object dictionary dynamic generation fails or no object dictionary is present",
    ),
    (0x0800_0024, "no data available"),
];

impl AbortCode {
    /// Toggle bit not alternated.
    pub const TOGGLE: AbortCode = AbortCode(0x0503_0000);
    /// SDO protocol timed out.
    pub const TIMEOUT: AbortCode = AbortCode(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const BAD_COMMAND: AbortCode = AbortCode(0x0504_0001);
    /// Out of memory (a segmented transfer longer than the buffer).
    pub const OUT_OF_MEMORY: AbortCode = AbortCode(0x0504_0005);
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: AbortCode = AbortCode(0x0601_0000);
    /// Attempt to read a write only object.
    pub const WRITE_ONLY: AbortCode = AbortCode(0x0601_0001);
    /// Attempt to write a read only object.
    pub const READ_ONLY: AbortCode = AbortCode(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: AbortCode = AbortCode(0x0602_0000);
    /// Object cannot be mapped to the PDO.
    pub const NOT_MAPPABLE: AbortCode = AbortCode(0x0604_0041);
    /// The number and length of the objects to be mapped would exceed PDO length.
    pub const PDO_TOO_LONG: AbortCode = AbortCode(0x0604_0042);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: AbortCode = AbortCode(0x0607_0010);
    /// Sub-index does not exist.
    pub const NO_SUBINDEX: AbortCode = AbortCode(0x0609_0011);
    /// Invalid value for parameter (download only).
    pub const INVALID_VALUE: AbortCode = AbortCode(0x0609_0030);
    /// General error.
    pub const GENERAL: AbortCode = AbortCode(0x0800_0000);
    /// Data cannot be transferred or stored because of the present device state.
    pub const DEVICE_STATE: AbortCode = AbortCode(0x0800_0022);

    /// The meaning CiA 301 gives the code, `None` for a code it does not define (manufacturer codes).
    #[must_use]
    pub fn name(self) -> Option<&'static str> {
        ABORT_CODES.iter().find(|(c, _)| *c == self.0).map(|&(_, n)| n)
    }
}

impl fmt::Display for AbortCode {
    /// `0x06090030 (invalid value for parameter (download only))`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:#010x} ({})",
            self.0,
            self.name().unwrap_or("not a CiA 301 abort code")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_named() {
        for (i, (c, _)) in ABORT_CODES.iter().enumerate() {
            assert!(
                ABORT_CODES.iter().skip(i + 1).all(|(d, _)| d != c),
                "{c:#x} twice"
            );
        }
        assert_eq!(
            AbortCode::NO_OBJECT.name(),
            Some("object does not exist in the object dictionary")
        );
        assert_eq!(
            AbortCode(0x0609_0030).to_string(),
            "0x06090030 (invalid value for parameter (download only))"
        );
        assert_eq!(AbortCode(0x1234_5678).name(), None);
    }
}
