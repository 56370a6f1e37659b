//! Another master on one of our buses: SYNCs or motor commands to our motor boards that this daemon did not
//! send (issue 14: nothing stopped two instances from driving the same bus and node ids).
//!
//! No transport hands a node its own frames back (SocketCAN with `CAN_RAW_RECV_OWN_MSGS` off, the loopback
//! pair, the simulator, UDP to a peer that does not echo), so every received SYNC or motor command that decodes
//! (right length, CRC: what the boards would obey) is someone else's; malformed ones stay `rx_unclaimed`. A SYNC means the other master's cycle runs every board
//! on the bus: every joint of the bus is affected. A motor command affects the joint that owns that motor node;
//! commands to nodes nobody here owns are left to the `rx_unclaimed` counter.
//!
//! The condition holds for [`FOREIGN_MASTER_HOLD`] after the last such frame, so the `foreign-master` fault
//! re-latches every cycle while the other master runs and a clear is refused until it has been quiet that long.
//! This module only remembers what was seen; the fault itself, its latch and the reaction are the joint's
//! ([`super::slot`]) like every other bus condition. Fixed arrays, no allocation.

use rtd_can::protocol::{MessageKind, NodeId};
use rtd_time::Nanos;

/// How long after another master's last frame its condition still holds, ns: longer than any sane master's
/// period (a 100 Hz master sends every 10 ms), short enough for an operator's `jog clear` once it is gone.
pub const FOREIGN_MASTER_HOLD: Nanos = Nanos(250_000_000);

const NODES: usize = 128;

/// The last foreign master frames seen on one bus.
#[derive(Clone, Copy, Debug)]
pub(super) struct ForeignMaster {
    /// The last foreign SYNC: when, and its id.
    sync: Option<(Nanos, u16)>,
    /// The last foreign motor command per motor node id.
    command: [Option<Nanos>; NODES],
}

impl ForeignMaster {
    pub(super) const fn new() -> Self {
        Self {
            sync: None,
            command: [None; NODES],
        }
    }

    /// Note a decoded master frame (SYNC or motor command) with identifier `id` at `now`; true if it is one.
    pub(super) fn observe(&mut self, id: u16, now: Nanos) -> bool {
        match MessageKind::from_id(id) {
            Some((MessageKind::Sync, _)) => {
                self.sync = Some((now, id));
                true
            }
            Some((MessageKind::MotorCommand, Some(node))) => {
                if let Some(slot) = self.command.get_mut(usize::from(node.get())) {
                    *slot = Some(now);
                }
                true
            }
            _ => false,
        }
    }

    /// The identifier of a foreign master frame that concerns the joint with motor board `motor` and was seen
    /// within [`FOREIGN_MASTER_HOLD`] before `now`: a SYNC first, else a command to `motor`.
    pub(super) fn seen_for(&self, motor: NodeId, now: Nanos) -> Option<u16> {
        let recent = |at: Nanos| now.saturating_sub(at) <= FOREIGN_MASTER_HOLD;
        if let Some((at, id)) = self.sync
            && recent(at)
        {
            return Some(id);
        }
        self.command
            .get(usize::from(motor.get()))
            .copied()
            .flatten()
            .filter(|&at| recent(at))
            .map(|_| MessageKind::MotorCommand.cob_id(motor))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn syncs_concern_every_joint_commands_only_their_node_and_both_expire() {
        let (n2, n4) = (NodeId::new(2).unwrap(), NodeId::new(4).unwrap());
        let mut f = ForeignMaster::new();
        assert!(
            !f.observe(0x101, Nanos(0)),
            "a resolver sample is a board's frame"
        );
        assert!(!f.observe(0x182, Nanos(0)));
        assert_eq!(f.seen_for(n2, Nanos(0)), None);
        assert!(f.observe(0x204, Nanos(10 * MS)));
        assert_eq!(f.seen_for(n4, Nanos(10 * MS)), Some(0x204));
        assert_eq!(f.seen_for(n2, Nanos(10 * MS)), None, "a command to another node");
        assert!(f.observe(0x080, Nanos(20 * MS)));
        assert_eq!(f.seen_for(n2, Nanos(20 * MS)), Some(0x080));
        assert_eq!(f.seen_for(n4, Nanos(20 * MS)), Some(0x080), "SYNC first");
        let later = Nanos(20 * MS + FOREIGN_MASTER_HOLD.0);
        assert_eq!(f.seen_for(n2, later), Some(0x080), "still within the hold");
        assert_eq!(f.seen_for(n2, Nanos(later.0 + 1)), None);
        assert_eq!(f.seen_for(n4, Nanos(later.0 + 1)), None);
    }
}
