//! Routing one received frame to the joint that owns its node id: decode, count, and hand it to the joint's
//! slot (resolver sample, motor status or health, a CRC error; a CiA 402 drive's TPDO, EMCY or heartbeat), or note another master's SYNC or command in
//! the bus's foreign-master record. It decides nothing about timeouts or faults: the joints' checks do.

use rtd_can::CanFrame;
use rtd_can::protocol::{self, DecodeError, Message, MessageKind};
use rtd_time::Nanos;

use super::bus::BusSlot;
use super::cia402::wire::{self as cia402_wire, DriveFrameError};
use super::runtime::JointRuntime;

/// Frame `frame` received on `bus` at `now` (`late`: after its cycle's window), for the joints of the engine.
#[inline]
pub(super) fn frame(
    bus: &mut BusSlot,
    joints: &mut [JointRuntime],
    frame: &CanFrame,
    now: Nanos,
    late: bool,
) {
    bus.counters.rx_frames = bus.counters.rx_frames.wrapping_add(1);
    // Another master's CANopen SYNC, on any bus: the boards' decoder would only count it as unclaimed.
    if cia402_wire::is_canopen_sync(frame) {
        bus.foreign.observe(frame.id(), now);
        bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1);
        return;
    }
    if bus.drives > 0 && cia402_frame(bus, joints, frame, now, late) {
        return;
    }
    match protocol::decode(frame) {
        Ok(Message::ResolverSample(node, sample)) => {
            match bus
                .owner(MessageKind::ResolverSample, node)
                .and_then(|j| joints.get_mut(j))
            {
                Some(joint) => joint.on_resolver(now, sample, late),
                None => bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1),
            }
        }
        Ok(Message::MotorStatus(node, status)) => {
            match bus
                .owner(MessageKind::MotorStatus, node)
                .and_then(|j| joints.get_mut(j))
            {
                Some(joint) => joint.on_motor_status(now, status, late),
                None => bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1),
            }
        }
        Ok(Message::MotorHealth(node, health)) => {
            match bus
                .owner(MessageKind::MotorStatus, node)
                .and_then(|j| joints.get_mut(j))
            {
                Some(joint) => joint.on_motor_health(health),
                None => bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1),
            }
        }
        Err(DecodeError::BadCrc { id, .. }) => {
            let owner = MessageKind::from_id(id).and_then(|(kind, node)| {
                let kind = if kind == MessageKind::MotorHealth {
                    MessageKind::MotorStatus
                } else {
                    kind
                };
                node.and_then(|n| bus.owner(kind, n))
            });
            match owner.and_then(|j| joints.get_mut(j)) {
                Some(joint) => joint.on_crc_error(),
                None => bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1),
            }
        }
        // Another master's SYNC or command (no transport hands us our own): the joints it concerns see it
        // in their bus condition.
        Ok(Message::Sync(_) | Message::MotorCommand(..)) => {
            bus.foreign.observe(frame.id(), now);
            bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1);
        }
        // Foreign ids, bad lengths or states.
        Err(_) => {
            bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1);
        }
    }
}

/// A frame from a CiA 402 drive of this bus (TPDO, EMCY, heartbeat): handled
/// here (true), else left to the boards' protocol (false: the node is a board's, or the function is not one of
/// a drive's cyclic frames).
fn cia402_frame(
    bus: &mut BusSlot,
    joints: &mut [JointRuntime],
    frame: &CanFrame,
    now: Nanos,
    late: bool,
) -> bool {
    if frame.id() == cia402_wire::SYNC_ID {
        // The paper's SYNC (DLC 2, CRC) is the boards' decoder's (a CANopen SYNC was taken above).
        return false;
    }
    let Some(node) = protocol::NodeId::new(cia402_wire::node_of(frame.id())) else {
        return false;
    };
    let Some(joint) = bus
        .owner(MessageKind::MotorStatus, node)
        .and_then(|j| joints.get_mut(j))
        .filter(|j| j.cia402.is_some())
    else {
        return false;
    };
    match cia402_wire::decode(frame) {
        Ok(decoded) => joint.on_drive_frame(now, decoded, late),
        // An SDO reply, a heartbeat of the wrong length: not the cycle's.
        Err(DriveFrameError::NotCyclic | DriveFrameError::Malformed) => {
            bus.counters.rx_unclaimed = bus.counters.rx_unclaimed.wrapping_add(1);
        }
    }
    true
}
