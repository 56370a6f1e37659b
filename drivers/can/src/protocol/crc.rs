//! CRC-8 of every protocol frame: SAE J1850 (the AUTOSAR `Crc_CalculateCRC8`).
//!
//! Parameters (Rocksoft model): width 8, polynomial 0x1D (x^8 + x^4 + x^3 + x^2 + 1), init 0xFF,
//! no input/output reflection, final XOR 0xFF; check value over ASCII `"123456789"` is 0x4B.
//!
//! The CRC covers the 11-bit identifier as two little-endian bytes (`id & 0xFF`, `id >> 8`) followed by
//! every data byte except the last, and is stored in the last data byte. Covering the id (the AUTOSAR E2E
//! "data id" idea) catches a frame that is intact but was sent under the wrong COB-ID, e.g. a board
//! configured with another joint's node id. The bus' own CRC-15 protects the wire; this one protects
//! the path from the producer's memory to the consumer's (gateways, drivers, firmware buffers).

/// Generator polynomial (normal form, x^8 implicit).
pub const POLY: u8 = 0x1D;
/// Initial register value.
pub const INIT: u8 = 0xFF;
/// Final XOR value.
pub const XOR_OUT: u8 = 0xFF;

const TABLE: [u8; 256] = build_table();

const fn build_table() -> [u8; 256] {
    let mut table = [0u8; 256];
    let mut i = 0usize;
    while i < 256 {
        // i < 256, lossless.
        #[allow(clippy::cast_possible_truncation)]
        let mut c = i as u8;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 0x80 != 0 { (c << 1) ^ POLY } else { c << 1 };
            bit += 1;
        }
        #[allow(clippy::indexing_slicing)] // const fn: i < 256 = table.len()
        {
            table[i] = c;
        }
        i += 1;
    }
    table
}

/// Feed `bytes` into a running CRC register `crc` (start with [`INIT`], finish with `^ XOR_OUT`).
#[must_use]
#[inline]
pub fn update(mut crc: u8, bytes: &[u8]) -> u8 {
    for &b in bytes {
        // A u8 index into a 256-entry table is always in bounds.
        #[allow(clippy::indexing_slicing)]
        {
            crc = TABLE[usize::from(crc ^ b)];
        }
    }
    crc
}

/// CRC-8/SAE-J1850 of `bytes`.
#[must_use]
pub fn crc8(bytes: &[u8]) -> u8 {
    update(INIT, bytes) ^ XOR_OUT
}

/// The protocol CRC of a frame with identifier `id` whose payload, without the CRC byte, is `body`.
#[must_use]
#[inline]
pub fn frame_crc(id: u16, body: &[u8]) -> u8 {
    let [lo, hi] = id.to_le_bytes();
    update(update(INIT, &[lo, hi]), body) ^ XOR_OUT
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_matches_sae_j1850() {
        assert_eq!(crc8(b"123456789"), 0x4B);
    }

    #[test]
    fn autosar_reference_vectors() {
        // AUTOSAR SWS CRC Library, CRC8 (SAE J1850) examples.
        assert_eq!(crc8(&[0x00, 0x00, 0x00, 0x00]), 0x59);
        assert_eq!(crc8(&[0xF2, 0x01, 0x83]), 0x37);
        assert_eq!(crc8(&[0x0F, 0xAA, 0x00, 0x55]), 0x79);
        assert_eq!(crc8(&[0x00, 0xFF, 0x55, 0x11]), 0xB8);
        assert_eq!(
            crc8(&[0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF]),
            0xCB
        );
        assert_eq!(crc8(&[0x92, 0x6B, 0x55]), 0x8C);
        assert_eq!(crc8(&[0xFF, 0xFF, 0xFF, 0xFF]), 0x74);
    }

    #[test]
    fn frame_crc_covers_the_id() {
        let body = [1, 2, 3];
        assert_eq!(frame_crc(0x181, &body), crc8(&[0x81, 0x01, 1, 2, 3]));
        assert_ne!(frame_crc(0x181, &body), frame_crc(0x182, &body));
    }
}
