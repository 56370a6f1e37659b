//! PDOs: the mapping entries (`index << 16 | sub << 8 | bits`), the communication parameters (COB-ID
//! with its "not valid" bit 31, transmission type), and packing mapped values into a frame.
//!
//! What it does not do: dynamic PDO lengths beyond 8 bytes, bit-granular mappings (rtd maps whole
//! bytes), or event timers and inhibit times (rtd's PDOs are synchronous).

use crate::od::Addr;
use crate::od::{DataType, Variable};

/// COB-ID bit 31: the PDO does not exist / is not valid (disabled).
pub const COB_ID_INVALID: u32 = 1 << 31;
/// COB-ID bit 30: no RTR allowed on this PDO.
pub const COB_ID_NO_RTR: u32 = 1 << 30;
/// Transmission type 1: synchronous, every SYNC (1..=240: every n-th SYNC).
pub const TRANSMISSION_SYNC_EVERY: u8 = 1;
/// The largest synchronous (cyclic) transmission type.
pub const TRANSMISSION_SYNC_MAX: u8 = 240;
/// Transmission type 254: event-driven, manufacturer-specific.
pub const TRANSMISSION_EVENT_MANUFACTURER: u8 = 254;
/// Transmission type 255: event-driven, device-profile-specific.
pub const TRANSMISSION_EVENT_PROFILE: u8 = 255;
/// Most entries a mapping parameter holds.
pub const MAX_ENTRIES: usize = 8;

/// One mapping entry: which object fills the next `bits` of the PDO.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MapEntry {
    /// The mapped object.
    pub addr: Addr,
    /// Its length in the PDO, bits.
    pub bits: u8,
}

impl MapEntry {
    /// The entry of a variable (its data type's width; strings have none and give 0).
    #[must_use]
    pub const fn of(v: &Variable) -> MapEntry {
        let bits = match v.data_type.bits() {
            Some(b) => b,
            None => 0,
        };
        MapEntry { addr: v.addr, bits }
    }

    /// The u32 written to a mapping parameter's sub-index.
    #[must_use]
    pub const fn raw(self) -> u32 {
        ((self.addr.index as u32) << 16) | ((self.addr.sub as u32) << 8) | self.bits as u32
    }

    /// The entry of a mapping parameter's u32.
    #[must_use]
    pub const fn from_raw(raw: u32) -> MapEntry {
        MapEntry {
            addr: Addr::new((raw >> 16) as u16, (raw >> 8) as u8),
            bits: raw as u8,
        }
    }
}

/// A PDO's mapping: up to [`MAX_ENTRIES`] entries of whole bytes, at most 64 bits in all.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PdoMap {
    entries: [MapEntry; MAX_ENTRIES],
    count: u8,
}

/// Why a mapping is not one rtd packs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MapError {
    /// More than [`MAX_ENTRIES`] entries.
    #[error("a PDO maps at most 8 objects")]
    TooManyEntries,
    /// An entry's length is not a whole number of bytes of 8..=64 bits.
    #[error("mapping entry {0}: its length is not 8, 16, 32 or 64 bits")]
    BadLength(Addr),
    /// The entries add up to more than 64 bits.
    #[error("the mapped objects add up to more than 64 bits")]
    TooLong,
}

impl PdoMap {
    /// An empty mapping.
    #[must_use]
    pub const fn empty() -> PdoMap {
        PdoMap {
            entries: [MapEntry {
                addr: Addr::new(0, 0),
                bits: 0,
            }; MAX_ENTRIES],
            count: 0,
        }
    }

    /// A mapping of these entries.
    ///
    /// # Errors
    /// [`MapError`] when they do not fit one classic CAN frame in whole bytes.
    pub fn new(entries: &[MapEntry]) -> Result<PdoMap, MapError> {
        let mut map = PdoMap::empty();
        let mut total = 0u32;
        for (slot, e) in map.entries.iter_mut().zip(entries) {
            if !matches!(e.bits, 8 | 16 | 32 | 64) {
                return Err(MapError::BadLength(e.addr));
            }
            total += u32::from(e.bits);
            *slot = *e;
            map.count += 1;
        }
        if entries.len() > MAX_ENTRIES {
            return Err(MapError::TooManyEntries);
        }
        if total > 64 {
            return Err(MapError::TooLong);
        }
        Ok(map)
    }

    /// The entries.
    #[must_use]
    pub fn entries(&self) -> &[MapEntry] {
        self.entries.get(..usize::from(self.count)).unwrap_or(&[])
    }

    /// The PDO's length, bytes.
    #[must_use]
    pub fn len_bytes(&self) -> usize {
        self.entries().iter().map(|e| usize::from(e.bits / 8)).sum()
    }

    /// Byte offset of the entry for `addr` in the PDO, with its length in bytes.
    #[must_use]
    pub fn slot(&self, addr: Addr) -> Option<(usize, usize)> {
        let mut offset = 0;
        for e in self.entries() {
            let len = usize::from(e.bits / 8);
            if e.addr == addr {
                return Some((offset, len));
            }
            offset += len;
        }
        None
    }
}

/// Reads the little-endian value of `len` bytes at `offset` of `data`, sign-extended if `signed`.
#[must_use]
pub fn read_le(data: &[u8], offset: usize, len: usize, signed: bool) -> Option<i64> {
    let bytes = data.get(offset..offset.checked_add(len)?)?;
    if len == 0 || len > 8 {
        return None;
    }
    let mut raw = [0u8; 8];
    for (d, s) in raw.iter_mut().zip(bytes) {
        *d = *s;
    }
    let value = u64::from_le_bytes(raw);
    let shift = 64 - 8 * len as u32;
    // Reinterpreting the bits: the shift pair sign-extends from the value's top bit.
    #[allow(clippy::cast_possible_wrap)]
    Some(if signed {
        ((value << shift) as i64) >> shift
    } else {
        value as i64
    })
}

/// Writes the low `len` bytes of `value` little-endian at `offset` of `data`; false if out of range.
pub fn write_le(data: &mut [u8], offset: usize, len: usize, value: i64) -> bool {
    let Some(end) = offset.checked_add(len) else {
        return false;
    };
    let Some(dst) = data.get_mut(offset..end) else {
        return false;
    };
    for (d, s) in dst.iter_mut().zip(value.to_le_bytes()) {
        *d = s;
    }
    true
}

/// Whether `data_type` is a signed integer.
#[must_use]
pub const fn is_signed(data_type: DataType) -> bool {
    matches!(
        data_type,
        DataType::Integer8 | DataType::Integer16 | DataType::Integer32 | DataType::Integer64
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::od;

    #[test]
    fn entries_and_maps() {
        let e = MapEntry::of(&od::STATUSWORD);
        assert_eq!(e.raw(), 0x6041_0010);
        assert_eq!(
            MapEntry::from_raw(0x6064_0020),
            MapEntry::of(&od::POSITION_ACTUAL)
        );
        let map = PdoMap::new(&[
            e,
            MapEntry::of(&od::POSITION_ACTUAL),
            MapEntry::of(&od::TORQUE_ACTUAL),
        ])
        .unwrap();
        assert_eq!(map.len_bytes(), 8);
        assert_eq!(map.slot(od::TORQUE_ACTUAL.addr), Some((6, 2)));
        let long = [MapEntry::of(&od::POSITION_ACTUAL); 3];
        assert_eq!(PdoMap::new(&long), Err(MapError::TooLong));
        let odd = MapEntry {
            addr: Addr::new(0x2000, 1),
            bits: 12,
        };
        assert_eq!(PdoMap::new(&[odd]), Err(MapError::BadLength(odd.addr)));
        assert_eq!(
            PdoMap::new(&[MapEntry::of(&od::MODES_DISPLAY); 9]),
            Err(MapError::TooManyEntries)
        );
    }

    #[test]
    fn values_pack_little_endian_and_sign_extend() {
        let mut d = [0u8; 8];
        assert!(write_le(&mut d, 2, 2, -2));
        assert_eq!(d, [0, 0, 0xFE, 0xFF, 0, 0, 0, 0]);
        assert_eq!(read_le(&d, 2, 2, true), Some(-2));
        assert_eq!(read_le(&d, 2, 2, false), Some(0xFFFE));
        assert_eq!(read_le(&d, 7, 2, false), None);
        assert!(!write_le(&mut d, 7, 2, 0));
        assert!(!write_le(&mut d, usize::MAX, 2, 0));
        assert_eq!(read_le(&d, usize::MAX, 2, false), None);
    }
}
