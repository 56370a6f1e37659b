//! CDR as ROS 2 sends it over rmw_zenoh and DDS: XCDR1 ("plain" CDR), little endian, behind the 4-byte
//! encapsulation header `00 01 00 00` (CDR_LE, options 0).
//!
//! Primitives are aligned to their own size (at most 8), counted from the end of the header; a string is a
//! `u32` length that counts its terminating NUL, the UTF-8 bytes, then the NUL; a sequence is a `u32` element
//! count, then the elements. [`CdrWriter`] writes, [`CdrReader`] reads and refuses what does not fit (a count
//! past the end of the buffer, a string without its NUL or not UTF-8, another encapsulation).
//!
//! Not here: big-endian or XCDR2 payloads (ROS 2 publishers send CDR_LE), bounded types, the messages
//! themselves (`crate::msg`).

/// The encapsulation header of a little-endian XCDR1 payload.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a payload could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Fewer bytes than the next field needs.
    #[error("payload ends at byte {len}: {field} needs {need} more")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Bytes it needs past the end.
        need: usize,
        /// The payload's length.
        len: usize,
    },
    /// Not the CDR_LE encapsulation.
    #[error("encapsulation {0:02x?} is not little-endian XCDR1 (00 01 00 00)")]
    Encapsulation([u8; 4]),
    /// A string without its terminating NUL, or not UTF-8.
    #[error("{field}: string is not NUL-terminated UTF-8")]
    BadString {
        /// The field being read.
        field: &'static str,
    },
    /// A sequence's count is larger than the bytes left could hold.
    #[error("{field}: {count} elements cannot fit in the {left} bytes left")]
    Count {
        /// The field being read.
        field: &'static str,
        /// The count read.
        count: u32,
        /// Bytes left in the payload.
        left: usize,
    },
}

/// Writes one CDR_LE payload (header included).
#[derive(Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    /// A payload with its encapsulation header, room for `capacity` bytes of body.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut buf = Vec::with_capacity(capacity + 4);
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        let body = self.buf.len() - 4;
        let pad = (n - body % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// One byte (`uint8`, `byte`, `char`, `bool`).
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// `uint32` (also a sequence's count).
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A sequence's count. Sequences longer than `u32::MAX` cannot be written; ROS messages never are.
    pub fn count(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    /// `string`: length with the NUL, the bytes, the NUL.
    pub fn string(&mut self, s: &str) {
        self.count(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// `float64[]`.
    pub fn f64_seq(&mut self, values: &[f64]) {
        self.count(values.len());
        for &v in values {
            self.f64(v);
        }
    }

    /// `string[]`.
    pub fn string_seq<S: AsRef<str>>(&mut self, values: &[S]) {
        self.count(values.len());
        for v in values {
            self.string(v.as_ref());
        }
    }

    /// The payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one CDR_LE payload.
#[derive(Debug)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and starts after it.
    ///
    /// # Errors
    /// [`CdrError::Truncated`] under 4 bytes, [`CdrError::Encapsulation`] for another encapsulation.
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        let header: [u8; 4] = buf
            .get(..4)
            .and_then(|h| h.try_into().ok())
            .ok_or(CdrError::Truncated {
                field: "encapsulation",
                need: 4 - buf.len().min(4),
                len: buf.len(),
            })?;
        // Byte 1 is the representation (0x01 = CDR_LE); bytes 2-3 are options (padding at the end), ignored.
        if header[0] != 0 || header[1] != 1 {
            return Err(CdrError::Encapsulation(header));
        }
        Ok(Self { buf, pos: 4 })
    }

    fn take(&mut self, field: &'static str, align: usize, n: usize) -> Result<&'a [u8], CdrError> {
        let body = self.pos - 4;
        let start = self.pos + (align - body % align) % align;
        let end = start
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or(CdrError::Truncated {
                field,
                need: start.saturating_add(n).saturating_sub(self.buf.len()),
                len: self.buf.len(),
            })?;
        self.pos = end;
        Ok(self.buf.get(start..end).unwrap_or(&[]))
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let bytes = self.take(field, N, N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    /// One byte.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.array::<1>(field)?[0])
    }

    /// `int32`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        Ok(i32::from_le_bytes(self.array(field)?))
    }

    /// `uint32`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    /// `float64`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`].
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        Ok(f64::from_le_bytes(self.array(field)?))
    }

    /// A sequence's count, refused when even `min_size`-byte elements could not fit in what is left.
    ///
    /// # Errors
    /// [`CdrError::Truncated`], [`CdrError::Count`].
    pub fn count(&mut self, field: &'static str, min_size: usize) -> Result<usize, CdrError> {
        let count = self.u32(field)?;
        let left = self.buf.len() - self.pos;
        let n = usize::try_from(count).unwrap_or(usize::MAX);
        if n.saturating_mul(min_size.max(1)) > left {
            return Err(CdrError::Count { field, count, left });
        }
        Ok(n)
    }

    /// `string`.
    ///
    /// # Errors
    /// [`CdrError::Truncated`], [`CdrError::Count`], [`CdrError::BadString`].
    pub fn string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let n = self.count(field, 1)?;
        let bytes = self.take(field, 1, n)?;
        match bytes.split_last() {
            Some((0, text)) => std::str::from_utf8(text)
                .map(str::to_owned)
                .map_err(|_| CdrError::BadString { field }),
            _ => Err(CdrError::BadString { field }),
        }
    }

    /// `float64[]`.
    ///
    /// # Errors
    /// As [`CdrReader::count`] and [`CdrReader::f64`].
    pub fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.count(field, 8)?;
        (0..n).map(|_| self.f64(field)).collect()
    }

    /// `string[]`.
    ///
    /// # Errors
    /// As [`CdrReader::string`].
    pub fn string_seq(&mut self, field: &'static str) -> Result<Vec<String>, CdrError> {
        let n = self.count(field, 5)?;
        (0..n).map(|_| self.string(field)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_the_end_of_the_header() {
        let mut w = CdrWriter::with_capacity(32);
        w.u8(7);
        w.f64(1.0);
        w.string("ab");
        w.u32(9);
        let buf = w.finish();
        // header, u8, 7 pad, f64 at body offset 8, string len 3 at 16, "ab\0" at 20, 1 pad, u32 at 24.
        assert_eq!(&buf[..5], &[0, 1, 0, 0, 7]);
        assert_eq!(&buf[12..20], &1.0f64.to_le_bytes());
        assert_eq!(&buf[20..27], &[3, 0, 0, 0, b'a', b'b', 0]);
        assert_eq!(&buf[28..32], &9u32.to_le_bytes());
        let mut r = CdrReader::new(&buf).unwrap();
        assert_eq!(r.u8("a"), Ok(7));
        assert_eq!(r.f64("b"), Ok(1.0));
        assert_eq!(r.string("c").as_deref(), Ok("ab"));
        assert_eq!(r.u32("d"), Ok(9));
    }

    #[test]
    fn bad_payloads_are_refused_not_misread() {
        assert!(matches!(CdrReader::new(&[0, 1]), Err(CdrError::Truncated { .. })));
        assert_eq!(
            CdrReader::new(&[0, 0, 0, 0]).err(),
            Some(CdrError::Encapsulation([0, 0, 0, 0]))
        );
        // A count of 2^31 floats in a 12-byte payload.
        let buf = [0, 1, 0, 0, 0, 0, 0, 0x80, 0, 0, 0, 0];
        assert!(matches!(
            CdrReader::new(&buf).unwrap().f64_seq("position"),
            Err(CdrError::Count {
                field: "position",
                ..
            })
        ));
        // A string whose last byte is not NUL.
        let buf = [0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b'];
        assert_eq!(
            CdrReader::new(&buf).unwrap().string("name"),
            Err(CdrError::BadString { field: "name" })
        );
    }
}
