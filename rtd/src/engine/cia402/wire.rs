//! The CANopen frames of a CiA 402 joint's cycle, as rtd-canopen defines them (one source of truth: rtd's PDO
//! map is `rtd_canopen::cia402::process`, the power state machine `rtd_canopen::cia402`), gathered into the one
//! type the engine's dispatch hands a joint ([`DriveFrame`]) and the RPDO it sends ([`rpdo1`]).
//!
//! | frame | COB-ID | content (rtd-canopen's map) |
//! |---|---|---|
//! | SYNC | `0x080` | DLC 0 (a bus with the paper's boards carries their SYNC instead) |
//! | TPDO1 | `0x180 + n` | statusword, position actual, torque actual |
//! | TPDO2 | `0x280 + n` | velocity actual, modes of operation display |
//! | RPDO1 | `0x200 + n` | controlword, target torque (CST) or target position (CSP) |
//! | EMCY | `0x080 + n` | error code, error register |
//! | heartbeat | `0x700 + n` | NMT state |

use rtd_can::CanFrame;
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1, Tpdo2};
use rtd_canopen::cob::{Function, NodeId, classify};
use rtd_canopen::emcy::Emcy;
use rtd_canopen::nmt::NmtState;
use rtd_canopen::{cia402, heartbeat};

pub use rtd_canopen::cia402::State as PowerState;
pub use rtd_canopen::cia402::master::{PowerMaster, Want};

/// A frame a CiA 402 joint receives, decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveFrame {
    /// TPDO1: statusword, position actual (increments), torque actual (per mille of rated).
    Tpdo1(Tpdo1),
    /// TPDO2: velocity actual (increments/s), mode display.
    Tpdo2(Tpdo2),
    /// EMCY: error code (0: error reset) and error register.
    Emcy {
        /// Emergency error code.
        code: u16,
        /// Error register (0x1001).
        register: u8,
    },
    /// Heartbeat (or boot-up) with the NMT state.
    Heartbeat(NmtState),
}

/// Why a frame from a drive's node id was not one of the cycle's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveFrameError {
    /// Another function (an SDO reply, someone else's RPDO, a TPDO rtd does not map).
    NotCyclic,
    /// One of the cycle's functions with the wrong length.
    Malformed,
}

/// Decode a frame whose COB-ID carries a drive's node id.
///
/// # Errors
/// [`DriveFrameError`] for other functions or malformed frames.
pub fn decode(frame: &CanFrame) -> Result<DriveFrame, DriveFrameError> {
    let bad = DriveFrameError::Malformed;
    match classify(frame.id()) {
        Some((Function::Tpdo(1), Some(_))) => Tpdo1::decode(frame)
            .map(|(_, t)| DriveFrame::Tpdo1(t))
            .map_err(|_| bad),
        Some((Function::Tpdo(2), Some(_))) => Tpdo2::decode(frame)
            .map(|(_, t)| DriveFrame::Tpdo2(t))
            .map_err(|_| bad),
        Some((Function::Emcy, Some(_))) => Emcy::decode(frame)
            .map(|(_, e)| DriveFrame::Emcy {
                code: e.error_code,
                register: e.error_register,
            })
            .ok_or(bad),
        Some((Function::Heartbeat, Some(_))) => heartbeat::decode(frame)
            .map(|(_, s)| DriveFrame::Heartbeat(s))
            .ok_or(bad),
        _ => Err(DriveFrameError::NotCyclic),
    }
}

/// The node id of a COB-ID in the predefined connection set (0 for NMT and SYNC).
#[must_use]
pub fn node_of(id: u16) -> u8 {
    classify(id).and_then(|(_, n)| n).map_or(0, NodeId::get)
}

/// SYNC's COB-ID (the same in both protocols).
pub const SYNC_ID: u16 = rtd_canopen::cob::SYNC_ID;

/// Whether `frame` is a CANopen SYNC (`0x080`, no data or a one-byte counter): never one of this daemon's on a
/// bus it received it from (no transport hands a node its own frames back), so another master's.
#[must_use]
pub fn is_canopen_sync(frame: &CanFrame) -> bool {
    frame.id() == SYNC_ID && frame.len() <= 1
}

/// What kind of master's SYNC `frame` is: the paper's boards' (`0x080`, counter and a valid CRC) or CANopen's;
/// `None` for any other frame (a `0x080` frame that is neither, e.g. a bad CRC, is nobody's SYNC).
#[must_use]
pub fn master_sync(frame: &CanFrame) -> Option<&'static str> {
    if is_canopen_sync(frame) {
        return Some("CANopen SYNC");
    }
    matches!(
        rtd_can::protocol::decode(frame),
        Ok(rtd_can::protocol::Message::Sync(_))
    )
    .then_some("SYNC")
}

/// RPDO1 to `node`.
#[must_use]
pub fn rpdo1(node: u8, controlword: u16, target: Target) -> Option<CanFrame> {
    NodeId::new(node).map(|n| Rpdo1 { controlword, target }.encode(n))
}

/// The CANopen SYNC without a counter.
#[must_use]
pub fn sync() -> CanFrame {
    rtd_canopen::sync::encode(None)
}

/// The power state a statusword reports (`None` for a word no state has: read as "not ready to switch on").
#[must_use]
pub fn power_state(statusword: u16) -> PowerState {
    cia402::State::from_statusword(statusword).unwrap_or(PowerState::NotReadyToSwitchOn)
}

/// A fault state (fault reaction active, or fault).
#[must_use]
pub const fn is_fault(state: PowerState) -> bool {
    matches!(state, PowerState::Fault | PowerState::FaultReactionActive)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cycles_frames_decode_and_others_do_not() {
        let n = NodeId::new(5).unwrap();
        let t1 = Tpdo1 {
            statusword: 0x0237,
            position: 4096,
            torque: -10,
        };
        assert_eq!(decode(&t1.encode(n)), Ok(DriveFrame::Tpdo1(t1)));
        let t2 = Tpdo2 {
            velocity: -1,
            mode_display: 10,
        };
        assert_eq!(decode(&t2.encode(n)), Ok(DriveFrame::Tpdo2(t2)));
        let e = Emcy {
            error_code: 0x2310,
            error_register: 3,
            manufacturer: [0; 5],
        };
        assert_eq!(
            decode(&e.encode(n)),
            Ok(DriveFrame::Emcy {
                code: 0x2310,
                register: 3
            })
        );
        assert_eq!(
            decode(&heartbeat::encode(n, NmtState::Operational)),
            Ok(DriveFrame::Heartbeat(NmtState::Operational))
        );
        assert_eq!(
            decode(&CanFrame::new(0x185, &[0; 6]).unwrap()),
            Err(DriveFrameError::Malformed)
        );
        assert_eq!(
            decode(&CanFrame::new(0x585, &[0; 8]).unwrap()),
            Err(DriveFrameError::NotCyclic)
        );
        assert_eq!(node_of(0x705), 5);
        assert!(is_canopen_sync(&sync()) && is_canopen_sync(&CanFrame::new(0x080, &[7]).unwrap()));
        let boards = rtd_can::protocol::Sync { counter: 3 }.encode();
        assert!(!is_canopen_sync(&boards));
        assert_eq!(master_sync(&boards), Some("SYNC"));
        assert_eq!(master_sync(&sync()), Some("CANopen SYNC"));
        assert_eq!(
            master_sync(&CanFrame::new(0x080, &[0, 0]).unwrap()),
            None,
            "a bad CRC"
        );
        assert_eq!(master_sync(&CanFrame::new(0x081, &[]).unwrap()), None);
        assert_eq!(power_state(0x0237), PowerState::OperationEnabled);
        assert_eq!(power_state(0xFFFF), PowerState::NotReadyToSwitchOn);
    }
}
