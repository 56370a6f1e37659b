//! A cursor over the fuzzer's bytes: fixed-width reads that yield zeros once the input runs out, so every
//! input, however short, is a complete test case (libFuzzer shrinks towards short inputs).

/// Reads little-endian values from the front of a byte slice.
#[derive(Debug)]
pub struct Input<'a> {
    rest: &'a [u8],
}

impl<'a> Input<'a> {
    /// A cursor at the start of `data`.
    #[must_use]
    pub fn new(data: &'a [u8]) -> Self {
        Self { rest: data }
    }

    /// Whether every byte was read.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }

    /// The next `N` bytes, zero-padded past the end.
    pub fn bytes<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        let n = N.min(self.rest.len());
        out[..n].copy_from_slice(&self.rest[..n]);
        self.rest = &self.rest[n..];
        out
    }

    /// One byte (0 past the end).
    pub fn u8(&mut self) -> u8 {
        self.bytes::<1>()[0]
    }

    /// A little-endian `u16`.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.bytes())
    }

    /// A little-endian `u32`.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes())
    }

    /// A little-endian `u64`.
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.bytes())
    }

    /// A little-endian `f32` from its bits (any value: NaN, infinities, subnormals).
    pub fn f32(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }

    /// A little-endian `f64` from its bits.
    pub fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.bytes())
    }

    /// A value that exercises edges more often than raw bits do: one byte picks an entry of `table`
    /// (scaled by the joint's own limits by the caller if it wants), or, for a byte past the table,
    /// the next eight bytes as raw `f64` bits.
    pub fn pick_f64(&mut self, table: &[f64]) -> f64 {
        let i = usize::from(self.u8());
        match table.get(i % (table.len() + 1)) {
            Some(&v) => v,
            None => self.f64(),
        }
    }

    /// The bytes not read yet.
    #[must_use]
    pub fn rest(&self) -> &'a [u8] {
        self.rest
    }
}
