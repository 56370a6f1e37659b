//! Node ids and COB-IDs: which 11-bit identifier each message uses.
//!
//! CANopen-like: `COB-ID = function base + node id`, with a 7-bit node id (1..=127) in the low bits and
//! the function code in the high 4 bits, so several joints (and both boards of each joint) share one bus.
//! Lower ids win arbitration, so the bases are ordered by urgency within a cycle:
//!
//! | function           | base    | ids           | sender         | DLC |
//! |--------------------|---------|---------------|----------------|-----|
//! | SYNC               | `0x080` | `0x080` only  | daemon         | 2   |
//! | resolver sample    | `0x100` | `0x101..0x17F`| resolver board | 8   |
//! | motor status       | `0x180` | `0x181..0x1FF`| motor board    | 8   |
//! | motor command      | `0x200` | `0x201..0x27F`| daemon         | 8   |
//! | motor health       | `0x280` | `0x281..0x2FF`| motor board    | 8   |
//!
//! The measurements answer the SYNC first (the resolver sample before the motor status because the
//! position loop needs it), the command follows once the daemon has computed it, and the slow health
//! telemetry yields to everything. Node id 0 is reserved (CANopen broadcast) and only SYNC uses it.

/// A 7-bit CAN node id, 1..=127. Each board (resolver board, motor board) of each joint has its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(u8);

impl NodeId {
    /// The smallest valid node id.
    pub const MIN: NodeId = NodeId(1);
    /// The largest valid node id.
    pub const MAX: NodeId = NodeId(127);

    /// `Some` for 1..=127, `None` otherwise (0 is the broadcast address, 128.. do not fit 7 bits).
    #[must_use]
    pub const fn new(id: u8) -> Option<NodeId> {
        if id >= 1 && id <= 127 {
            Some(NodeId(id))
        } else {
            None
        }
    }

    /// The node id as a number, 1..=127.
    #[must_use]
    pub const fn get(self) -> u8 {
        self.0
    }
}

impl core::fmt::Display for NodeId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The kinds of protocol message: the function part of the COB-ID.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MessageKind {
    /// Daemon -> all boards, once per control period.
    Sync,
    /// Resolver board -> daemon, in answer to each SYNC.
    ResolverSample,
    /// Motor board -> daemon, in answer to each SYNC.
    MotorStatus,
    /// Daemon -> motor board, once per control period after the SYNC.
    MotorCommand,
    /// Motor board -> daemon, every [`super::HEALTH_EVERY_SYNCS`] SYNCs.
    MotorHealth,
}

impl MessageKind {
    /// Every kind, in id order.
    pub const ALL: [MessageKind; 5] = [
        MessageKind::Sync,
        MessageKind::ResolverSample,
        MessageKind::MotorStatus,
        MessageKind::MotorCommand,
        MessageKind::MotorHealth,
    ];

    /// The function base of the COB-ID (node id 0).
    #[must_use]
    pub const fn base_id(self) -> u16 {
        match self {
            MessageKind::Sync => 0x080,
            MessageKind::ResolverSample => 0x100,
            MessageKind::MotorStatus => 0x180,
            MessageKind::MotorCommand => 0x200,
            MessageKind::MotorHealth => 0x280,
        }
    }

    /// The data length code every frame of this kind has.
    #[must_use]
    pub const fn dlc(self) -> usize {
        match self {
            MessageKind::Sync => super::SYNC_LEN,
            _ => super::FRAME_LEN,
        }
    }

    /// Whether the kind is addressed by a node id (all but SYNC).
    #[must_use]
    pub const fn has_node(self) -> bool {
        !matches!(self, MessageKind::Sync)
    }

    /// The COB-ID of this kind for `node` (`base + node`). For SYNC the node is ignored.
    #[must_use]
    pub const fn cob_id(self, node: NodeId) -> u16 {
        match self {
            MessageKind::Sync => self.base_id(),
            _ => self.base_id() | node.0 as u16,
        }
    }

    /// Split an identifier into kind and node id; `None` for ids the protocol does not use.
    #[must_use]
    pub const fn from_id(id: u16) -> Option<(MessageKind, Option<NodeId>)> {
        if id == MessageKind::Sync.base_id() {
            return Some((MessageKind::Sync, None));
        }
        let kind = match id & !NODE_MASK {
            0x100 => MessageKind::ResolverSample,
            0x180 => MessageKind::MotorStatus,
            0x200 => MessageKind::MotorCommand,
            0x280 => MessageKind::MotorHealth,
            _ => return None,
        };
        // id & 0x7F < 128, lossless.
        #[allow(clippy::cast_possible_truncation)]
        match NodeId::new((id & NODE_MASK) as u8) {
            Some(node) => Some((kind, Some(node))),
            None => None,
        }
    }
}

/// The node-id bits of a COB-ID.
pub const NODE_MASK: u16 = 0x7F;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_id_range() {
        assert_eq!(NodeId::new(0), None);
        assert_eq!(NodeId::new(128), None);
        assert_eq!(NodeId::new(1).map(NodeId::get), Some(1));
        assert_eq!(NodeId::new(127), Some(NodeId::MAX));
    }

    #[test]
    fn every_id_of_every_kind_splits_back() {
        for kind in MessageKind::ALL {
            for n in 1..=127u8 {
                let node = NodeId::new(n).unwrap();
                let id = kind.cob_id(node);
                let expect_node = if kind.has_node() { Some(node) } else { None };
                assert_eq!(MessageKind::from_id(id), Some((kind, expect_node)));
            }
        }
    }

    #[test]
    fn unused_ids_are_rejected() {
        let used: usize = (0..=0x7FFu16)
            .filter(|&id| MessageKind::from_id(id).is_some())
            .count();
        assert_eq!(used, 1 + 4 * 127);
        for id in [0x000, 0x081, 0x0FF, 0x100, 0x180, 0x200, 0x280, 0x300, 0x7FF] {
            assert_eq!(MessageKind::from_id(id), None, "id {id:#x}");
        }
    }
}
