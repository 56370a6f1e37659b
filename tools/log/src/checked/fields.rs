//! The fields of an MCAP record that `mcap` 0.26 trusts, checked before it parses the record:
//!
//! - **every length-prefixed string fits inside the record** ([`fit`]): its parser reserves a string's
//!   whole claimed length before it reads a byte of it, so one damaged u32 made a 132-byte file ask for
//!   4 GiB (the `mcap_reader` fuzz target found such inputs in attachment, metadata, channel and header
//!   records);
//! - **an attachment holds its header, data length and CRC** ([`attachment_too_short`]): its parser
//!   slices the record without a check and panics when the CRC's 4 bytes are missing (found by the same
//!   target).
//!
//! Only these fields are walked: fixed fields are stepped over by size, and the byte-length-prefixed maps of
//! integers (which `mcap` parses element by element, reserving nothing) by their length. What it does not
//! do: parse values, or check what `mcap` checks itself (a schema's data, a chunk's header and records, an
//! attachment's data length). A record too short for its fixed fields passes [`fit`]: `mcap` reports the
//! truncation without allocating.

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
    /// A u32 byte length, then a map of integers: stepped over.
    IntMap,
}

/// The fields of `opcode`'s record up to its last string; records without strings have none.
fn layout(opcode: u8) -> &'static [Field] {
    use Field::{Fixed, IntMap, Str, StrMap};
    match opcode {
        op::HEADER => &[Str, Str],
        op::SCHEMA => &[Fixed(2), Str, Str],
        op::CHANNEL => &[Fixed(4), Str, Str, StrMap],
        op::CHUNK => &[Fixed(28), Str],
        op::CHUNK_INDEX => &[Fixed(32), IntMap, Fixed(8), Str],
        op::ATTACHMENT => &[Fixed(16), Str, Str],
        op::ATTACHMENT_INDEX => &[Fixed(40), Str, Str],
        op::METADATA => &[Str, StrMap],
        op::METADATA_INDEX => &[Fixed(16), Str],
        _ => &[],
    }
}

/// `false` when a string of the record `body` of `opcode` claims more bytes than the record has left.
pub(super) fn fit(opcode: u8, body: &[u8]) -> bool {
    !matches!(walk(layout(opcode), body), Walk::Overlong)
}

/// `true` when the attachment record `body` ends before its data length and the 4-byte CRC after its data,
/// where `mcap` would panic instead of reporting it.
pub(super) fn attachment_too_short(body: &[u8]) -> bool {
    const CRC_LEN: usize = 4;
    use Field::{Fixed, Str};
    match walk(&[Fixed(16), Str, Str, Fixed(8)], body) {
        Walk::Ends(header_len) => body.len() - header_len < CRC_LEN,
        Walk::Short | Walk::Overlong => false,
    }
}

/// How a walk over a record's fields ended.
enum Walk {
    /// Every field inside the record; this many bytes taken.
    Ends(usize),
    /// The record ends inside a field (a fixed one or a length).
    Short,
    /// A string claims more than the record has left.
    Overlong,
}

fn walk(fields: &[Field], body: &[u8]) -> Walk {
    let mut rest = body;
    for field in fields {
        let step = match field {
            Field::Fixed(n) => Step::Over(*n),
            Field::Str => string(rest),
            Field::IntMap => match length(rest) {
                Some(n) => Step::Over(4 + n),
                None => Step::Short,
            },
            Field::StrMap => string_map(rest),
        };
        match step {
            Step::Over(n) => match rest.get(n..) {
                Some(after) => rest = after,
                None => return Walk::Short,
            },
            Step::Short => return Walk::Short,
            Step::Overlong => return Walk::Overlong,
        }
    }
    Walk::Ends(body.len() - rest.len())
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

    #[test]
    fn strings_that_fit_pass() {
        let mut body = string_bytes(3, b"rtd");
        body.extend(string_bytes(0, b""));
        assert!(fit(op::HEADER, &body));
        let mut metadata = string_bytes(4, b"name");
        let mut map = string_bytes(1, b"k");
        map.extend(string_bytes(2, b"vv"));
        metadata.extend((map.len() as u32).to_le_bytes());
        metadata.extend(map);
        assert!(fit(op::METADATA, &metadata));
    }

    #[test]
    fn a_string_claiming_more_than_the_record_is_overlong() {
        let body = string_bytes(u32::MAX, b"rtd");
        assert!(!fit(op::HEADER, &body));
        // The second string of an attachment, after its two timestamps.
        let mut attachment = vec![0; 16];
        attachment.extend(string_bytes(1, b"a"));
        attachment.extend(string_bytes(5, b"abcd"));
        assert!(!fit(op::ATTACHMENT, &attachment));
        attachment.push(b'e');
        assert!(fit(op::ATTACHMENT, &attachment));
    }

    #[test]
    fn a_map_value_claiming_more_than_the_record_is_overlong() {
        let mut metadata = string_bytes(1, b"m");
        let mut map = string_bytes(1, b"k");
        map.extend(string_bytes(0xfff0_0000, b"v"));
        metadata.extend((map.len() as u32).to_le_bytes());
        metadata.extend(map);
        assert!(!fit(op::METADATA, &metadata));
    }

    #[test]
    fn a_value_after_the_maps_length_is_still_checked() {
        // The map's length covers its key only; `mcap` reads the value anyway.
        let mut metadata = string_bytes(1, b"m");
        let key = string_bytes(1, b"k");
        metadata.extend((key.len() as u32).to_le_bytes());
        metadata.extend(key);
        metadata.extend(string_bytes(0x4143_4d00, b"v"));
        assert!(!fit(op::METADATA, &metadata));
    }

    #[test]
    fn an_attachment_without_room_for_its_crc_is_too_short() {
        let mut attachment = vec![0; 16];
        attachment.extend(string_bytes(1, b"a"));
        attachment.extend(string_bytes(0, b""));
        attachment.extend(0u64.to_le_bytes());
        assert!(attachment_too_short(&attachment), "no CRC");
        attachment.extend([0; 3]);
        assert!(attachment_too_short(&attachment), "3 of its 4 bytes");
        attachment.push(0);
        assert!(!attachment_too_short(&attachment));
        assert!(!attachment_too_short(&[0; 10]), "a short header: mcap reports it");
    }

    #[test]
    fn records_cut_short_are_left_to_mcap() {
        assert!(fit(op::ATTACHMENT, &[0; 10]));
        assert!(fit(op::HEADER, &[1, 0]));
        assert!(fit(op::MESSAGE, &[0xff; 64]), "no strings in a message");
    }
}
