//! Per-bus bookkeeping of the engine: which joint owns which node id, the SYNC counter, the controller's
//! error condition, and the bus counters.
//!
//! The condition follows the controller's error reports: bus-off holds until a restart report,
//! error-passive until the controller reports warning level or error-active again. The joints' safety checks
//! read it every cycle, so a bus that stays bad re-latches its faults after a clear.

use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusErrorEvent, CanBus};
use rtd_can::protocol::{MessageKind, NodeId};
use rtd_ipc_types::BusCounters;

use super::cia402::master::MasterBeat;
use super::foreign::ForeignMaster;
use rtd_time::Nanos;

/// Node ids are 7 bits.
const NODES: usize = 128;

/// The controller condition a joint's safety checks see.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusCondition {
    /// The controller is bus-off (until a restart report).
    pub bus_off: bool,
    /// The controller is error-passive (until it reports warning level or error-active again).
    pub error_passive: bool,
    /// The controller is at the error-warning level.
    pub warning: bool,
    /// Another master's frame concerning this joint was seen recently (its identifier; see [`super::foreign`]).
    pub foreign_master: Option<u16>,
}

/// One bus as the engine sees it.
#[derive(Debug)]
pub(super) struct BusSlot {
    /// Joint index owning each resolver node id.
    resolver_owner: [Option<u8>; NODES],
    /// Joint index owning each motor node id (status and health).
    motor_owner: [Option<u8>; NODES],
    /// Frames expected per cycle (2 per joint on the bus); 0 = unused bus, no SYNC sent.
    pub expected: usize,
    /// Counter of the next SYNC.
    pub sync_counter: u8,
    /// Joints on the paper's boards and on CiA 402 drives on this bus (a bus of drives only gets CANopen's SYNC).
    pub boards: usize,
    pub drives: usize,
    condition: BusCondition,
    /// Cumulative counters.
    pub counters: BusCounters,
    /// Frames of another master seen on this bus.
    pub foreign: ForeignMaster,
    /// rtd's own CANopen heartbeat on a bus with drives (`super::cia402::master`).
    pub master: Option<MasterBeat>,
}

impl BusSlot {
    pub(super) fn new() -> Self {
        Self {
            resolver_owner: [None; NODES],
            motor_owner: [None; NODES],
            expected: 0,
            sync_counter: 0,
            boards: 0,
            drives: 0,
            condition: BusCondition::default(),
            counters: BusCounters::ZERO,
            foreign: ForeignMaster::new(),
            master: None,
        }
    }

    fn table(&self, kind: MessageKind) -> Option<&[Option<u8>; NODES]> {
        match kind {
            MessageKind::ResolverSample => Some(&self.resolver_owner),
            MessageKind::MotorStatus | MessageKind::MotorHealth | MessageKind::MotorCommand => {
                Some(&self.motor_owner)
            }
            MessageKind::Sync => None,
        }
    }

    /// Register joint `joint` as the sender of `kind` frames from `node`; false if the node id is taken on this
    /// bus (by either board kind: two boards cannot share an id, their COB-IDs differ only by function).
    pub(super) fn claim(&mut self, kind: MessageKind, node: NodeId, joint: u8) -> bool {
        let i = usize::from(node.get());
        let taken = self.resolver_owner.get(i).copied().flatten().is_some()
            || self.motor_owner.get(i).copied().flatten().is_some();
        if taken {
            return false;
        }
        let table = match kind {
            MessageKind::ResolverSample => &mut self.resolver_owner,
            _ => &mut self.motor_owner,
        };
        match table.get_mut(i) {
            Some(slot) => {
                *slot = Some(joint);
                true
            }
            None => false,
        }
    }

    /// The joint index that sends `kind` frames from `node`.
    pub(super) fn owner(&self, kind: MessageKind, node: NodeId) -> Option<usize> {
        self.table(kind)?
            .get(usize::from(node.get()))
            .copied()
            .flatten()
            .map(usize::from)
    }

    /// The controller condition.
    #[cfg(test)]
    pub(super) fn condition(&self) -> BusCondition {
        self.condition
    }

    /// The condition as the joint with motor board `motor` sees it at `now`: the controller's, and whether
    /// another master is driving it.
    pub(super) fn condition_for(&self, motor: NodeId, now: Nanos) -> BusCondition {
        BusCondition {
            foreign_master: self.foreign.seen_for(motor, now),
            ..self.condition
        }
    }

    /// Record a controller error report.
    pub(super) fn on_error(&mut self, e: BusErrorEvent) {
        let c = &mut self.counters;
        c.error_frames = c.error_frames.wrapping_add(1);
        match e {
            BusErrorEvent::BusOff => {
                if !self.condition.bus_off {
                    c.bus_off_events = c.bus_off_events.wrapping_add(1);
                }
                self.condition.bus_off = true;
            }
            BusErrorEvent::Restarted => self.condition = BusCondition::default(),
            BusErrorEvent::ErrorPassive => {
                if !self.condition.error_passive {
                    c.error_passive_events = c.error_passive_events.wrapping_add(1);
                }
                self.condition.error_passive = true;
            }
            BusErrorEvent::ErrorWarning => {
                self.condition.error_passive = false;
                self.condition.warning = true;
            }
            BusErrorEvent::ErrorActive => {
                self.condition.error_passive = false;
                self.condition.warning = false;
            }
            _ => {}
        }
    }

    /// Flush the transport's batch (CAN over UDP), counting the outcome like a send; true if it went out.
    pub(super) fn flush<B: CanBus>(&mut self, bus: &mut B) -> bool {
        let outcome = bus.flush();
        self.count_tx_error(outcome)
    }

    /// Send `frame`, counting the outcome; true if it was queued.
    pub(super) fn send<B: CanBus>(&mut self, bus: &mut B, frame: &CanFrame) -> bool {
        let queued = self.count_tx_error(bus.send(frame));
        if queued {
            self.counters.tx_frames = self.counters.tx_frames.wrapping_add(1);
        }
        queued
    }

    /// Count a failed transmit (full queue, bus-off); true if `outcome` is `Ok`.
    fn count_tx_error(&mut self, outcome: Result<(), BusError>) -> bool {
        match outcome {
            Ok(()) => true,
            Err(BusError::TxFull) => {
                self.counters.tx_full = self.counters.tx_full.wrapping_add(1);
                false
            }
            Err(BusError::BusOff) => {
                if !self.condition.bus_off {
                    self.counters.bus_off_events = self.counters.bus_off_events.wrapping_add(1);
                }
                self.condition.bus_off = true;
                false
            }
            Err(_) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_ids_are_unique_per_bus_across_board_kinds() {
        let mut b = BusSlot::new();
        let n1 = NodeId::new(1).unwrap();
        let n2 = NodeId::new(2).unwrap();
        assert!(b.claim(MessageKind::ResolverSample, n1, 0));
        assert!(!b.claim(MessageKind::MotorStatus, n1, 1));
        assert!(b.claim(MessageKind::MotorStatus, n2, 0));
        assert_eq!(b.owner(MessageKind::ResolverSample, n1), Some(0));
        assert_eq!(b.owner(MessageKind::MotorHealth, n2), Some(0));
        assert_eq!(b.owner(MessageKind::MotorStatus, n1), None);
    }

    #[test]
    fn condition_follows_error_reports() {
        let mut b = BusSlot::new();
        b.on_error(BusErrorEvent::ErrorPassive);
        b.on_error(BusErrorEvent::ErrorPassive);
        assert!(b.condition().error_passive);
        assert_eq!(b.counters.error_passive_events, 1);
        b.on_error(BusErrorEvent::ErrorWarning);
        assert_eq!(
            b.condition(),
            BusCondition {
                bus_off: false,
                error_passive: false,
                warning: true,
                foreign_master: None,
            }
        );
        b.on_error(BusErrorEvent::BusOff);
        assert!(b.condition().bus_off);
        b.on_error(BusErrorEvent::Restarted);
        assert_eq!(b.condition(), BusCondition::default());
        assert_eq!(b.counters.error_frames, 5);
        assert_eq!(b.counters.bus_off_events, 1);
    }
}
