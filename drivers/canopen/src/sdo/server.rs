//! The SDO server (the node's side) over an [`ObjectDictionary`]: expedited and segmented upload and
//! download, aborts for what the dictionary refuses, for a wrong toggle and for block transfer.
//!
//! The server keeps no clock: a transfer a client abandons is replaced by the next initiate. No
//! allocation: a segmented value up to [`super::client::MAX_TRANSFER`] bytes is staged in the server.

use super::client::MAX_TRANSFER;
use super::{AbortCode, Addr, Chunk, SdoRequest, SdoResponse};
use crate::cob::NodeId;
use rtd_can::CanFrame;

/// What an SDO server serves: read and write of entries as bytes (little-endian for numbers).
pub trait ObjectDictionary {
    /// Writes the value of `addr` into `out`, returns its length.
    ///
    /// # Errors
    /// The abort code to answer with (no such object or sub-index, write-only, ...).
    fn read(&mut self, addr: Addr, out: &mut [u8]) -> Result<usize, AbortCode>;

    /// Stores `data` as the value of `addr`.
    ///
    /// # Errors
    /// The abort code to answer with (read-only, length or value out of range, device state, ...).
    fn write(&mut self, addr: Addr, data: &[u8]) -> Result<(), AbortCode>;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Idle,
    /// A segmented download: the next segment's toggle.
    Download(bool),
    /// A segmented upload: the next segment's toggle.
    Upload(bool),
}

/// The server side of one node's SDO channel.
#[derive(Clone, Debug)]
pub struct SdoServer {
    node: NodeId,
    phase: Phase,
    addr: Addr,
    buf: [u8; MAX_TRANSFER],
    len: usize,
    pos: usize,
}

impl SdoServer {
    /// The server of `node`.
    #[must_use]
    pub const fn new(node: NodeId) -> SdoServer {
        SdoServer {
            node,
            phase: Phase::Idle,
            addr: Addr::new(0, 0),
            buf: [0; MAX_TRANSFER],
            len: 0,
            pos: 0,
        }
    }

    fn abort(&mut self, addr: Addr, code: AbortCode) -> Option<CanFrame> {
        self.phase = Phase::Idle;
        Some(SdoResponse::Abort(addr, code).encode(self.node))
    }

    fn upload_segment(&mut self, toggle: bool) -> Option<CanFrame> {
        let rest = self.buf.get(self.pos..self.len).unwrap_or(&[]);
        let data = Chunk::from_slice(rest);
        self.pos += usize::from(data.len);
        let last = self.pos >= self.len;
        self.phase = if last { Phase::Idle } else { Phase::Upload(!toggle) };
        Some(SdoResponse::UploadSegment { toggle, data, last }.encode(self.node))
    }

    /// Feeds a frame; the answer to send, if it was a request to this server.
    pub fn handle_frame<D: ObjectDictionary + ?Sized>(
        &mut self,
        od: &mut D,
        frame: &CanFrame,
    ) -> Option<CanFrame> {
        let (node, request) = SdoRequest::decode(frame)?;
        if node != self.node {
            return None;
        }
        let respond = |r: SdoResponse| Some(r.encode(node));
        match (self.phase, request) {
            (_, SdoRequest::Abort(..)) => {
                self.phase = Phase::Idle;
                None
            }
            (_, SdoRequest::Block(addr)) => self.abort(addr, AbortCode::BAD_COMMAND),
            (_, SdoRequest::DownloadExpedited(addr, chunk)) => {
                self.phase = Phase::Idle;
                match od.write(addr, chunk.data()) {
                    Ok(()) => respond(SdoResponse::DownloadAck(addr)),
                    Err(code) => self.abort(addr, code),
                }
            }
            (_, SdoRequest::DownloadInitiate(addr, size)) => {
                if size.is_some_and(|s| s as usize > MAX_TRANSFER) {
                    return self.abort(addr, AbortCode::OUT_OF_MEMORY);
                }
                self.addr = addr;
                self.len = 0;
                self.phase = Phase::Download(false);
                respond(SdoResponse::DownloadAck(addr))
            }
            (Phase::Download(t), SdoRequest::DownloadSegment { toggle, data, last }) => {
                let addr = self.addr;
                if toggle != t {
                    return self.abort(addr, AbortCode::TOGGLE);
                }
                let Some(dst) = self.buf.get_mut(self.len..self.len + data.data().len()) else {
                    return self.abort(addr, AbortCode::OUT_OF_MEMORY);
                };
                dst.copy_from_slice(data.data());
                self.len += data.data().len();
                if !last {
                    self.phase = Phase::Download(!t);
                    return respond(SdoResponse::DownloadSegmentAck { toggle });
                }
                self.phase = Phase::Idle;
                let value = self.buf.get(..self.len).unwrap_or(&[]);
                match od.write(addr, value) {
                    Ok(()) => respond(SdoResponse::DownloadSegmentAck { toggle }),
                    Err(code) => self.abort(addr, code),
                }
            }
            (_, SdoRequest::UploadInitiate(addr)) => {
                self.phase = Phase::Idle;
                let len = match od.read(addr, &mut self.buf) {
                    Ok(len) => len.min(MAX_TRANSFER),
                    Err(code) => return self.abort(addr, code),
                };
                let value = self.buf.get(..len).unwrap_or(&[]);
                if (1..=4).contains(&len) {
                    return respond(SdoResponse::UploadExpedited(addr, Chunk::from_slice(value)));
                }
                self.addr = addr;
                self.len = len;
                self.pos = 0;
                self.phase = Phase::Upload(false);
                // len <= MAX_TRANSFER: lossless.
                #[allow(clippy::cast_possible_truncation)]
                respond(SdoResponse::UploadInitiate(addr, Some(len as u32)))
            }
            (Phase::Upload(t), SdoRequest::UploadSegment { toggle }) => {
                if toggle != t {
                    let addr = self.addr;
                    return self.abort(addr, AbortCode::TOGGLE);
                }
                self.upload_segment(toggle)
            }
            (_, SdoRequest::DownloadSegment { .. } | SdoRequest::UploadSegment { .. }) => {
                let addr = self.addr;
                self.abort(addr, AbortCode::BAD_COMMAND)
            }
        }
    }
}
