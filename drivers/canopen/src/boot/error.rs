//! Why a drive did not boot: the node, the step, the object (index:subindex and name) and the abort
//! code's meaning, in one message fit for a startup error.

use super::plan::SdoWrite;
use crate::cob::NodeId;
use crate::od::Described;
use crate::sdo::client::SdoError;
use core::fmt;
use rtd_time::Nanos;

/// What went wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BootErrorKind {
    /// No boot-up message within the timeout after NMT reset communication.
    NoBootUp {
        /// The timeout.
        waited: Nanos,
    },
    /// The device type (0x1000) does not name the CiA 402 profile.
    NotADrive {
        /// The value read.
        device_type: u32,
    },
    /// The device type read returned a value that is not 4 bytes long.
    BadDeviceType {
        /// Its length.
        len: usize,
    },
    /// An SDO read or write failed (aborted, timed out, or answered out of protocol).
    Sdo(SdoError),
    /// No heartbeat reporting "operational" within the timeout after NMT start.
    NotOperational {
        /// The timeout.
        waited: Nanos,
    },
    /// The drive sent a boot-up message in the middle of its configuration (it reset itself).
    Rebooted,
}

/// A boot that failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub struct BootError {
    /// The drive.
    pub node: NodeId,
    /// The SDO write that failed, if it was one.
    pub write: Option<SdoWrite>,
    /// What went wrong.
    pub kind: BootErrorKind,
}

fn ms(t: Nanos) -> u64 {
    t.as_nanos() / 1_000_000
}

impl fmt::Display for BootError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let node = self.node;
        match self.kind {
            BootErrorKind::NoBootUp { waited } => write!(
                f,
                "CANopen node {node}: no boot-up message within {} ms after NMT reset communication \
                 (is the drive powered, on this bus, at this node id and bit rate?)",
                ms(waited)
            ),
            BootErrorKind::NotADrive { device_type } => write!(
                f,
                "CANopen node {node}: device type {} = {device_type:#010x} names profile {}, not CiA 402 \
                 (is the node id the drive's?)",
                Described(crate::od::DEVICE_TYPE.addr),
                device_type & 0xFFFF
            ),
            BootErrorKind::BadDeviceType { len } => write!(
                f,
                "CANopen node {node}: device type {} has {len} bytes, not 4",
                Described(crate::od::DEVICE_TYPE.addr)
            ),
            BootErrorKind::Sdo(e) => {
                write!(f, "CANopen {e}")?;
                if let Some(w) = self.write {
                    write!(f, " (writing {:#x}, {} bytes)", w.value, w.len)?;
                }
                Ok(())
            }
            BootErrorKind::NotOperational { waited } => write!(
                f,
                "CANopen node {node}: no heartbeat reporting operational within {} ms after NMT start",
                ms(waited)
            ),
            BootErrorKind::Rebooted => {
                write!(
                    f,
                    "CANopen node {node}: the drive rebooted (boot-up message) during its configuration"
                )
            }
        }
    }
}
