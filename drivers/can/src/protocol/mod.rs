//! The joint boards' CAN protocol: sans-I/O codecs, one struct per message.
//!
//! Pure functions of bytes: no time, no I/O, no allocation, no state. The DBC file
//! `drivers/can/rtd_joint.dbc` is the human- and tool-readable spec; the tests prove this code agrees
//! with it. Sequencing (who sends when, counters, timeouts, retries) is the caller's job: the daemon
//! drives the SYNC cycle, the simulator plays the boards.
//!
//! # The cycle
//! Once per control period the daemon sends [`Sync`]. Every resolver board answers with a
//! [`ResolverSample`] latched at the SYNC, every motor board with a [`MotorStatus`] (and, every
//! [`HEALTH_EVERY_SYNCS`]-th SYNC, see [`health_due`], a [`MotorHealth`]). The daemon then sends one
//! [`MotorCommand`] per motor board. Each command re-arms the board's watchdog.
//!
//! # Messages (classic CAN 2.0A, 1 Mbit/s, little-endian signals)
//! | message          | COB-ID          | DLC | bytes 0-1            | bytes 2-3              | byte 4        | byte 5    |
//! |------------------|-----------------|-----|----------------------|------------------------|---------------|-----------|
//! | [`Sync`]         | `0x080`         | 2   | counter, CRC         |                        |               |           |
//! | [`ResolverSample`]| `0x100 + node` | 8   | angle u16, 2π/65536 rad | velocity i16, 2π·125/32768 rad/s | AD2S1210 faults | reserved |
//! | [`MotorStatus`]  | `0x180 + node`  | 8   | i_q i16, 0.001 A     | i_d i16, 0.001 A       | state         | faults    |
//! | [`MotorCommand`] | `0x200 + node`  | 8   | i_q cmd i16, 0.001 A | watchdog u16, 1 ms     | flags (b0 enable, b1 clear faults) | reserved |
//! | [`MotorHealth`]  | `0x280 + node`  | 8   | V_bus u16, 0.01 V    | temperature i16, 0.1 °C| reserved      | reserved  |
//!
//! In every frame the second-to-last byte is a rolling counter (u8, +1 per frame of that message and
//! sender, wrapping) and the last byte a CRC-8/SAE-J1850 over the id and the preceding bytes
//! ([`crc`]). Reserved bits are sent as 0 and ignored on receipt (room for compatible extensions).
//! Node ids are 1..=127 ([`NodeId`]); each joint has one for its resolver board and one for its motor board.
//!
//! Scaling lives in [`scaling`]: encoding rounds and saturates, NaN is an [`EncodeError`]. Decoding
//! checks id, length, CRC and enumerations and returns a [`DecodeError`]; it never panics on any input.
//!
//! Naming note: the SYNC message type is called `Sync` as in the protocol. It shadows the
//! `core::marker::Sync` trait when glob-imported; import it by name or as `protocol::Sync`.

mod bits;
pub mod budget;
pub mod crc;
mod error;
mod id;
mod motor;
mod resolver;
pub mod scaling;

pub use budget::{
    BITRATE_BPS, bits_to_ns, cycle_bits, cycle_bits_for_nodes, frame_bits_worst_case, peak_cycle_bits,
    reply_bits,
};
pub use error::{DecodeError, EncodeError, Signal};
pub use id::{MessageKind, NODE_MASK, NodeId};
pub use motor::{
    CMD_FLAG_CLEAR_FAULTS, CMD_FLAG_ENABLE, MotorCommand, MotorFaults, MotorHealth, MotorState, MotorStatus,
};
pub use resolver::{ResolverFaults, ResolverSample};

use crate::frame::CanFrame;

/// Data length of every node message, bytes.
pub const FRAME_LEN: usize = 8;
/// Data length of the SYNC message, bytes (counter + CRC).
pub const SYNC_LEN: usize = 2;
/// A motor board sends [`MotorHealth`] in answer to one SYNC in this many (a power of two, so the
/// schedule is regular across the wrap of the 8-bit SYNC counter).
pub const HEALTH_EVERY_SYNCS: u8 = 8;

/// The health slot of a motor board: it sends [`MotorHealth`] when `sync.counter % 8 == slot`.
#[must_use]
pub const fn health_slot(motor_node: NodeId) -> u8 {
    motor_node.get() % HEALTH_EVERY_SYNCS
}

/// Whether motor board `motor_node` sends [`MotorHealth`] in answer to the SYNC with `sync_counter`.
/// Staggered by node id so that the health frames of several joints spread over the cycles.
#[must_use]
pub const fn health_due(sync_counter: u8, motor_node: NodeId) -> bool {
    sync_counter % HEALTH_EVERY_SYNCS == health_slot(motor_node)
}

/// The SYNC message: starts a control cycle on the bus. Sent by the daemon once per period.
///
/// Wire layout: id `0x080`, DLC 2: byte 0 counter, byte 1 CRC-8.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Sync {
    /// Rolling cycle counter, +1 per SYNC (wrapping). Boards echo nothing of it, but use it for the
    /// health schedule ([`health_due`]) and to detect missed SYNCs.
    pub counter: u8,
}

impl Sync {
    /// The SYNC frame.
    #[must_use]
    pub fn encode(&self) -> CanFrame {
        seal(
            MessageKind::Sync.base_id(),
            [self.counter, 0, 0, 0, 0, 0, 0, 0],
            SYNC_LEN,
        )
    }
}

/// Any protocol message, with the node it is addressed to or sent by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// SYNC (broadcast, no node).
    Sync(Sync),
    /// Command to motor board `NodeId`.
    MotorCommand(NodeId, MotorCommand),
    /// Status from motor board `NodeId`.
    MotorStatus(NodeId, MotorStatus),
    /// Health from motor board `NodeId`.
    MotorHealth(NodeId, MotorHealth),
    /// Sample from resolver board `NodeId`.
    ResolverSample(NodeId, ResolverSample),
}

impl Message {
    /// The kind of message.
    #[must_use]
    pub const fn kind(&self) -> MessageKind {
        match self {
            Message::Sync(_) => MessageKind::Sync,
            Message::MotorCommand(..) => MessageKind::MotorCommand,
            Message::MotorStatus(..) => MessageKind::MotorStatus,
            Message::MotorHealth(..) => MessageKind::MotorHealth,
            Message::ResolverSample(..) => MessageKind::ResolverSample,
        }
    }

    /// The node id, `None` for SYNC.
    #[must_use]
    pub const fn node(&self) -> Option<NodeId> {
        match self {
            Message::Sync(_) => None,
            Message::MotorCommand(n, _)
            | Message::MotorStatus(n, _)
            | Message::MotorHealth(n, _)
            | Message::ResolverSample(n, _) => Some(*n),
        }
    }

    /// The message's rolling counter.
    #[must_use]
    pub const fn counter(&self) -> u8 {
        match self {
            Message::Sync(m) => m.counter,
            Message::MotorCommand(_, m) => m.counter,
            Message::MotorStatus(_, m) => m.counter,
            Message::MotorHealth(_, m) => m.counter,
            Message::ResolverSample(_, m) => m.counter,
        }
    }

    /// The frame of this message.
    ///
    /// # Errors
    /// [`EncodeError::NotANumber`] if a scaled field is NaN.
    pub fn encode(&self) -> Result<CanFrame, EncodeError> {
        match self {
            Message::Sync(m) => Ok(m.encode()),
            Message::MotorCommand(n, m) => m.encode(*n),
            Message::MotorStatus(n, m) => m.encode(*n),
            Message::MotorHealth(n, m) => m.encode(*n),
            Message::ResolverSample(n, m) => Ok(m.encode(*n)),
        }
    }
}

/// Decode any protocol frame.
///
/// # Errors
/// [`DecodeError::UnknownId`] for ids the protocol does not use, [`DecodeError::BadLength`] for a wrong
/// DLC, [`DecodeError::BadCrc`] for a CRC mismatch, [`DecodeError::BadMotorState`] for an undefined
/// state value, checked in that order.
pub fn decode(frame: &CanFrame) -> Result<Message, DecodeError> {
    let id = frame.id();
    let (kind, node) = MessageKind::from_id(id).ok_or(DecodeError::UnknownId(id))?;
    let len = frame.len();
    if len != kind.dlc() {
        // Both lengths are <= 8: lossless.
        #[allow(clippy::cast_possible_truncation)]
        return Err(DecodeError::BadLength {
            id,
            expected: kind.dlc() as u8,
            actual: len as u8,
        });
    }
    let data = frame.raw_data();
    let (body, crc) = frame.data().split_at(len.saturating_sub(1));
    let received = crc.first().copied().unwrap_or(0);
    let expected = crc::frame_crc(id, body);
    if received != expected {
        return Err(DecodeError::BadCrc {
            id,
            expected,
            actual: received,
        });
    }
    // `from_id` returns a node for every kind but SYNC; the `None` arm is unreachable but keeps this total.
    Ok(match (kind, node) {
        (MessageKind::Sync, _) => Message::Sync(Sync { counter: data[0] }),
        (MessageKind::ResolverSample, Some(n)) => {
            Message::ResolverSample(n, ResolverSample::decode_body(data))
        }
        (MessageKind::MotorStatus, Some(n)) => Message::MotorStatus(n, MotorStatus::decode_body(id, data)?),
        (MessageKind::MotorCommand, Some(n)) => Message::MotorCommand(n, MotorCommand::decode_body(data)),
        (MessageKind::MotorHealth, Some(n)) => Message::MotorHealth(n, MotorHealth::decode_body(data)),
        (_, None) => return Err(DecodeError::UnknownId(id)),
    })
}

/// Finish a frame: write the CRC of `id` and `data[..len - 1]` into `data[len - 1]`. The caller has put
/// the counter at `len - 2`.
#[inline]
pub(crate) fn seal(id: u16, mut data: [u8; 8], len: usize) -> CanFrame {
    let len = len.clamp(1, 8);
    let (body, rest) = data.split_at_mut(len - 1);
    let crc = crc::frame_crc(id, body);
    if let Some(slot) = rest.first_mut() {
        *slot = crc;
    }
    CanFrame::from_parts(id, data, len)
}

#[cfg(test)]
mod tests;
