//! The CAN frame as the rest of rtd sees it: classic CAN 2.0A, 11-bit standard identifier, 0..=8 data bytes.
//!
//! Extended (29-bit) ids, remote frames and CAN FD are deliberately not represented: the joint boards do
//! not use them, and a transport that receives one reports it as foreign traffic instead of passing it on.
//! The type is `Copy` and fixed-size (no allocation), so it can sit in rings and arrays on the RT path.

use core::fmt;

/// The largest 11-bit identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;
/// The largest classic CAN payload, in bytes.
pub const MAX_DATA_LEN: usize = 8;

/// Why a [`CanFrame`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// The identifier does not fit 11 bits (it is larger than [`MAX_STANDARD_ID`]).
    #[error("CAN id {0:#x} does not fit 11 bits (max 0x7ff)")]
    IdOutOfRange(u16),
    /// More than [`MAX_DATA_LEN`] data bytes were given.
    #[error("CAN payload of {0} bytes exceeds the classic CAN maximum of 8")]
    TooLong(usize),
}

/// A classic CAN data frame with an 11-bit identifier.
///
/// Invariants (upheld by every constructor): `id <= 0x7FF`, `len <= 8`, and the bytes past `len` are zero,
/// so derived equality compares exactly the frame on the wire.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; MAX_DATA_LEN],
}

impl CanFrame {
    /// A frame with identifier `id` (11 bits) and payload `data` (0..=8 bytes).
    ///
    /// # Errors
    /// [`FrameError::IdOutOfRange`] if `id > 0x7FF`, [`FrameError::TooLong`] if `data.len() > 8`.
    pub fn new(id: u16, data: &[u8]) -> Result<CanFrame, FrameError> {
        if id > MAX_STANDARD_ID {
            return Err(FrameError::IdOutOfRange(id));
        }
        let mut buf = [0u8; MAX_DATA_LEN];
        let dst = buf.get_mut(..data.len()).ok_or(FrameError::TooLong(data.len()))?;
        dst.copy_from_slice(data);
        // data.len() <= 8 here, so the cast is lossless.
        #[allow(clippy::cast_possible_truncation)]
        let len = data.len() as u8;
        Ok(CanFrame { id, len, data: buf })
    }

    /// A frame from an id and a full 8-byte buffer of which the first `len` bytes are used
    /// (the rest is zeroed). The form the codecs use: no slice bounds to check.
    ///
    /// # Errors
    /// As [`CanFrame::new`].
    pub fn from_array(id: u16, data: [u8; MAX_DATA_LEN], len: usize) -> Result<CanFrame, FrameError> {
        let used = data.get(..len).ok_or(FrameError::TooLong(len))?;
        CanFrame::new(id, used)
    }

    /// Internal constructor for the codecs: `id` is masked to 11 bits and `len` clamped to 8, so it cannot
    /// fail; callers pass protocol constants that are in range anyway.
    pub(crate) fn from_parts(id: u16, data: [u8; MAX_DATA_LEN], len: usize) -> CanFrame {
        let len = len.min(MAX_DATA_LEN);
        let mut buf = [0u8; MAX_DATA_LEN];
        for (dst, src) in buf.iter_mut().zip(data).take(len) {
            *dst = src;
        }
        // len <= 8, lossless.
        #[allow(clippy::cast_possible_truncation)]
        let len_u8 = len as u8;
        CanFrame {
            id: id & MAX_STANDARD_ID,
            len: len_u8,
            data: buf,
        }
    }

    /// The 11-bit identifier (0..=0x7FF).
    #[must_use]
    pub const fn id(&self) -> u16 {
        self.id
    }

    /// The data length code: number of data bytes, 0..=8.
    #[must_use]
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the frame carries no data bytes.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The `len()` data bytes.
    #[must_use]
    pub fn data(&self) -> &[u8] {
        // len <= 8 by construction; the fallback never triggers but avoids a panic path.
        self.data.get(..self.len()).unwrap_or(&[])
    }

    /// All 8 bytes of the buffer; bytes past `len()` are zero.
    #[must_use]
    pub const fn raw_data(&self) -> &[u8; MAX_DATA_LEN] {
        &self.data
    }
}

impl fmt::Debug for CanFrame {
    /// candump style: `CanFrame(181#0102030405060708)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CanFrame({self})")
    }
}

impl fmt::Display for CanFrame {
    /// candump / cansend style: `181#0102030405060708`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:03X}#", self.id)?;
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_checks_id_and_length() {
        assert_eq!(CanFrame::new(0x800, &[]), Err(FrameError::IdOutOfRange(0x800)));
        assert_eq!(CanFrame::new(0x7FF, &[0; 9]), Err(FrameError::TooLong(9)));
        let f = CanFrame::new(0x7FF, &[1, 2, 3]).unwrap();
        assert_eq!((f.id(), f.len(), f.data()), (0x7FF, 3, &[1u8, 2, 3][..]));
        assert_eq!(f.raw_data(), &[1, 2, 3, 0, 0, 0, 0, 0]);
        assert!(CanFrame::new(0, &[]).unwrap().is_empty());
    }

    #[test]
    fn from_array_zeroes_unused_bytes() {
        let f = CanFrame::from_array(0x80, [9; 8], 2).unwrap();
        assert_eq!(f, CanFrame::new(0x80, &[9, 9]).unwrap());
        assert_eq!(CanFrame::from_array(0x80, [0; 8], 9), Err(FrameError::TooLong(9)));
    }

    #[test]
    fn display_is_candump_style() {
        let f = CanFrame::new(0x181, &[0x01, 0xAB]).unwrap();
        assert_eq!(f.to_string(), "181#01AB");
        assert_eq!(format!("{f:?}"), "CanFrame(181#01AB)");
    }
}
