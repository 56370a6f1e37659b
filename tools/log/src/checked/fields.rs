//! Whether every length-prefixed string of an MCAP record fits inside the record, checked before `mcap`
//! parses one of the records the reader interprets (`super::INTERPRETED`; the others are not parsed at
//! all): `mcap`'s parser reserves a string's whole claimed length before it reads a byte of it, so one
//! damaged u32 made a 132-byte file ask for 4 GiB (the `mcap_reader` fuzz target found such inputs).
//!
//! Only the string fields are walked; fixed fields are stepped over by size. What it does not do: parse
//! values, or check what `mcap` checks itself (a schema's data). A record too short for its fixed fields
//! passes: `mcap` reports the truncation without allocating.

use mcap::records::op;

/// One field of a record's layout (MCAP specification, "Records").
#[derive(Clone, Copy, Debug)]
enum Field {
    /// A fixed-size field of this many bytes.
    Fixed(usize),
    /// A u32 byte length, then that many bytes of UTF-8.
    Str,
    /// A u32 byte length, then key and value strings up to that length.
    StrMap,
}

/// The fields of `opcode`'s record up to its last string, for the interpreted records that hold strings;
/// the others have none here.
fn layout(opcode: u8) -> &'static [Field] {
    use Field::{Fixed, Str, StrMap};
    match opcode {
        op::SCHEMA => &[Fixed(2), Str, Str],
        op::CHANNEL => &[Fixed(4), Str, Str, StrMap],
        op::METADATA => &[Str, StrMap],
        _ => &[],
    }
}

/// `false` when a string of the record `body` of `opcode` claims more bytes than the record has left.
pub(super) fn fit(opcode: u8, body: &[u8]) -> bool {
    let mut rest = body;
    for field in layout(opcode) {
        let step = match field {
            Field::Fixed(n) => Step::Over(*n),
            Field::Str => string(rest),
            Field::StrMap => string_map(rest),
        };
        match step {
            Step::Over(n) => match rest.get(n..) {
                Some(after) => rest = after,
                None => return true,
            },
            Step::Short => return true,
            Step::Overlong => return false,
        }
    }
    true
}

/// What one field does to the walk.
enum Step {
    /// It takes this many bytes.
    Over(usize),
    /// The record ends inside its length: `mcap` reports that.
    Short,
    /// A string in it claims more than the record has left.
    Overlong,
}

/// The u32 LE length at the start of `bytes`.
fn length(bytes: &[u8]) -> Option<usize> {
    let len: [u8; 4] = bytes.get(..4)?.try_into().ok()?;
    usize::try_from(u32::from_le_bytes(len)).ok()
}

fn string(bytes: &[u8]) -> Step {
    match length(bytes) {
        Some(n) if n <= bytes.len() - 4 => Step::Over(4 + n),
        Some(_) => Step::Overlong,
        None => Step::Short,
    }
}

/// A map of strings: `mcap` reads a key and its value, both, while fewer than the map's byte length are read,
/// each against the rest of the record (not of the map), so each is checked against that. (Checked per string
/// instead of per pair, a map whose length ends after a key let its value through: a 1 GB value, found by the
/// `mcap_reader` fuzz target after the first fix.)
fn string_map(bytes: &[u8]) -> Step {
    let Some(map_len) = length(bytes) else {
        return Step::Short;
    };
    let mut at = 4;
    while at - 4 < map_len {
        for _key_then_value in 0..2 {
            let Some(tail) = bytes.get(at..) else {
                return Step::Short;
            };
            match string(tail) {
                Step::Over(n) => at += n,
                other => return other,
            }
        }
    }
    Step::Over(at)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string_bytes(claimed: u32, actual: &[u8]) -> Vec<u8> {
        let mut b = claimed.to_le_bytes().to_vec();
        b.extend_from_slice(actual);
        b
    }

    fn metadata(name: &[u8], map: &[u8]) -> Vec<u8> {
        let mut m = string_bytes(name.len() as u32, name);
        m.extend((map.len() as u32).to_le_bytes());
        m.extend_from_slice(map);
        m
    }

    #[test]
    fn strings_that_fit_pass() {
        let mut map = string_bytes(1, b"k");
        map.extend(string_bytes(2, b"vv"));
        assert!(fit(op::METADATA, &metadata(b"name", &map)));
        let mut channel = vec![0; 4];
        channel.extend([string_bytes(1, b"t"), string_bytes(0, b"")].concat());
        channel.extend(0u32.to_le_bytes());
        assert!(fit(op::CHANNEL, &channel));
    }

    #[test]
    fn a_string_claiming_more_than_the_record_is_overlong() {
        assert!(!fit(op::METADATA, &string_bytes(u32::MAX, b"rtd")));
        // The second string of a schema, after its id.
        let mut schema = vec![0; 2];
        schema.extend(string_bytes(1, b"a"));
        schema.extend(string_bytes(5, b"abcd"));
        assert!(!fit(op::SCHEMA, &schema));
        schema.push(b'e');
        assert!(fit(op::SCHEMA, &schema));
    }

    #[test]
    fn a_map_value_claiming_more_than_the_record_is_overlong() {
        let mut map = string_bytes(1, b"k");
        map.extend(string_bytes(0xfff0_0000, b"v"));
        assert!(!fit(op::METADATA, &metadata(b"m", &map)));
    }

    #[test]
    fn a_value_after_the_maps_length_is_still_checked() {
        // The map's length covers its key only; `mcap` reads the value anyway.
        let key = string_bytes(1, b"k");
        let mut m = metadata(b"m", &key);
        m.extend(string_bytes(0x4143_4d00, b"v"));
        assert!(!fit(op::METADATA, &m));
    }

    #[test]
    fn records_cut_short_are_left_to_mcap() {
        assert!(fit(op::CHANNEL, &[0; 3]));
        assert!(fit(op::METADATA, &[1, 0]));
        assert!(fit(op::MESSAGE, &[0xff; 64]), "no strings in a message");
    }
}
