//! A fixed-capacity UTF-8 string for shared memory (joint and bus names), no allocation.
//!
//! Invariant kept by the setter: the bytes are valid UTF-8 followed by NUL padding. A foreign writer
//! can break it, so the getter validates and returns a `Result`.

use iceoryx2::prelude::ZeroCopySend;

/// Why a name did not fit or could not be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FixedStrError {
    /// The text is longer than the capacity, in bytes.
    TooLong {
        /// Its length in bytes.
        len: usize,
        /// The capacity in bytes.
        capacity: usize,
    },
    /// The text contains a NUL byte (NUL is the padding).
    ContainsNul,
    /// The stored bytes are not UTF-8 (written by a foreign or corrupt writer).
    NotUtf8,
}

impl core::fmt::Display for FixedStrError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooLong { len, capacity } => write!(f, "name is {len} bytes, at most {capacity} fit"),
            Self::ContainsNul => f.write_str("name contains a NUL byte"),
            Self::NotUtf8 => f.write_str("stored name is not UTF-8"),
        }
    }
}

impl core::error::Error for FixedStrError {}

/// Up to `N` bytes of UTF-8, NUL-padded.
#[derive(Clone, Copy, PartialEq, Eq, Hash, ZeroCopySend)]
#[repr(C)]
pub struct FixedStr<const N: usize>([u8; N]);

impl<const N: usize> FixedStr<N> {
    /// The empty string.
    pub const EMPTY: Self = Self([0; N]);

    /// Copy `s` in.
    ///
    /// # Errors
    /// [`FixedStrError::TooLong`] past `N` bytes, [`FixedStrError::ContainsNul`].
    pub fn new(s: &str) -> Result<Self, FixedStrError> {
        let bytes = s.as_bytes();
        if bytes.len() > N {
            return Err(FixedStrError::TooLong {
                len: bytes.len(),
                capacity: N,
            });
        }
        if bytes.contains(&0) {
            return Err(FixedStrError::ContainsNul);
        }
        let mut out = [0u8; N];
        for (dst, src) in out.iter_mut().zip(bytes) {
            *dst = *src;
        }
        Ok(Self(out))
    }

    /// The text up to the first NUL.
    ///
    /// # Errors
    /// [`FixedStrError::NotUtf8`] if a foreign writer stored invalid UTF-8.
    pub fn as_str(&self) -> Result<&str, FixedStrError> {
        let end = self.0.iter().position(|&b| b == 0).unwrap_or(N);
        let bytes = self.0.get(..end).unwrap_or(&[]);
        core::str::from_utf8(bytes).map_err(|_| FixedStrError::NotUtf8)
    }

    /// The raw bytes.
    pub const fn as_bytes(&self) -> &[u8; N] {
        &self.0
    }
}

impl<const N: usize> Default for FixedStr<N> {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl<const N: usize> core::fmt::Debug for FixedStr<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.as_str() {
            Ok(s) => write!(f, "{s:?}"),
            Err(_) => write!(f, "{:?}", &self.0),
        }
    }
}

/// The text, or `<invalid utf-8>`.
impl<const N: usize> core::fmt::Display for FixedStr<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str().unwrap_or("<invalid utf-8>"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_limits() {
        let s = FixedStr::<8>::new("wrist").unwrap();
        assert_eq!(s.as_str(), Ok("wrist"));
        assert_eq!(FixedStr::<8>::new("12345678").unwrap().as_str(), Ok("12345678"));
        assert_eq!(
            FixedStr::<8>::new("123456789"),
            Err(FixedStrError::TooLong { len: 9, capacity: 8 })
        );
        assert_eq!(FixedStr::<8>::new("a\0b"), Err(FixedStrError::ContainsNul));
        assert_eq!(
            FixedStr::<4>([0xff, 0xfe, 0, 0]).as_str(),
            Err(FixedStrError::NotUtf8)
        );
        assert_eq!(FixedStr::<4>::EMPTY.as_str(), Ok(""));
    }
}
