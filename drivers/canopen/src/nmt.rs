//! NMT: the master's commands (id 0x000, two bytes: command specifier, node id or 0 for all) and the
//! node's NMT state as its heartbeat reports it, with the node side's state machine ([`NmtSlave`]).
//!
//! What it does not do: node guarding (superseded by heartbeat; rtd does not use it) or LSS.

use crate::cob::{Function, NMT_ID, NodeId, frame};
use rtd_can::CanFrame;

/// An NMT command specifier.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NmtCommand {
    /// Start remote node: to Operational (PDOs run).
    Start = 0x01,
    /// Stop remote node: to Stopped (only NMT and heartbeat).
    Stop = 0x02,
    /// Enter Pre-operational (SDO, no PDO).
    EnterPreOperational = 0x80,
    /// Reset node: application and communication reset, then boot-up.
    ResetNode = 0x81,
    /// Reset communication: communication objects to their defaults, then boot-up.
    ResetCommunication = 0x82,
}

impl NmtCommand {
    /// The command for a command specifier byte, `None` for an undefined one.
    #[must_use]
    pub const fn from_raw(raw: u8) -> Option<NmtCommand> {
        Some(match raw {
            0x01 => NmtCommand::Start,
            0x02 => NmtCommand::Stop,
            0x80 => NmtCommand::EnterPreOperational,
            0x81 => NmtCommand::ResetNode,
            0x82 => NmtCommand::ResetCommunication,
            _ => return None,
        })
    }

    /// The command's name as CiA 301 writes it.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            NmtCommand::Start => "start remote node",
            NmtCommand::Stop => "stop remote node",
            NmtCommand::EnterPreOperational => "enter pre-operational",
            NmtCommand::ResetNode => "reset node",
            NmtCommand::ResetCommunication => "reset communication",
        }
    }

    /// The NMT frame addressed to `target` (`None`: every node).
    #[must_use]
    pub fn encode(self, target: Option<NodeId>) -> CanFrame {
        let node = target.map_or(0, NodeId::get);
        frame(NMT_ID, [self as u8, node, 0, 0, 0, 0, 0, 0], 2)
    }
}

/// The NMT state a node reports in its heartbeat (byte 0 of 0x700 + n).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// The boot-up message (sent once on entering Pre-operational after a reset).
    BootUp = 0x00,
    /// Stopped.
    Stopped = 0x04,
    /// Operational.
    Operational = 0x05,
    /// Pre-operational.
    PreOperational = 0x7F,
}

impl NmtState {
    /// The state for a heartbeat byte (bit 7, the node-guarding toggle, is ignored), `None` for others.
    #[must_use]
    pub const fn from_raw(raw: u8) -> Option<NmtState> {
        Some(match raw & 0x7F {
            0x00 => NmtState::BootUp,
            0x04 => NmtState::Stopped,
            0x05 => NmtState::Operational,
            0x7F => NmtState::PreOperational,
            _ => return None,
        })
    }

    /// The state's name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            NmtState::BootUp => "boot-up",
            NmtState::Stopped => "stopped",
            NmtState::Operational => "operational",
            NmtState::PreOperational => "pre-operational",
        }
    }
}

/// An NMT command frame decoded: the command and its target (`None`: every node).
///
/// # Errors
/// `None` when the frame is not id 0x000 with two bytes, a defined command and a target of 0..=127.
#[must_use]
pub fn decode_command(frame: &CanFrame) -> Option<(NmtCommand, Option<NodeId>)> {
    let [cs, node] = *frame.data() else { return None };
    if frame.id() != NMT_ID || node > 127 {
        return None;
    }
    Some((NmtCommand::from_raw(cs)?, NodeId::new(node)))
}

/// What a node does after an NMT command: the state machine of the node side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NmtSlave {
    node: NodeId,
    state: NmtState,
}

/// What the node must do after [`NmtSlave::handle_command`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NmtEffect {
    /// Nothing (not addressed to it, or no change).
    None,
    /// The state changed to the one given.
    Changed(NmtState),
    /// Reset the communication objects (and for [`NmtCommand::ResetNode`], the application), then send
    /// the boot-up message ([`NmtSlave::boot_up`]); the node is Pre-operational after it.
    Reset(NmtCommand),
}

impl NmtSlave {
    /// A node that has not booted yet (call [`Self::boot_up`] to send its boot-up message).
    #[must_use]
    pub const fn new(node: NodeId) -> NmtSlave {
        NmtSlave {
            node,
            state: NmtState::BootUp,
        }
    }

    /// The node's state (`BootUp` until the boot-up message is out).
    #[must_use]
    pub const fn state(&self) -> NmtState {
        self.state
    }

    /// The boot-up message (0x700 + n, one byte 0x00); the node is Pre-operational from now on.
    pub fn boot_up(&mut self) -> CanFrame {
        self.state = NmtState::PreOperational;
        frame(
            Function::Heartbeat.cob_id(self.node),
            [NmtState::BootUp as u8, 0, 0, 0, 0, 0, 0, 0],
            1,
        )
    }

    /// Apply an NMT command frame (others are ignored).
    pub fn handle_command(&mut self, frame: &CanFrame) -> NmtEffect {
        let Some((command, target)) = decode_command(frame) else {
            return NmtEffect::None;
        };
        if target.is_some_and(|t| t != self.node) {
            return NmtEffect::None;
        }
        let next = match command {
            NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                self.state = NmtState::BootUp;
                return NmtEffect::Reset(command);
            }
            NmtCommand::Start => NmtState::Operational,
            NmtCommand::Stop => NmtState::Stopped,
            NmtCommand::EnterPreOperational => NmtState::PreOperational,
        };
        if self.state == NmtState::BootUp || self.state == next {
            return NmtEffect::None;
        }
        self.state = next;
        NmtEffect::Changed(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_round_trip_and_drive_the_node() {
        let n5 = NodeId::new(5).unwrap();
        let f = NmtCommand::ResetCommunication.encode(Some(n5));
        assert_eq!(f.to_string(), "000#8205");
        assert_eq!(
            decode_command(&f),
            Some((NmtCommand::ResetCommunication, Some(n5)))
        );
        assert_eq!(NmtCommand::Start.encode(None).to_string(), "000#0100");

        let mut node = NmtSlave::new(n5);
        assert_eq!(node.boot_up().to_string(), "705#00");
        assert_eq!(node.state(), NmtState::PreOperational);
        let other = NmtCommand::Start.encode(NodeId::new(6));
        assert_eq!(node.handle_command(&other), NmtEffect::None);
        assert_eq!(
            node.handle_command(&NmtCommand::Start.encode(None)),
            NmtEffect::Changed(NmtState::Operational)
        );
        assert_eq!(
            node.handle_command(&f),
            NmtEffect::Reset(NmtCommand::ResetCommunication)
        );
        assert_eq!(node.state(), NmtState::BootUp);
        // Not booted: a start waits for the boot-up.
        assert_eq!(
            node.handle_command(&NmtCommand::Start.encode(Some(n5))),
            NmtEffect::None
        );
    }

    #[test]
    fn bad_nmt_frames_are_none() {
        assert_eq!(decode_command(&CanFrame::new(0, &[0x01]).unwrap()), None);
        assert_eq!(decode_command(&CanFrame::new(0, &[0x03, 0]).unwrap()), None);
        assert_eq!(decode_command(&CanFrame::new(0, &[0x01, 200]).unwrap()), None);
        assert_eq!(decode_command(&CanFrame::new(1, &[0x01, 0]).unwrap()), None);
        assert_eq!(NmtState::from_raw(0x85), Some(NmtState::Operational));
        assert_eq!(NmtState::from_raw(0x03), None);
    }
}
