//! Any frame of the predefined connection set, decoded: what a trace viewer, the fuzz target and a
//! dispatcher use. Never panics on any input: a frame is a [`Message`] or a [`DecodeError`].

use crate::cob::{Function, NodeId, classify};
use crate::emcy::Emcy;
use crate::nmt::{self, NmtCommand, NmtState};
use crate::sdo::{SdoRequest, SdoResponse};
use crate::{heartbeat, sync};
use rtd_can::CanFrame;

/// A CANopen frame's meaning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Message {
    /// An NMT command to one node or (`None`) all.
    Nmt(NmtCommand, Option<NodeId>),
    /// SYNC, with its counter if it has one.
    Sync(Option<u8>),
    /// An emergency.
    Emcy(NodeId, Emcy),
    /// Transmit PDO 1..=4 of a node (its bytes are the frame's; the map gives them meaning).
    Tpdo(u8, NodeId, CanFrame),
    /// Receive PDO 1..=4 of a node.
    Rpdo(u8, NodeId, CanFrame),
    /// An SDO request to a node's server.
    SdoRequest(NodeId, SdoRequest),
    /// An SDO response from a node's server.
    SdoResponse(NodeId, SdoResponse),
    /// A heartbeat (or, with [`NmtState::BootUp`], the boot-up message).
    Heartbeat(NodeId, NmtState),
}

/// Why a frame is not a CANopen message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The id is outside the predefined connection set.
    #[error("CAN id {0:#05x} is not a CANopen id")]
    NotCanopen(u16),
    /// The id is a CANopen service's, but the data is not a valid frame of it (length, command).
    #[error("CAN id {0:#05x}: not a valid frame of its CANopen service")]
    Malformed(u16),
}

/// Decode any frame.
///
/// # Errors
/// [`DecodeError`] as above.
pub fn decode(frame: &CanFrame) -> Result<Message, DecodeError> {
    let id = frame.id();
    let (function, node) = classify(id).ok_or(DecodeError::NotCanopen(id))?;
    let bad = DecodeError::Malformed(id);
    Ok(match (function, node) {
        (Function::Nmt, _) => {
            let (c, target) = nmt::decode_command(frame).ok_or(bad)?;
            Message::Nmt(c, target)
        }
        (Function::Sync, _) => Message::Sync(sync::decode(frame).ok_or(bad)?),
        (Function::Emcy, _) => {
            let (n, e) = Emcy::decode(frame).ok_or(bad)?;
            Message::Emcy(n, e)
        }
        (Function::Tpdo(i), Some(n)) => Message::Tpdo(i, n, *frame),
        (Function::Rpdo(i), Some(n)) => Message::Rpdo(i, n, *frame),
        (Function::SdoRx, _) => {
            let (n, r) = SdoRequest::decode(frame).ok_or(bad)?;
            Message::SdoRequest(n, r)
        }
        (Function::SdoTx, _) => {
            let (n, r) = SdoResponse::decode(frame).ok_or(bad)?;
            Message::SdoResponse(n, r)
        }
        (Function::Heartbeat, _) => {
            let (n, s) = heartbeat::decode(frame).ok_or(bad)?;
            Message::Heartbeat(n, s)
        }
        (Function::Tpdo(_) | Function::Rpdo(_), None) => return Err(bad),
    })
}
