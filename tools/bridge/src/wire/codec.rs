//! The byte-level rules of the tether encoding: the 4-byte header and little-endian primitives, written and
//! read with bounds checks. Every message module ([`super::state`], [`super::info`], …) is built from these
//! calls and nothing else, so the rules live here once.
//!
//! Header: `b'r' b'z' <WIRE_VERSION> <Kind>`. Then the message's fields in the order its module writes them,
//! each a fixed-width little-endian integer or IEEE-754 `f64`, with no alignment padding; a list is a `u16`
//! count and its elements; a string is a `u8` byte count and UTF-8 bytes. A message must be read to its last
//! byte: trailing bytes are an error (a sender of another layout is refused, not half-read).
//!
//! What it does not do: know any message (that is the message modules).

use super::{Kind, WIRE_VERSION, WireError};

/// The first two bytes of every message.
pub const MAGIC: [u8; 2] = *b"rz";
/// Header length: magic, version, kind.
pub const HEADER_LEN: usize = 4;

/// Appends one message to a buffer (which it clears first: a reused buffer stops allocating once grown).
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    /// Clear `buf` and write the header of a `kind` message.
    pub fn new(buf: &'a mut Vec<u8>, kind: Kind) -> Self {
        buf.clear();
        buf.extend_from_slice(&MAGIC);
        buf.push(WIRE_VERSION);
        buf.push(kind as u8);
        Self { buf }
    }
    /// A `u8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// A `u16`.
    pub fn u16(&mut self, v: u16) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `u32`.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An `f64`.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Raw bytes of a fixed length the reader knows.
    pub fn bytes(&mut self, v: &[u8]) {
        self.buf.extend_from_slice(v);
    }
    /// A list's length (callers keep lists within `u16`: every list is bounded by `MAX_JOINTS` or smaller).
    pub fn len(&mut self, n: usize) {
        self.u16(u16::try_from(n).unwrap_or(u16::MAX));
    }
    /// A short string (longer ones are cut at 255 bytes on a character boundary).
    pub fn str(&mut self, s: &str) {
        let mut end = s.len().min(255);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        self.u8(u8::try_from(end).unwrap_or(u8::MAX));
        self.buf
            .extend_from_slice(s.as_bytes().get(..end).unwrap_or_default());
    }
}

/// Reads one message; every call checks the remaining length.
#[derive(Debug)]
pub struct Reader<'a> {
    data: &'a [u8],
    at: usize,
    kind: Kind,
}

impl<'a> Reader<'a> {
    /// Check the header of a message that must be a `kind`.
    ///
    /// # Errors
    /// [`WireError::Truncated`], [`WireError::Magic`], [`WireError::Version`], [`WireError::Kind`].
    pub fn new(data: &'a [u8], kind: Kind) -> Result<Self, WireError> {
        let header = data
            .get(..HEADER_LEN)
            .ok_or(WireError::Truncated { kind, at: 0 })?;
        if header[..2] != MAGIC {
            return Err(WireError::Magic);
        }
        if header[2] != WIRE_VERSION {
            return Err(WireError::Version { got: header[2] });
        }
        if header[3] != kind as u8 {
            return Err(WireError::Kind {
                expected: kind,
                got: header[3],
            });
        }
        Ok(Self {
            data,
            at: HEADER_LEN,
            kind,
        })
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], WireError> {
        let end = self.at + N;
        let bytes = self
            .data
            .get(self.at..end)
            .and_then(|s| <[u8; N]>::try_from(s).ok())
            .ok_or(WireError::Truncated {
                kind: self.kind,
                at: self.at,
            })?;
        self.at = end;
        Ok(bytes)
    }

    /// A `u8`.
    pub fn u8(&mut self) -> Result<u8, WireError> {
        Ok(self.take::<1>()?[0])
    }
    /// A `u16`.
    pub fn u16(&mut self) -> Result<u16, WireError> {
        Ok(u16::from_le_bytes(self.take()?))
    }
    /// A `u32`.
    pub fn u32(&mut self) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.take()?))
    }
    /// A `u64`.
    pub fn u64(&mut self) -> Result<u64, WireError> {
        Ok(u64::from_le_bytes(self.take()?))
    }
    /// An `f64`.
    pub fn f64(&mut self) -> Result<f64, WireError> {
        Ok(f64::from_le_bytes(self.take()?))
    }
    /// `N` raw bytes.
    pub fn bytes<const N: usize>(&mut self) -> Result<[u8; N], WireError> {
        self.take()
    }
    /// A list's length, refused above `max`.
    pub fn len(&mut self, max: usize, field: &'static str) -> Result<usize, WireError> {
        let n = usize::from(self.u16()?);
        if n > max {
            return Err(WireError::Value {
                field,
                value: n as u64,
            });
        }
        Ok(n)
    }
    /// A short string.
    pub fn str(&mut self, field: &'static str) -> Result<&'a str, WireError> {
        let n = usize::from(self.u8()?);
        let bytes = self.data.get(self.at..self.at + n).ok_or(WireError::Truncated {
            kind: self.kind,
            at: self.at,
        })?;
        self.at += n;
        core::str::from_utf8(bytes).map_err(|_| WireError::Value {
            field,
            value: n as u64,
        })
    }
    /// The end of the message: nothing may follow.
    ///
    /// # Errors
    /// [`WireError::Trailing`].
    pub fn finish(self) -> Result<(), WireError> {
        if self.at == self.data.len() {
            Ok(())
        } else {
            Err(WireError::Trailing {
                kind: self.kind,
                extra: self.data.len() - self.at,
            })
        }
    }
}

/// The kind byte of a message, if it has a valid header (to route or count a message before decoding it).
pub fn peek_kind(data: &[u8]) -> Option<u8> {
    (data.len() >= HEADER_LEN && data[..2] == MAGIC && data[2] == WIRE_VERSION).then(|| data[3])
}
