//! rtd's process data: the PDO map the boot sequence writes and both sides use, and the codecs of the
//! cyclic frames. One map for every rtd CiA 402 joint, so the simulated drive, the python drive and
//! the daemon agree by construction.
//!
//! | PDO   | COB-ID        | bytes | content                                                                  |
//! |-------|---------------|-------|--------------------------------------------------------------------------|
//! | TPDO1 | `0x180 + n`   | 8     | 0x6041 statusword u16, 0x6064 position actual i32, 0x6077 torque actual i16 |
//! | TPDO2 | `0x280 + n`   | 5     | 0x606C velocity actual i32, 0x6061 modes of operation display i8          |
//! | RPDO1 | `0x200 + n`   | 4 / 6 | 0x6040 controlword u16, then the mode's target: CST 0x6071 target torque i16, CSP 0x607A target position i32, CSV 0x60FF target velocity i32 |
//!
//! All synchronous (transmission type 1): the drive samples its TPDOs at each SYNC and applies the
//! RPDO received in a cycle at the next SYNC. TPDO3/4 and RPDO2..4 are switched off.

use super::Mode;
use crate::cob::{Function, NodeId, classify, frame};
use crate::od::{self, Variable};
use crate::pdo::{MapEntry, PdoMap};
use rtd_can::CanFrame;

/// TPDO1's objects.
pub const TPDO1: [Variable; 3] = [od::STATUSWORD, od::POSITION_ACTUAL, od::TORQUE_ACTUAL];
/// TPDO2's objects.
pub const TPDO2: [Variable; 2] = [od::VELOCITY_ACTUAL, od::MODES_DISPLAY];

/// The target object of `mode` (the RPDO's second entry).
#[must_use]
pub const fn target_of(mode: Mode) -> Variable {
    match mode {
        Mode::CyclicSyncTorque => od::TARGET_TORQUE,
        Mode::CyclicSyncPosition => od::TARGET_POSITION,
        Mode::CyclicSyncVelocity => od::TARGET_VELOCITY,
    }
}

/// RPDO1's objects in `mode`.
#[must_use]
pub const fn rpdo1(mode: Mode) -> [Variable; 2] {
    [od::CONTROLWORD, target_of(mode)]
}

fn map_of(vars: &[Variable]) -> PdoMap {
    let mut entries = [MapEntry::of(&od::STATUSWORD); 3];
    for (e, v) in entries.iter_mut().zip(vars) {
        *e = MapEntry::of(v);
    }
    let n = vars.len().min(3);
    PdoMap::new(entries.get(..n).unwrap_or(&[])).unwrap_or(PdoMap::empty())
}

/// The mapping of TPDO1, TPDO2 and RPDO1 in `mode`.
#[must_use]
pub fn maps(mode: Mode) -> [PdoMap; 3] {
    [map_of(&TPDO1), map_of(&TPDO2), map_of(&rpdo1(mode))]
}

/// Why a cyclic frame is not rtd's process data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ProcessError {
    /// The PDO's length is not the map's (the drive's mapping differs from rtd's).
    #[error("PDO {id:#05x}: {actual} bytes, the map has {expected}")]
    Length {
        /// The frame's id.
        id: u16,
        /// The map's length.
        expected: u8,
        /// The frame's.
        actual: u8,
    },
    /// Not the PDO asked for.
    #[error("CAN id {0:#05x} is not this PDO")]
    NotThisPdo(u16),
}

fn check(frame: &CanFrame, function: Function, len: usize) -> Result<(NodeId, [u8; 8]), ProcessError> {
    let id = frame.id();
    let Some((f, Some(node))) = classify(id) else {
        return Err(ProcessError::NotThisPdo(id));
    };
    if f != function {
        return Err(ProcessError::NotThisPdo(id));
    }
    if frame.len() != len {
        // Both lengths are at most 8.
        #[allow(clippy::cast_possible_truncation)]
        return Err(ProcessError::Length {
            id,
            expected: len as u8,
            actual: frame.len() as u8,
        });
    }
    Ok((node, *frame.raw_data()))
}

/// TPDO1: statusword, position actual (increments), torque actual (per mille of rated torque).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Tpdo1 {
    /// 0x6041.
    pub statusword: u16,
    /// 0x6064, increments.
    pub position: i32,
    /// 0x6077, per mille of the rated torque.
    pub torque: i16,
}

impl Tpdo1 {
    /// The frame drive `node` sends.
    #[must_use]
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let [s0, s1] = self.statusword.to_le_bytes();
        let [p0, p1, p2, p3] = self.position.to_le_bytes();
        let [t0, t1] = self.torque.to_le_bytes();
        frame(
            Function::Tpdo(1).cob_id(node),
            [s0, s1, p0, p1, p2, p3, t0, t1],
            8,
        )
    }

    /// The node and its TPDO1.
    ///
    /// # Errors
    /// [`ProcessError`] for another id or a length other than 8.
    pub fn decode(frame: &CanFrame) -> Result<(NodeId, Tpdo1), ProcessError> {
        let (node, [s0, s1, p0, p1, p2, p3, t0, t1]) = check(frame, Function::Tpdo(1), 8)?;
        Ok((
            node,
            Tpdo1 {
                statusword: u16::from_le_bytes([s0, s1]),
                position: i32::from_le_bytes([p0, p1, p2, p3]),
                torque: i16::from_le_bytes([t0, t1]),
            },
        ))
    }
}

/// TPDO2: velocity actual (increments per second), modes of operation display.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Tpdo2 {
    /// 0x606C, increments per second.
    pub velocity: i32,
    /// 0x6061 (compare with [`Mode::raw`]).
    pub mode_display: i8,
}

impl Tpdo2 {
    /// The frame drive `node` sends.
    #[must_use]
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let [v0, v1, v2, v3] = self.velocity.to_le_bytes();
        let [m] = self.mode_display.to_le_bytes();
        frame(Function::Tpdo(2).cob_id(node), [v0, v1, v2, v3, m, 0, 0, 0], 5)
    }

    /// The node and its TPDO2.
    ///
    /// # Errors
    /// [`ProcessError`] for another id or a length other than 5.
    pub fn decode(frame: &CanFrame) -> Result<(NodeId, Tpdo2), ProcessError> {
        let (node, [v0, v1, v2, v3, m, ..]) = check(frame, Function::Tpdo(2), 5)?;
        Ok((
            node,
            Tpdo2 {
                velocity: i32::from_le_bytes([v0, v1, v2, v3]),
                mode_display: i8::from_le_bytes([m]),
            },
        ))
    }
}

/// The target RPDO1 carries, by mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Target {
    /// CST: 0x6071 target torque, per mille of the rated torque.
    Torque(i16),
    /// CSP: 0x607A target position, increments.
    Position(i32),
    /// CSV: 0x60FF target velocity, increments per second.
    Velocity(i32),
}

impl Target {
    /// The mode this target belongs to.
    #[must_use]
    pub const fn mode(self) -> Mode {
        match self {
            Target::Torque(_) => Mode::CyclicSyncTorque,
            Target::Position(_) => Mode::CyclicSyncPosition,
            Target::Velocity(_) => Mode::CyclicSyncVelocity,
        }
    }
}

/// RPDO1: controlword and the mode's target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rpdo1 {
    /// 0x6040.
    pub controlword: u16,
    /// The target.
    pub target: Target,
}

impl Rpdo1 {
    /// The frame to drive `node`.
    #[must_use]
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let [c0, c1] = self.controlword.to_le_bytes();
        let (data, len) = match self.target {
            Target::Torque(t) => {
                let [t0, t1] = t.to_le_bytes();
                ([c0, c1, t0, t1, 0, 0, 0, 0], 4)
            }
            Target::Position(v) | Target::Velocity(v) => {
                let [v0, v1, v2, v3] = v.to_le_bytes();
                ([c0, c1, v0, v1, v2, v3, 0, 0], 6)
            }
        };
        frame(Function::Rpdo(1).cob_id(node), data, len)
    }

    /// The node and its RPDO1 in `mode` (the drive knows its mode; the frame does not say it).
    ///
    /// # Errors
    /// [`ProcessError`] for another id or a length other than the mode's (4 for CST, 6 for CSP/CSV).
    pub fn decode(frame: &CanFrame, mode: Mode) -> Result<(NodeId, Rpdo1), ProcessError> {
        let len = if matches!(mode, Mode::CyclicSyncTorque) {
            4
        } else {
            6
        };
        let (node, [c0, c1, a, b, c, d, ..]) = check(frame, Function::Rpdo(1), len)?;
        let target = match mode {
            Mode::CyclicSyncTorque => Target::Torque(i16::from_le_bytes([a, b])),
            Mode::CyclicSyncPosition => Target::Position(i32::from_le_bytes([a, b, c, d])),
            Mode::CyclicSyncVelocity => Target::Velocity(i32::from_le_bytes([a, b, c, d])),
        };
        Ok((
            node,
            Rpdo1 {
                controlword: u16::from_le_bytes([c0, c1]),
                target,
            },
        ))
    }
}

/// The bits of one cycle's frames on the bus for one drive (SYNC excluded; it is the master's, once per
/// bus): TPDO1, TPDO2 and RPDO1 in `mode`, worst-case bit stuffing, as `rtd_can`'s budget counts them.
#[must_use]
pub fn cycle_bits_per_drive(mode: Mode) -> u32 {
    let rpdo = if matches!(mode, Mode::CyclicSyncTorque) {
        4
    } else {
        6
    };
    rtd_can::protocol::frame_bits_worst_case(8)
        + rtd_can::protocol::frame_bits_worst_case(5)
        + rtd_can::protocol::frame_bits_worst_case(rpdo)
}

/// The bits of the SYNC frame (DLC 0), once per bus per cycle.
#[must_use]
pub fn sync_bits() -> u32 {
    rtd_can::protocol::frame_bits_worst_case(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn process_frames_round_trip_and_match_the_maps() {
        let n = NodeId::new(5).unwrap();
        let t1 = Tpdo1 {
            statusword: 0x0237,
            position: -123_456,
            torque: -250,
        };
        let f = t1.encode(n);
        assert_eq!(f.to_string(), "185#3702C01DFEFF06FF");
        assert_eq!(Tpdo1::decode(&f), Ok((n, t1)));
        let t2 = Tpdo2 {
            velocity: 40_000,
            mode_display: 10,
        };
        assert_eq!(Tpdo2::decode(&t2.encode(n)), Ok((n, t2)));
        for target in [
            Target::Torque(-1000),
            Target::Position(1 << 20),
            Target::Velocity(-7),
        ] {
            let r = Rpdo1 {
                controlword: 0x0F,
                target,
            };
            let frame = r.encode(n);
            assert_eq!(Rpdo1::decode(&frame, target.mode()), Ok((n, r)));
            assert_eq!(frame.len(), maps(target.mode())[2].len_bytes());
        }
        let [m1, m2, _] = maps(Mode::CyclicSyncTorque);
        assert_eq!((m1.len_bytes(), m2.len_bytes()), (8, 5));
        assert_eq!(
            Rpdo1::decode(
                &Rpdo1 {
                    controlword: 0,
                    target: Target::Torque(0)
                }
                .encode(n),
                Mode::CyclicSyncPosition
            ),
            Err(ProcessError::Length {
                id: 0x205,
                expected: 6,
                actual: 4
            })
        );
        assert_eq!(Tpdo1::decode(&t2.encode(n)), Err(ProcessError::NotThisPdo(0x285)));
    }
}
