//! Node ids and the predefined connection set of CiA 301: which COB-ID carries which service.
//!
//! `COB-ID = function code base + node id` for the per-node services; NMT (0x000) and SYNC (0x080) are
//! broadcast. What it does not do: remapped COB-IDs (rtd's boot sequence configures the PDOs on their
//! predefined ids, so a frame's id names its service).

use core::fmt;

/// A CANopen node id, 1..=127.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(u8);

impl NodeId {
    /// The node id `raw`, `None` outside 1..=127.
    #[must_use]
    pub const fn new(raw: u8) -> Option<NodeId> {
        if raw >= 1 && raw <= 127 {
            Some(NodeId(raw))
        } else {
            None
        }
    }

    /// The raw id, 1..=127.
    #[must_use]
    pub const fn get(self) -> u8 {
        self.0
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// COB-ID of NMT commands (master to all nodes).
pub const NMT_ID: u16 = 0x000;
/// COB-ID of SYNC.
pub const SYNC_ID: u16 = 0x080;

/// The services of the predefined connection set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Function {
    /// Network management command (broadcast, id 0x000).
    Nmt,
    /// SYNC (broadcast, id 0x080).
    Sync,
    /// Emergency of node n (0x080 + n).
    Emcy,
    /// Transmit PDO 1..=4 of node n (drive to master): 0x180, 0x280, 0x380, 0x480 + n.
    Tpdo(u8),
    /// Receive PDO 1..=4 of node n (master to drive): 0x200, 0x300, 0x400, 0x500 + n.
    Rpdo(u8),
    /// SDO server to client (the drive's answers): 0x580 + n.
    SdoTx,
    /// SDO client to server (the master's requests): 0x600 + n.
    SdoRx,
    /// NMT error control: heartbeat and boot-up of node n (0x700 + n).
    Heartbeat,
}

impl Function {
    /// The base of the per-node COB-ID (NMT and SYNC: their fixed id).
    #[must_use]
    pub const fn base(self) -> u16 {
        match self {
            Function::Nmt => NMT_ID,
            Function::Sync | Function::Emcy => SYNC_ID,
            Function::Tpdo(n) => 0x080 + 0x100 * (n as u16 & 0x7),
            Function::Rpdo(n) => 0x100 + 0x100 * (n as u16 & 0x7),
            Function::SdoTx => 0x580,
            Function::SdoRx => 0x600,
            Function::Heartbeat => 0x700,
        }
    }

    /// The COB-ID of this service for `node` (NMT and SYNC ignore the node).
    #[must_use]
    pub const fn cob_id(self, node: NodeId) -> u16 {
        match self {
            Function::Nmt | Function::Sync => self.base(),
            _ => self.base() + node.0 as u16,
        }
    }
}

/// The service and node of an 11-bit id, `None` for ids outside the predefined connection set
/// (0x001..=0x07F, 0x100..=0x17F (TIME and reserved), 0x580/0x600/0x700 with node 0, 0x780..).
#[must_use]
pub const fn classify(id: u16) -> Option<(Function, Option<NodeId>)> {
    if id == NMT_ID {
        return Some((Function::Nmt, None));
    }
    if id == SYNC_ID {
        return Some((Function::Sync, None));
    }
    let base = id & !0x7F;
    let Some(node) = NodeId::new((id & 0x7F) as u8) else {
        return None;
    };
    let function = match base {
        0x080 => Function::Emcy,
        0x180 => Function::Tpdo(1),
        0x200 => Function::Rpdo(1),
        0x280 => Function::Tpdo(2),
        0x300 => Function::Rpdo(2),
        0x380 => Function::Tpdo(3),
        0x400 => Function::Rpdo(3),
        0x480 => Function::Tpdo(4),
        0x500 => Function::Rpdo(4),
        0x580 => Function::SdoTx,
        0x600 => Function::SdoRx,
        0x700 => Function::Heartbeat,
        _ => return None,
    };
    Some((function, Some(node)))
}

/// A frame of at most 8 bytes: ids here are at most 0x77F and lengths at most 8, so it cannot fail.
pub(crate) fn frame(id: u16, data: [u8; 8], len: usize) -> rtd_can::CanFrame {
    rtd_can::CanFrame::from_array(id & rtd_can::frame::MAX_STANDARD_ID, data, len.min(8)).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_per_node_id_round_trips() {
        let functions = [
            Function::Emcy,
            Function::Tpdo(1),
            Function::Tpdo(2),
            Function::Tpdo(3),
            Function::Tpdo(4),
            Function::Rpdo(1),
            Function::Rpdo(2),
            Function::Rpdo(3),
            Function::Rpdo(4),
            Function::SdoTx,
            Function::SdoRx,
            Function::Heartbeat,
        ];
        for raw in 1..=127 {
            let node = NodeId::new(raw).unwrap();
            for f in functions {
                assert_eq!(
                    classify(f.cob_id(node)),
                    Some((f, Some(node))),
                    "{f:?} node {raw}"
                );
            }
        }
        assert_eq!(Function::Tpdo(1).cob_id(NodeId::new(5).unwrap()), 0x185);
        assert_eq!(Function::Rpdo(4).cob_id(NodeId::new(5).unwrap()), 0x505);
        assert_eq!(classify(0), Some((Function::Nmt, None)));
        assert_eq!(classify(0x80), Some((Function::Sync, None)));
        assert_eq!(classify(0x100), None);
        assert_eq!(classify(0x123), None);
        assert_eq!(classify(0x700), None);
        assert_eq!(classify(0x7FF), None);
        assert!(NodeId::new(0).is_none() && NodeId::new(128).is_none());
    }
}
