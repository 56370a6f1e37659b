//! The objects rtd reads, writes or maps, once: index, name, data type and how PDOs may carry them.
//! The boot sequence's errors, the EDS check and the simulated drive's dictionary all take them from
//! here.
//!
//! What it does not hold: values (a drive's dictionary holds those) or objects rtd never touches.

use core::fmt;

/// An object dictionary entry's address: index and sub-index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Addr {
    /// The index (0x1000..=0x9FFF for the communication, manufacturer and profile areas).
    pub index: u16,
    /// The sub-index.
    pub sub: u8,
}

impl Addr {
    /// `index:sub`.
    #[must_use]
    pub const fn new(index: u16, sub: u8) -> Addr {
        Addr { index, sub }
    }
}

impl fmt::Display for Addr {
    /// `0x6060:00`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#06x}:{:02x}", self.index, self.sub)
    }
}

/// A CiA 301 data type, by its code (object 0x0001..=0x001B of the data-type area).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DataType {
    /// BOOLEAN (0x0001).
    Boolean = 0x01,
    /// INTEGER8 (0x0002).
    Integer8 = 0x02,
    /// INTEGER16 (0x0003).
    Integer16 = 0x03,
    /// INTEGER32 (0x0004).
    Integer32 = 0x04,
    /// UNSIGNED8 (0x0005).
    Unsigned8 = 0x05,
    /// UNSIGNED16 (0x0006).
    Unsigned16 = 0x06,
    /// UNSIGNED32 (0x0007).
    Unsigned32 = 0x07,
    /// REAL32 (0x0008).
    Real32 = 0x08,
    /// VISIBLE_STRING (0x0009).
    VisibleString = 0x09,
    /// OCTET_STRING (0x000A).
    OctetString = 0x0A,
    /// DOMAIN (0x000F).
    Domain = 0x0F,
    /// INTEGER64 (0x0015).
    Integer64 = 0x15,
    /// UNSIGNED64 (0x001B).
    Unsigned64 = 0x1B,
}

impl DataType {
    /// The type for its code, `None` for one rtd does not know.
    #[must_use]
    pub const fn from_code(code: u16) -> Option<DataType> {
        Some(match code {
            0x01 => DataType::Boolean,
            0x02 => DataType::Integer8,
            0x03 => DataType::Integer16,
            0x04 => DataType::Integer32,
            0x05 => DataType::Unsigned8,
            0x06 => DataType::Unsigned16,
            0x07 => DataType::Unsigned32,
            0x08 => DataType::Real32,
            0x09 => DataType::VisibleString,
            0x0A => DataType::OctetString,
            0x0F => DataType::Domain,
            0x15 => DataType::Integer64,
            0x1B => DataType::Unsigned64,
            _ => return None,
        })
    }

    /// Its width in bits (what a PDO mapping entry states), `None` for strings and domains.
    #[must_use]
    pub const fn bits(self) -> Option<u8> {
        Some(match self {
            DataType::Boolean | DataType::Integer8 | DataType::Unsigned8 => 8,
            DataType::Integer16 | DataType::Unsigned16 => 16,
            DataType::Integer32 | DataType::Unsigned32 | DataType::Real32 => 32,
            DataType::Integer64 | DataType::Unsigned64 => 64,
            DataType::VisibleString | DataType::OctetString | DataType::Domain => return None,
        })
    }

    /// CiA 301's name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            DataType::Boolean => "BOOLEAN",
            DataType::Integer8 => "INTEGER8",
            DataType::Integer16 => "INTEGER16",
            DataType::Integer32 => "INTEGER32",
            DataType::Unsigned8 => "UNSIGNED8",
            DataType::Unsigned16 => "UNSIGNED16",
            DataType::Unsigned32 => "UNSIGNED32",
            DataType::Real32 => "REAL32",
            DataType::VisibleString => "VISIBLE_STRING",
            DataType::OctetString => "OCTET_STRING",
            DataType::Domain => "DOMAIN",
            DataType::Integer64 => "INTEGER64",
            DataType::Unsigned64 => "UNSIGNED64",
        }
    }
}

/// Which PDOs may carry an object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mapping {
    /// Not PDO-mappable (SDO only).
    None,
    /// Mappable into an RPDO (master to drive).
    Rpdo,
    /// Mappable into a TPDO (drive to master).
    Tpdo,
}

/// One variable rtd uses: its address, name, type and mapping.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variable {
    /// Index and sub-index.
    pub addr: Addr,
    /// Its name (CiA 301 / CiA 402).
    pub name: &'static str,
    /// Its data type.
    pub data_type: DataType,
    /// Which PDO direction rtd maps it in.
    pub mapping: Mapping,
}

const fn var(index: u16, sub: u8, name: &'static str, data_type: DataType, mapping: Mapping) -> Variable {
    Variable {
        addr: Addr::new(index, sub),
        name,
        data_type,
        mapping,
    }
}

/// Device type (the low 16 bits are the device profile: 402 for a drive).
pub const DEVICE_TYPE: Variable = var(0x1000, 0, "device type", DataType::Unsigned32, Mapping::None);
/// Error register.
pub const ERROR_REGISTER: Variable = var(0x1001, 0, "error register", DataType::Unsigned8, Mapping::None);
/// COB-ID SYNC.
pub const COB_ID_SYNC: Variable = var(0x1005, 0, "COB-ID SYNC", DataType::Unsigned32, Mapping::None);
/// Communication cycle period, µs.
pub const CYCLE_PERIOD: Variable = var(
    0x1006,
    0,
    "communication cycle period",
    DataType::Unsigned32,
    Mapping::None,
);
/// Producer heartbeat time, ms.
pub const HEARTBEAT_TIME: Variable = var(
    0x1017,
    0,
    "producer heartbeat time",
    DataType::Unsigned16,
    Mapping::None,
);
/// Consumer heartbeat time, entry 1: the watched node in bits 16..=22, the time in ms in bits 0..=15 (CiA 301;
/// see [`crate::heartbeat::consumer_entry`]).
pub const CONSUMER_HEARTBEAT_TIME: Variable = var(
    0x1016,
    1,
    "consumer heartbeat time",
    DataType::Unsigned32,
    Mapping::None,
);
/// CiA 402 abort connection option code: what the drive does when it loses its master (a lost heartbeat):
/// 0 nothing, 1 fault, 2 disable voltage, 3 quick stop ([`crate::cia402::ABORT_CONNECTION_FAULT`]).
pub const ABORT_CONNECTION: Variable = var(
    0x6007,
    0,
    "abort connection option code",
    DataType::Integer16,
    Mapping::None,
);
/// CiA 402 controlword.
pub const CONTROLWORD: Variable = var(0x6040, 0, "controlword", DataType::Unsigned16, Mapping::Rpdo);
/// CiA 402 statusword.
pub const STATUSWORD: Variable = var(0x6041, 0, "statusword", DataType::Unsigned16, Mapping::Tpdo);
/// Modes of operation (CST 10, CSP 8, CSV 9).
pub const MODES_OF_OPERATION: Variable =
    var(0x6060, 0, "modes of operation", DataType::Integer8, Mapping::Rpdo);
/// Modes of operation display.
pub const MODES_DISPLAY: Variable = var(
    0x6061,
    0,
    "modes of operation display",
    DataType::Integer8,
    Mapping::Tpdo,
);
/// Position actual value, increments.
pub const POSITION_ACTUAL: Variable = var(
    0x6064,
    0,
    "position actual value",
    DataType::Integer32,
    Mapping::Tpdo,
);
/// Velocity actual value, increments per second.
pub const VELOCITY_ACTUAL: Variable = var(
    0x606C,
    0,
    "velocity actual value",
    DataType::Integer32,
    Mapping::Tpdo,
);
/// Target torque, per mille of rated torque.
pub const TARGET_TORQUE: Variable = var(0x6071, 0, "target torque", DataType::Integer16, Mapping::Rpdo);
/// Rated torque, mN·m.
pub const RATED_TORQUE: Variable = var(
    0x6076,
    0,
    "motor rated torque",
    DataType::Unsigned32,
    Mapping::None,
);
/// Torque actual value, per mille of rated torque.
pub const TORQUE_ACTUAL: Variable = var(
    0x6077,
    0,
    "torque actual value",
    DataType::Integer16,
    Mapping::Tpdo,
);
/// Target position, increments.
pub const TARGET_POSITION: Variable = var(0x607A, 0, "target position", DataType::Integer32, Mapping::Rpdo);
/// Target velocity, increments per second.
pub const TARGET_VELOCITY: Variable = var(0x60FF, 0, "target velocity", DataType::Integer32, Mapping::Rpdo);
/// Position encoder resolution: encoder increments (sub 1) per motor revolutions (sub 2).
pub const ENCODER_INCREMENTS: Variable = var(
    0x608F,
    1,
    "position encoder resolution: encoder increments",
    DataType::Unsigned32,
    Mapping::None,
);
/// Position encoder resolution: motor revolutions.
pub const ENCODER_MOTOR_REVS: Variable = var(
    0x608F,
    2,
    "position encoder resolution: motor revolutions",
    DataType::Unsigned32,
    Mapping::None,
);
/// Gear ratio: motor revolutions (sub 1) per shaft revolutions (sub 2).
pub const GEAR_MOTOR_REVS: Variable = var(
    0x6091,
    1,
    "gear ratio: motor revolutions",
    DataType::Unsigned32,
    Mapping::None,
);
/// Gear ratio: shaft revolutions.
pub const GEAR_SHAFT_REVS: Variable = var(
    0x6091,
    2,
    "gear ratio: shaft revolutions",
    DataType::Unsigned32,
    Mapping::None,
);

/// Every variable of the table above.
pub const VARIABLES: &[Variable] = &[
    DEVICE_TYPE,
    ERROR_REGISTER,
    COB_ID_SYNC,
    CYCLE_PERIOD,
    HEARTBEAT_TIME,
    CONSUMER_HEARTBEAT_TIME,
    ABORT_CONNECTION,
    CONTROLWORD,
    STATUSWORD,
    MODES_OF_OPERATION,
    MODES_DISPLAY,
    POSITION_ACTUAL,
    VELOCITY_ACTUAL,
    TARGET_TORQUE,
    RATED_TORQUE,
    TORQUE_ACTUAL,
    TARGET_POSITION,
    TARGET_VELOCITY,
    ENCODER_INCREMENTS,
    ENCODER_MOTOR_REVS,
    GEAR_MOTOR_REVS,
    GEAR_SHAFT_REVS,
];

/// The variable at `addr`, if rtd knows it.
#[must_use]
pub fn variable(addr: Addr) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.addr == addr)
}

/// RPDO 1..=4 communication parameter (0x1400 + n - 1): sub 1 COB-ID, sub 2 transmission type.
pub const RPDO_COMM: u16 = 0x1400;
/// RPDO 1..=4 mapping parameter (0x1600 + n - 1): sub 0 count, subs 1..=8 entries.
pub const RPDO_MAP: u16 = 0x1600;
/// TPDO 1..=4 communication parameter (0x1800 + n - 1).
pub const TPDO_COMM: u16 = 0x1800;
/// TPDO 1..=4 mapping parameter (0x1A00 + n - 1).
pub const TPDO_MAP: u16 = 0x1A00;

const PDO_NAMES: [&str; 16] = [
    "RPDO 1 communication parameter",
    "RPDO 2 communication parameter",
    "RPDO 3 communication parameter",
    "RPDO 4 communication parameter",
    "RPDO 1 mapping parameter",
    "RPDO 2 mapping parameter",
    "RPDO 3 mapping parameter",
    "RPDO 4 mapping parameter",
    "TPDO 1 communication parameter",
    "TPDO 2 communication parameter",
    "TPDO 3 communication parameter",
    "TPDO 4 communication parameter",
    "TPDO 1 mapping parameter",
    "TPDO 2 mapping parameter",
    "TPDO 3 mapping parameter",
    "TPDO 4 mapping parameter",
];

/// The name of the object or entry at `addr`, if rtd knows it: a variable's name, or a PDO parameter's
/// record name (see [`Described`] for the sub-index's part).
#[must_use]
pub fn name(addr: Addr) -> Option<&'static str> {
    if let Some(v) = variable(addr) {
        return Some(v.name);
    }
    let slot = match addr.index {
        0x1400..=0x1403 => addr.index - 0x1400,
        0x1600..=0x1603 => addr.index - 0x1600 + 4,
        0x1800..=0x1803 => addr.index - 0x1800 + 8,
        0x1A00..=0x1A03 => addr.index - 0x1A00 + 12,
        _ => return None,
    };
    PDO_NAMES.get(usize::from(slot)).copied()
}

/// An address with its name, for messages: `0x1600:01 (RPDO 1 mapping parameter, mapped object 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Described(pub Addr);

impl fmt::Display for Described {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let addr = self.0;
        write!(
            f,
            "{addr} ({}",
            name(addr).unwrap_or("an object rtd does not name")
        )?;
        match (addr.index, addr.sub) {
            (0x1400..=0x1403 | 0x1800..=0x1803, 1) => f.write_str(", COB-ID")?,
            (0x1400..=0x1403 | 0x1800..=0x1803, 2) => f.write_str(", transmission type")?,
            (0x1600..=0x1603 | 0x1A00..=0x1A03, 0) => f.write_str(", number of mapped objects")?,
            (0x1600..=0x1603 | 0x1A00..=0x1A03, s) => write!(f, ", mapped object {s}")?,
            _ => {}
        }
        f.write_str(")")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_types() {
        assert_eq!(
            Described(Addr::new(0x1600, 1)).to_string(),
            "0x1600:01 (RPDO 1 mapping parameter, mapped object 1)"
        );
        assert_eq!(
            Described(Addr::new(0x1801, 2)).to_string(),
            "0x1801:02 (TPDO 2 communication parameter, transmission type)"
        );
        assert_eq!(
            Described(MODES_OF_OPERATION.addr).to_string(),
            "0x6060:00 (modes of operation)"
        );
        assert_eq!(name(Addr::new(0x2000, 0)), None);
        for (i, v) in VARIABLES.iter().enumerate() {
            assert!(
                VARIABLES.iter().skip(i + 1).all(|w| w.addr != v.addr),
                "{} twice",
                v.addr
            );
            assert_eq!(DataType::from_code(v.data_type as u16), Some(v.data_type));
        }
        assert_eq!(DataType::Integer16.bits(), Some(16));
    }
}
