//! The SDO client (the master's side): one transfer at a time, expedited or segmented, with a timeout
//! per answer. Sans-I/O: [`SdoClient::download`] / [`SdoClient::upload`] return the first frame,
//! [`SdoClient::handle_frame`] takes the server's answers and returns what to send next or the outcome,
//! [`SdoClient::check_timeout`] turns a missing answer into an error (and the abort frame to send).
//!
//! No allocation: values up to [`MAX_TRANSFER`] bytes live in the client.

use super::{AbortCode, Addr, Chunk, SdoRequest, SdoResponse};
use crate::cob::NodeId;
use core::fmt;
use rtd_can::CanFrame;
use rtd_time::Nanos;

/// The longest value the client transfers (the largest object rtd reads is a device name string).
pub const MAX_TRANSFER: usize = 256;

/// Why a transfer failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoErrorKind {
    /// The server aborted with this code.
    Aborted(AbortCode),
    /// No answer within the timeout (the client sent abort 0x05040000).
    Timeout,
    /// The server's answer did not fit the transfer (the client sent an abort with this code: a wrong
    /// toggle, an unexpected command, a value too long for [`MAX_TRANSFER`]).
    Protocol(AbortCode),
    /// A download of more than [`MAX_TRANSFER`] bytes was asked for, or a transfer was started while one
    /// is running. Nothing was sent.
    Busy,
}

/// A failed transfer: the node, the object and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub struct SdoError {
    /// The server's node.
    pub node: NodeId,
    /// The object of the transfer.
    pub addr: Addr,
    /// Whether it was a download (write).
    pub write: bool,
    /// Why.
    pub kind: SdoErrorKind,
}

impl fmt::Display for SdoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let op = if self.write { "write" } else { "read" };
        let object = crate::od::Described(self.addr);
        write!(f, "node {}: SDO {op} of {object} ", self.node)?;
        match self.kind {
            SdoErrorKind::Aborted(code) => write!(f, "aborted by the drive: {code}"),
            SdoErrorKind::Timeout => f.write_str("got no answer in time"),
            SdoErrorKind::Protocol(code) => write!(f, "got an answer that does not fit the transfer: {code}"),
            SdoErrorKind::Busy => f.write_str("not started: a transfer is running or the value is too long"),
        }
    }
}

/// What [`SdoClient::handle_frame`] makes of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdoProgress {
    /// Not for this transfer (another node, no transfer running): nothing to do.
    Ignored,
    /// Send this frame next (a segment or a segment request).
    Send(CanFrame),
    /// The download is complete.
    Downloaded,
    /// The upload is complete; its bytes are [`SdoClient::uploaded`].
    Uploaded,
    /// The transfer failed. With `Some(frame)`, send that abort to the server.
    Failed(SdoError, Option<CanFrame>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Idle,
    /// Waiting for the initiate download response.
    DownloadInitiate,
    /// Waiting for the acknowledgement of the segment with this toggle.
    DownloadSegment(bool),
    UploadInitiate,
    /// Waiting for the upload segment with this toggle.
    UploadSegment(bool),
}

/// The client side of one node's SDO channel.
#[derive(Clone, Debug)]
pub struct SdoClient {
    node: NodeId,
    timeout: Nanos,
    phase: Phase,
    addr: Addr,
    deadline: Nanos,
    buf: [u8; MAX_TRANSFER],
    len: usize,
    /// Bytes sent (download) so far.
    pos: usize,
}

impl SdoClient {
    /// A client of `node`'s SDO server, waiting at most `timeout` for each answer.
    #[must_use]
    pub const fn new(node: NodeId, timeout: Nanos) -> SdoClient {
        SdoClient {
            node,
            timeout,
            phase: Phase::Idle,
            addr: Addr::new(0, 0),
            deadline: Nanos::ZERO,
            buf: [0; MAX_TRANSFER],
            len: 0,
            pos: 0,
        }
    }

    /// The server's node.
    #[must_use]
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// Whether a transfer is running.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.phase != Phase::Idle
    }

    /// When the answer is due, while a transfer runs.
    #[must_use]
    pub fn deadline(&self) -> Option<Nanos> {
        self.busy().then_some(self.deadline)
    }

    fn error(&self, kind: SdoErrorKind, write: bool) -> SdoError {
        SdoError {
            node: self.node,
            addr: self.addr,
            write,
            kind,
        }
    }

    fn writing(&self) -> bool {
        matches!(self.phase, Phase::DownloadInitiate | Phase::DownloadSegment(_))
    }

    /// Starts writing `data` to `addr` at `now`: expedited up to 4 bytes, segmented above.
    ///
    /// # Errors
    /// [`SdoErrorKind::Busy`] if a transfer is running or `data` is longer than [`MAX_TRANSFER`].
    pub fn download(&mut self, now: Nanos, addr: Addr, data: &[u8]) -> Result<CanFrame, SdoError> {
        let Some(dst) = self
            .buf
            .get_mut(..data.len())
            .filter(|_| self.phase == Phase::Idle)
        else {
            return Err(SdoError {
                node: self.node,
                addr,
                write: true,
                kind: SdoErrorKind::Busy,
            });
        };
        dst.copy_from_slice(data);
        self.addr = addr;
        self.len = data.len();
        self.pos = 0;
        self.deadline = now + self.timeout;
        self.phase = Phase::DownloadInitiate;
        let request = if (1..=4).contains(&data.len()) {
            self.pos = data.len();
            SdoRequest::DownloadExpedited(addr, Chunk::from_slice(data))
        } else {
            // len <= MAX_TRANSFER: lossless.
            #[allow(clippy::cast_possible_truncation)]
            SdoRequest::DownloadInitiate(addr, Some(data.len() as u32))
        };
        Ok(request.encode(self.node))
    }

    /// Starts reading `addr` at `now`.
    ///
    /// # Errors
    /// [`SdoErrorKind::Busy`] if a transfer is running.
    pub fn upload(&mut self, now: Nanos, addr: Addr) -> Result<CanFrame, SdoError> {
        if self.busy() {
            return Err(SdoError {
                node: self.node,
                addr,
                write: false,
                kind: SdoErrorKind::Busy,
            });
        }
        self.addr = addr;
        self.len = 0;
        self.deadline = now + self.timeout;
        self.phase = Phase::UploadInitiate;
        Ok(SdoRequest::UploadInitiate(addr).encode(self.node))
    }

    /// The bytes of the last completed upload.
    #[must_use]
    pub fn uploaded(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    /// A missing answer at `now`: the error and the abort frame to send (the transfer ends).
    pub fn check_timeout(&mut self, now: Nanos) -> Option<(SdoError, CanFrame)> {
        if !self.busy() || now < self.deadline {
            return None;
        }
        Some(self.fail(SdoErrorKind::Timeout, AbortCode::TIMEOUT))
    }

    fn fail(&mut self, kind: SdoErrorKind, code: AbortCode) -> (SdoError, CanFrame) {
        let error = self.error(kind, self.writing());
        self.phase = Phase::Idle;
        (error, SdoRequest::Abort(self.addr, code).encode(self.node))
    }

    fn protocol_error(&mut self, code: AbortCode) -> SdoProgress {
        let (e, f) = self.fail(SdoErrorKind::Protocol(code), code);
        SdoProgress::Failed(e, Some(f))
    }

    fn next_segment(&mut self, toggle: bool) -> SdoProgress {
        let rest = self.buf.get(self.pos..self.len).unwrap_or(&[]);
        let data = Chunk::from_slice(rest);
        self.pos += usize::from(data.len);
        let last = self.pos >= self.len;
        self.phase = Phase::DownloadSegment(toggle);
        SdoProgress::Send(SdoRequest::DownloadSegment { toggle, data, last }.encode(self.node))
    }

    /// Feeds a frame received at `now`.
    pub fn handle_frame(&mut self, now: Nanos, frame: &CanFrame) -> SdoProgress {
        let Some((node, response)) = SdoResponse::decode(frame) else {
            return SdoProgress::Ignored;
        };
        if node != self.node || !self.busy() {
            return SdoProgress::Ignored;
        }
        self.deadline = now + self.timeout;
        match (self.phase, response) {
            (_, SdoResponse::Abort(addr, code)) => {
                let error = SdoError {
                    node: self.node,
                    addr,
                    write: self.writing(),
                    kind: SdoErrorKind::Aborted(code),
                };
                self.phase = Phase::Idle;
                SdoProgress::Failed(error, None)
            }
            (Phase::DownloadInitiate, SdoResponse::DownloadAck(addr)) if addr == self.addr => {
                if self.pos >= self.len {
                    self.phase = Phase::Idle;
                    SdoProgress::Downloaded
                } else {
                    self.next_segment(false)
                }
            }
            (Phase::DownloadSegment(t), SdoResponse::DownloadSegmentAck { toggle }) => {
                if toggle != t {
                    return self.protocol_error(AbortCode::TOGGLE);
                }
                if self.pos >= self.len {
                    self.phase = Phase::Idle;
                    SdoProgress::Downloaded
                } else {
                    self.next_segment(!t)
                }
            }
            (Phase::UploadInitiate, SdoResponse::UploadExpedited(addr, chunk)) if addr == self.addr => {
                for (d, s) in self.buf.iter_mut().zip(chunk.data()) {
                    *d = *s;
                }
                self.len = chunk.data().len();
                self.phase = Phase::Idle;
                SdoProgress::Uploaded
            }
            (Phase::UploadInitiate, SdoResponse::UploadInitiate(addr, size)) if addr == self.addr => {
                if size.is_some_and(|s| s as usize > MAX_TRANSFER) {
                    return self.protocol_error(AbortCode::OUT_OF_MEMORY);
                }
                self.phase = Phase::UploadSegment(false);
                SdoProgress::Send(SdoRequest::UploadSegment { toggle: false }.encode(self.node))
            }
            (Phase::UploadSegment(t), SdoResponse::UploadSegment { toggle, data, last }) => {
                if toggle != t {
                    return self.protocol_error(AbortCode::TOGGLE);
                }
                let Some(dst) = self.buf.get_mut(self.len..self.len + data.data().len()) else {
                    return self.protocol_error(AbortCode::OUT_OF_MEMORY);
                };
                dst.copy_from_slice(data.data());
                self.len += data.data().len();
                if last {
                    self.phase = Phase::Idle;
                    SdoProgress::Uploaded
                } else {
                    self.phase = Phase::UploadSegment(!t);
                    SdoProgress::Send(SdoRequest::UploadSegment { toggle: !t }.encode(self.node))
                }
            }
            _ => self.protocol_error(AbortCode::BAD_COMMAND),
        }
    }
}
