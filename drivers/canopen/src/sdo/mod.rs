//! SDO: the confirmed access to a node's object dictionary. Expedited (up to 4 bytes in one frame) and
//! segmented (7 bytes per segment, a toggle bit) upload and download, and aborts with their codes.
//!
//! - [`SdoRequest`] / [`SdoResponse`]: the frames' codecs (client to server on 0x600 + n, server to
//!   client on 0x580 + n), pure functions of bytes;
//! - [`client::SdoClient`]: the master's side, one transfer at a time, with its timeout;
//! - [`server::SdoServer`]: the node's side over an [`server::ObjectDictionary`].
//!
//! What it does not do: SDO block transfer (a server answers its command specifiers with abort
//! 0x05040001, a client never starts one), several SDO channels, or remapped SDO COB-IDs.

pub mod abort;
pub mod client;
pub mod server;

pub use crate::od::Addr;
pub use abort::AbortCode;

use crate::cob::{Function, NodeId, classify, frame};
use rtd_can::CanFrame;

/// Up to 7 data bytes of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Chunk {
    /// The bytes; those past `len` are zero.
    pub bytes: [u8; 7],
    /// How many are used, 0..=7 (expedited transfers: 1..=4).
    pub len: u8,
}

impl Chunk {
    /// The used bytes.
    #[must_use]
    pub fn data(&self) -> &[u8] {
        self.bytes.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// The first `data.len().min(7)` bytes of `data`.
    #[must_use]
    pub fn from_slice(data: &[u8]) -> Chunk {
        let mut c = Chunk::default();
        for (d, s) in c.bytes.iter_mut().zip(data) {
            *d = *s;
            c.len += 1;
        }
        c
    }
}

/// A frame from client to server (0x600 + n).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Initiate download, expedited: 1..=4 bytes in this frame.
    DownloadExpedited(Addr, Chunk),
    /// Initiate download, segmented: the size when indicated, segments follow.
    DownloadInitiate(Addr, Option<u32>),
    /// A download segment (toggle starts at 0; `last` is the c bit).
    DownloadSegment {
        /// The toggle bit.
        toggle: bool,
        /// 0..=7 data bytes.
        data: Chunk,
        /// No more segments follow.
        last: bool,
    },
    /// Initiate upload.
    UploadInitiate(Addr),
    /// Request the next upload segment.
    UploadSegment {
        /// The toggle bit.
        toggle: bool,
    },
    /// Abort the transfer.
    Abort(Addr, AbortCode),
    /// A block transfer command (ccs 5 or 6): not supported, answered with an abort.
    Block(Addr),
}

/// A frame from server to client (0x580 + n).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// Initiate download response: the write (or the start of a segmented one) was accepted.
    DownloadAck(Addr),
    /// Download segment response.
    DownloadSegmentAck {
        /// The toggle bit of the segment acknowledged.
        toggle: bool,
    },
    /// Initiate upload response, expedited: the value is in this frame.
    UploadExpedited(Addr, Chunk),
    /// Initiate upload response, segmented: the size when indicated, segments follow.
    UploadInitiate(Addr, Option<u32>),
    /// An upload segment.
    UploadSegment {
        /// The toggle bit.
        toggle: bool,
        /// 0..=7 data bytes.
        data: Chunk,
        /// No more segments follow.
        last: bool,
    },
    /// The server aborted.
    Abort(Addr, AbortCode),
}

const CS_SHIFT: u8 = 5;

fn addr_bytes(addr: Addr) -> [u8; 3] {
    let [i0, i1] = addr.index.to_le_bytes();
    [i0, i1, addr.sub]
}

fn addr_of(d: &[u8; 8]) -> Addr {
    let [_, i0, i1, sub, ..] = *d;
    Addr::new(u16::from_le_bytes([i0, i1]), sub)
}

fn u32_of(d: &[u8; 8]) -> u32 {
    let [.., a, b, c, e] = *d;
    u32::from_le_bytes([a, b, c, e])
}

/// The initiate frame's value part: `e`/`s`/`n` bits and bytes 4..8.
fn initiate_value(d: &[u8; 8]) -> Result<Chunk, Option<u32>> {
    let b0 = d[0];
    let expedited = b0 & 0x02 != 0;
    let size_indicated = b0 & 0x01 != 0;
    if expedited {
        let n = if size_indicated { (b0 >> 2) & 0x03 } else { 0 };
        let [.., a, b, c, e] = *d;
        let mut chunk = Chunk::from_slice(&[a, b, c, e]);
        chunk.len = 4 - n;
        for byte in chunk.bytes.iter_mut().skip(usize::from(chunk.len)) {
            *byte = 0;
        }
        Ok(chunk)
    } else {
        Err(size_indicated.then(|| u32_of(d)))
    }
}

fn initiate_bytes(cs: u8, addr: Addr, value: Result<Chunk, Option<u32>>) -> [u8; 8] {
    let [i0, i1, sub] = addr_bytes(addr);
    let (flags, v) = match value {
        Ok(chunk) => {
            let len = chunk.len.clamp(1, 4);
            let [a, b, c, e, ..] = chunk.bytes;
            let mut v = [a, b, c, e];
            for byte in v.iter_mut().skip(usize::from(len)) {
                *byte = 0;
            }
            (((4 - len) << 2) | 0x03, v)
        }
        Err(Some(size)) => (0x01, size.to_le_bytes()),
        Err(None) => (0x00, [0; 4]),
    };
    let [a, b, c, e] = v;
    [(cs << CS_SHIFT) | flags, i0, i1, sub, a, b, c, e]
}

fn segment_bytes(cs: u8, toggle: bool, data: Chunk, last: bool) -> [u8; 8] {
    let len = data.len.min(7);
    let mut out = [0u8; 8];
    out[0] = (cs << CS_SHIFT) | (u8::from(toggle) << 4) | ((7 - len) << 1) | u8::from(last);
    for (d, s) in out.iter_mut().skip(1).zip(data.data()) {
        *d = *s;
    }
    out
}

fn segment_of(d: &[u8; 8]) -> (bool, Chunk, bool) {
    let b0 = d[0];
    let len = 7 - ((b0 >> 1) & 0x07);
    let [_, rest @ ..] = *d;
    let mut chunk = Chunk::from_slice(&rest);
    chunk.len = len;
    for byte in chunk.bytes.iter_mut().skip(usize::from(len)) {
        *byte = 0;
    }
    (b0 & 0x10 != 0, chunk, b0 & 0x01 != 0)
}

fn abort_bytes(addr: Addr, code: AbortCode) -> [u8; 8] {
    let [i0, i1, sub] = addr_bytes(addr);
    let [a, b, c, e] = code.0.to_le_bytes();
    [0x80, i0, i1, sub, a, b, c, e]
}

/// The node and the 8 bytes of an SDO frame of `function`, `None` otherwise. CiA 301 SDO frames have
/// DLC 8; shorter ones (some stacks send them) are taken zero-padded.
fn sdo_frame(frame: &CanFrame, function: Function) -> Option<(NodeId, [u8; 8])> {
    let (f, Some(node)) = classify(frame.id())? else {
        return None;
    };
    if f != function || frame.is_empty() {
        return None;
    }
    Some((node, *frame.raw_data()))
}

impl SdoRequest {
    /// The frame to the server of `node`.
    #[must_use]
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let data = match *self {
            SdoRequest::DownloadExpedited(addr, chunk) => initiate_bytes(1, addr, Ok(chunk)),
            SdoRequest::DownloadInitiate(addr, size) => initiate_bytes(1, addr, Err(size)),
            SdoRequest::DownloadSegment { toggle, data, last } => segment_bytes(0, toggle, data, last),
            SdoRequest::UploadInitiate(addr) => initiate_bytes(2, addr, Err(None)),
            SdoRequest::UploadSegment { toggle } => [0x60 | (u8::from(toggle) << 4), 0, 0, 0, 0, 0, 0, 0],
            SdoRequest::Abort(addr, code) => abort_bytes(addr, code),
            SdoRequest::Block(addr) => initiate_bytes(6, addr, Err(None)),
        };
        frame(Function::SdoRx.cob_id(node), data, 8)
    }

    /// The server's node and the request, `None` for a frame that is not 0x601..=0x67F with data or
    /// whose command specifier is undefined (7).
    #[must_use]
    pub fn decode(frame: &CanFrame) -> Option<(NodeId, SdoRequest)> {
        let (node, d) = sdo_frame(frame, Function::SdoRx)?;
        let request = match d[0] >> CS_SHIFT {
            0 => {
                let (toggle, data, last) = segment_of(&d);
                SdoRequest::DownloadSegment { toggle, data, last }
            }
            1 => match initiate_value(&d) {
                Ok(chunk) => SdoRequest::DownloadExpedited(addr_of(&d), chunk),
                Err(size) => SdoRequest::DownloadInitiate(addr_of(&d), size),
            },
            2 => SdoRequest::UploadInitiate(addr_of(&d)),
            3 => SdoRequest::UploadSegment {
                toggle: d[0] & 0x10 != 0,
            },
            4 => SdoRequest::Abort(addr_of(&d), AbortCode(u32_of(&d))),
            5 | 6 => SdoRequest::Block(addr_of(&d)),
            _ => return None,
        };
        Some((node, request))
    }
}

impl SdoResponse {
    /// The frame the server of `node` sends.
    #[must_use]
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let data = match *self {
            SdoResponse::DownloadAck(addr) => {
                let [i0, i1, sub] = addr_bytes(addr);
                [0x60, i0, i1, sub, 0, 0, 0, 0]
            }
            SdoResponse::DownloadSegmentAck { toggle } => {
                [0x20 | (u8::from(toggle) << 4), 0, 0, 0, 0, 0, 0, 0]
            }
            SdoResponse::UploadExpedited(addr, chunk) => initiate_bytes(2, addr, Ok(chunk)),
            SdoResponse::UploadInitiate(addr, size) => initiate_bytes(2, addr, Err(size)),
            SdoResponse::UploadSegment { toggle, data, last } => segment_bytes(0, toggle, data, last),
            SdoResponse::Abort(addr, code) => abort_bytes(addr, code),
        };
        frame(Function::SdoTx.cob_id(node), data, 8)
    }

    /// The server's node and the response, `None` for a frame that is not 0x581..=0x5FF with data or
    /// whose command specifier is not one a server sends.
    #[must_use]
    pub fn decode(frame: &CanFrame) -> Option<(NodeId, SdoResponse)> {
        let (node, d) = sdo_frame(frame, Function::SdoTx)?;
        let response = match d[0] >> CS_SHIFT {
            0 => {
                let (toggle, data, last) = segment_of(&d);
                SdoResponse::UploadSegment { toggle, data, last }
            }
            1 => SdoResponse::DownloadSegmentAck {
                toggle: d[0] & 0x10 != 0,
            },
            2 => match initiate_value(&d) {
                Ok(chunk) => SdoResponse::UploadExpedited(addr_of(&d), chunk),
                Err(size) => SdoResponse::UploadInitiate(addr_of(&d), size),
            },
            3 => SdoResponse::DownloadAck(addr_of(&d)),
            4 => SdoResponse::Abort(addr_of(&d), AbortCode(u32_of(&d))),
            _ => return None,
        };
        Some((node, response))
    }
}

#[cfg(test)]
mod tests;
