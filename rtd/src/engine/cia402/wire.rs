//! The CANopen frames a CiA 402 joint exchanges in the cycle, in the PDO map rtd writes at boot, and the power
//! state machine's words: COB-IDs (CiA 301's predefined connection set), the TPDO and RPDO layouts, EMCY,
//! heartbeat, SYNC, the statusword's states and the controlwords.
//!
//! The PDO map is the master's choice (rtd writes it to 0x1600/0x1A00.. at boot), so its layout is stated once
//! here and used by the cycle, the boot and the bus budget. Pure functions of bytes; no time, no I/O, no state.
//! Generic CANopen (SDO, NMT, EDS, any PDO map) is rtd-canopen's, not this module's.

use rtd_can::CanFrame;

/// SYNC's COB-ID (CiA 301), the same as the paper's protocol's.
pub const SYNC_ID: u16 = 0x080;
/// EMCY: 0x080 + node.
pub const EMCY_BASE: u16 = 0x080;
/// TPDO1: 0x180 + node (statusword, position actual).
pub const TPDO1_BASE: u16 = 0x180;
/// RPDO1: 0x200 + node (controlword, target torque or target position).
pub const RPDO1_BASE: u16 = 0x200;
/// TPDO2: 0x280 + node (velocity actual, torque actual).
pub const TPDO2_BASE: u16 = 0x280;
/// Heartbeat / boot-up: 0x700 + node.
pub const HEARTBEAT_BASE: u16 = 0x700;
/// Function code mask of an 11-bit COB-ID.
const FUNCTION_MASK: u16 = 0x780;

/// One mapped object: index, sub-index, length in bits (the PDO mapping entry 0xIIIISSLL).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mapped {
    /// Object index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
    /// Length, bits.
    pub bits: u8,
}

impl Mapped {
    /// The mapping entry as written to 0x16xx/0x1Axx.
    #[must_use]
    pub const fn entry(self) -> u32 {
        ((self.index as u32) << 16) | ((self.sub as u32) << 8) | self.bits as u32
    }
}

/// Controlword (0x6040, u16).
pub const CONTROLWORD: Mapped = Mapped {
    index: 0x6040,
    sub: 0,
    bits: 16,
};
/// Statusword (0x6041, u16).
pub const STATUSWORD: Mapped = Mapped {
    index: 0x6041,
    sub: 0,
    bits: 16,
};
/// Modes of operation (0x6060, i8), written at boot.
pub const MODES_OF_OPERATION: Mapped = Mapped {
    index: 0x6060,
    sub: 0,
    bits: 8,
};
/// Position actual value (0x6064, i32, counts).
pub const POSITION_ACTUAL: Mapped = Mapped {
    index: 0x6064,
    sub: 0,
    bits: 32,
};
/// Velocity actual value (0x606C, i32, counts/s).
pub const VELOCITY_ACTUAL: Mapped = Mapped {
    index: 0x606C,
    sub: 0,
    bits: 32,
};
/// Target torque (0x6071, i16, per mille of rated torque).
pub const TARGET_TORQUE: Mapped = Mapped {
    index: 0x6071,
    sub: 0,
    bits: 16,
};
/// Torque actual value (0x6077, i16, per mille of rated torque).
pub const TORQUE_ACTUAL: Mapped = Mapped {
    index: 0x6077,
    sub: 0,
    bits: 16,
};
/// Target position (0x607A, i32, counts).
pub const TARGET_POSITION: Mapped = Mapped {
    index: 0x607A,
    sub: 0,
    bits: 32,
};

/// TPDO1's objects, in order.
pub const TPDO1_MAP: [Mapped; 2] = [STATUSWORD, POSITION_ACTUAL];
/// TPDO2's objects, in order.
pub const TPDO2_MAP: [Mapped; 2] = [VELOCITY_ACTUAL, TORQUE_ACTUAL];
/// RPDO1's objects in CST.
pub const RPDO1_MAP_CST: [Mapped; 2] = [CONTROLWORD, TARGET_TORQUE];
/// RPDO1's objects in CSP.
pub const RPDO1_MAP_CSP: [Mapped; 2] = [CONTROLWORD, TARGET_POSITION];

/// The data length of a PDO with these objects, bytes.
#[must_use]
pub const fn pdo_len(map: &[Mapped]) -> usize {
    let mut bits = 0usize;
    let mut rest = map;
    while let Some((first, tail)) = rest.split_first() {
        bits += first.bits as usize;
        rest = tail;
    }
    bits / 8
}

/// Data length of the CANopen SYNC rtd sends on a bus of drives only (no counter, 0x1019 = 0).
pub const SYNC_LEN: usize = 0;
/// Data length of an EMCY message.
pub const EMCY_LEN: usize = 8;
/// Data length of a heartbeat message.
pub const HEARTBEAT_LEN: usize = 1;

/// NMT state byte in a heartbeat: operational.
pub const NMT_OPERATIONAL: u8 = 0x05;

/// A frame a CiA 402 joint receives, decoded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DriveFrame {
    /// TPDO1: statusword, position actual (counts).
    Tpdo1 {
        /// 0x6041.
        statusword: u16,
        /// 0x6064.
        position_counts: i32,
    },
    /// TPDO2: velocity actual (counts/s), torque actual (per mille).
    Tpdo2 {
        /// 0x606C.
        velocity_counts_s: i32,
        /// 0x6077.
        torque_permille: i16,
    },
    /// EMCY: error code (0 = error reset) and error register (0x1001).
    Emcy {
        /// Emergency error code.
        code: u16,
        /// Error register.
        register: u8,
    },
    /// Heartbeat (or boot-up, state 0) with the NMT state.
    Heartbeat {
        /// NMT state byte (0x05 operational, 0x7F pre-operational, 0x04 stopped, 0x00 boot-up).
        state: u8,
    },
}

/// Why a frame from a drive's COB-ID did not decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveFrameError {
    /// The id is not one of the drive's cyclic or error COB-IDs (an SDO reply, someone else's RPDO).
    NotCyclic,
    /// The length does not match the map.
    Length,
}

fn le_u16(d: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes([*d.get(at)?, *d.get(at + 1)?]))
}

fn le_i32(d: &[u8], at: usize) -> Option<i32> {
    Some(i32::from_le_bytes([
        *d.get(at)?,
        *d.get(at + 1)?,
        *d.get(at + 2)?,
        *d.get(at + 3)?,
    ]))
}

/// The node id of a COB-ID in the predefined connection set.
#[must_use]
pub const fn node_of(id: u16) -> u8 {
    (id & 0x7F) as u8
}

/// Decode a frame whose COB-ID carries the drive's node id.
///
/// # Errors
/// [`DriveFrameError`] for other functions or a wrong length.
pub fn decode(frame: &CanFrame) -> Result<DriveFrame, DriveFrameError> {
    let d = frame.data();
    let bad = DriveFrameError::Length;
    match frame.id() & FUNCTION_MASK {
        TPDO1_BASE if d.len() == pdo_len(&TPDO1_MAP) => Ok(DriveFrame::Tpdo1 {
            statusword: le_u16(d, 0).ok_or(bad)?,
            position_counts: le_i32(d, 2).ok_or(bad)?,
        }),
        TPDO2_BASE if d.len() == pdo_len(&TPDO2_MAP) => Ok(DriveFrame::Tpdo2 {
            velocity_counts_s: le_i32(d, 0).ok_or(bad)?,
            torque_permille: le_u16(d, 4).ok_or(bad)?.cast_signed(),
        }),
        EMCY_BASE if frame.id() != SYNC_ID && d.len() == EMCY_LEN => Ok(DriveFrame::Emcy {
            code: le_u16(d, 0).ok_or(bad)?,
            register: *d.get(2).ok_or(bad)?,
        }),
        HEARTBEAT_BASE if d.len() == HEARTBEAT_LEN => Ok(DriveFrame::Heartbeat {
            state: *d.first().ok_or(bad)?,
        }),
        TPDO1_BASE | TPDO2_BASE | EMCY_BASE | HEARTBEAT_BASE => Err(bad),
        _ => Err(DriveFrameError::NotCyclic),
    }
}

/// What RPDO1 carries besides the controlword.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// CST: target torque, per mille of rated torque.
    TorquePermille(i16),
    /// CSP: target position, counts.
    PositionCounts(i32),
}

/// RPDO1 to `node`.
#[must_use]
pub fn rpdo1(node: u8, controlword: u16, target: Target) -> Option<CanFrame> {
    let [c0, c1] = controlword.to_le_bytes();
    let (d, len) = match target {
        Target::TorquePermille(t) => {
            let [t0, t1] = t.to_le_bytes();
            ([c0, c1, t0, t1, 0, 0, 0, 0], pdo_len(&RPDO1_MAP_CST))
        }
        Target::PositionCounts(p) => {
            let [p0, p1, p2, p3] = p.to_le_bytes();
            ([c0, c1, p0, p1, p2, p3, 0, 0], pdo_len(&RPDO1_MAP_CSP))
        }
    };
    CanFrame::from_array(RPDO1_BASE + u16::from(node & 0x7F), d, len).ok()
}

/// The CANopen SYNC without a counter.
#[must_use]
pub fn sync() -> Option<CanFrame> {
    CanFrame::new(SYNC_ID, &[]).ok()
}

/// The power states of CiA 402's state machine, from the statusword.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PowerState {
    /// Not ready to switch on.
    NotReady,
    /// Switch on disabled.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on.
    SwitchedOn,
    /// Operation enabled: the drive follows its target.
    OperationEnabled,
    /// Quick stop active.
    QuickStopActive,
    /// Fault reaction active.
    FaultReactionActive,
    /// Fault.
    Fault,
}

impl PowerState {
    /// The state a statusword reports (CiA 402, table of statusword bits 0-3, 5, 6).
    #[must_use]
    pub const fn from_statusword(sw: u16) -> Self {
        match sw & 0x4F {
            0x00 => return Self::NotReady,
            0x40 => return Self::SwitchOnDisabled,
            0x0F => return Self::FaultReactionActive,
            0x08 => return Self::Fault,
            _ => {}
        }
        match sw & 0x6F {
            0x21 => Self::ReadyToSwitchOn,
            0x23 => Self::SwitchedOn,
            0x27 => Self::OperationEnabled,
            0x07 => Self::QuickStopActive,
            _ => Self::NotReady,
        }
    }

    /// A fault state (fault reaction active, or fault).
    #[must_use]
    pub const fn is_fault(self) -> bool {
        matches!(self, Self::Fault | Self::FaultReactionActive)
    }
}

/// Controlword: shutdown (→ ready to switch on; the power stage off).
pub const CW_SHUTDOWN: u16 = 0x0006;
/// Controlword: switch on (→ switched on).
pub const CW_SWITCH_ON: u16 = 0x0007;
/// Controlword: enable operation (→ operation enabled).
pub const CW_ENABLE_OPERATION: u16 = 0x000F;
/// Controlword: disable voltage (→ switch on disabled, from quick stop active).
pub const CW_DISABLE_VOLTAGE: u16 = 0x0000;
/// Controlword: fault reset (a rising edge of bit 7 → switch on disabled).
pub const CW_FAULT_RESET: u16 = 0x0080;

/// The controlword that takes a drive in `state` one step towards operation enabled (`enable`) or towards
/// ready to switch on with the power stage off (not `enable`). A fault is left only by [`CW_FAULT_RESET`],
/// which the caller sends on a clear.
#[must_use]
pub const fn next_controlword(state: PowerState, enable: bool) -> u16 {
    match (state, enable) {
        (PowerState::ReadyToSwitchOn, true) => CW_SWITCH_ON,
        (PowerState::SwitchedOn | PowerState::OperationEnabled, true) => CW_ENABLE_OPERATION,
        (PowerState::QuickStopActive, _) => CW_DISABLE_VOLTAGE,
        _ => CW_SHUTDOWN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuswords_of_cia402_decode_to_their_states() {
        assert_eq!(PowerState::from_statusword(0x0250), PowerState::SwitchOnDisabled);
        assert_eq!(PowerState::from_statusword(0x0231), PowerState::ReadyToSwitchOn);
        assert_eq!(PowerState::from_statusword(0x0233), PowerState::SwitchedOn);
        assert_eq!(PowerState::from_statusword(0x0237), PowerState::OperationEnabled);
        assert_eq!(PowerState::from_statusword(0x0217), PowerState::QuickStopActive);
        assert_eq!(
            PowerState::from_statusword(0x021F),
            PowerState::FaultReactionActive
        );
        assert_eq!(PowerState::from_statusword(0x0218), PowerState::Fault);
        assert_eq!(PowerState::from_statusword(0x0000), PowerState::NotReady);
    }

    #[test]
    fn enable_walks_shutdown_switch_on_enable_operation() {
        let mut s = PowerState::SwitchOnDisabled;
        let mut words = Vec::new();
        for _ in 0..4 {
            let cw = next_controlword(s, true);
            words.push(cw);
            s = match cw {
                CW_SHUTDOWN => PowerState::ReadyToSwitchOn,
                CW_SWITCH_ON => PowerState::SwitchedOn,
                _ => PowerState::OperationEnabled,
            };
        }
        assert_eq!(
            words,
            [
                CW_SHUTDOWN,
                CW_SWITCH_ON,
                CW_ENABLE_OPERATION,
                CW_ENABLE_OPERATION
            ]
        );
        assert_eq!(next_controlword(PowerState::OperationEnabled, false), CW_SHUTDOWN);
        assert_eq!(next_controlword(PowerState::Fault, true), CW_SHUTDOWN);
    }

    #[test]
    fn pdos_round_trip_in_the_map_rtd_writes() {
        assert_eq!((pdo_len(&TPDO1_MAP), pdo_len(&TPDO2_MAP)), (6, 6));
        assert_eq!((pdo_len(&RPDO1_MAP_CST), pdo_len(&RPDO1_MAP_CSP)), (4, 6));
        assert_eq!(TARGET_TORQUE.entry(), 0x6071_0010);
        let f = CanFrame::new(0x185, &[0x37, 0x02, 0x00, 0x10, 0x00, 0x00]).unwrap();
        assert_eq!(
            decode(&f),
            Ok(DriveFrame::Tpdo1 {
                statusword: 0x0237,
                position_counts: 0x1000
            })
        );
        let f = CanFrame::new(0x285, &[0xFF, 0xFF, 0xFF, 0xFF, 0x18, 0xFC]).unwrap();
        assert_eq!(
            decode(&f),
            Ok(DriveFrame::Tpdo2 {
                velocity_counts_s: -1,
                torque_permille: -1000
            })
        );
        let f = CanFrame::new(0x085, &[0x10, 0x23, 0x01, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            decode(&f),
            Ok(DriveFrame::Emcy {
                code: 0x2310,
                register: 1
            })
        );
        let f = CanFrame::new(0x705, &[0x05]).unwrap();
        assert_eq!(
            decode(&f),
            Ok(DriveFrame::Heartbeat {
                state: NMT_OPERATIONAL
            })
        );
        assert_eq!(
            decode(&CanFrame::new(0x185, &[0; 8]).unwrap()),
            Err(DriveFrameError::Length)
        );
        assert_eq!(
            decode(&CanFrame::new(0x585, &[0; 8]).unwrap()),
            Err(DriveFrameError::NotCyclic)
        );
        let r = rpdo1(5, CW_ENABLE_OPERATION, Target::TorquePermille(-2)).unwrap();
        assert_eq!((r.id(), r.data()), (0x205, &[0x0F, 0x00, 0xFE, 0xFF][..]));
        let r = rpdo1(5, CW_SHUTDOWN, Target::PositionCounts(-1)).unwrap();
        assert_eq!(r.data(), &[0x06, 0x00, 0xFF, 0xFF, 0xFF, 0xFF]);
    }
}
