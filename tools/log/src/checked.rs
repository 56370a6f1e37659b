//! The records of an MCAP file with every chunk checked before any of its records is handed out: what
//! the reader ([`crate::reader`]) walks, so a damaged chunk ends the walk instead of yielding altered
//! samples.
//!
//! `mcap`'s own `ChunkFlattener` checks a chunk's CRC (with `Options::ValidateChunkCrcs`) only after
//! it has yielded the chunk's records, so a bit flipped inside a chunk reached the caller as a sample
//! that was never recorded (the fuzz target `mcap_reader` found one). Here the chunk is decompressed
//! and checked whole first (the crate's `prevalidate_chunk_crcs`), with every record and chunk length
//! bounded before it is allocated, and the fields `mcap` trusts before it parses a record ([`fields`]).
//! A chunk whose CRC field is zero ("not computed" in MCAP) is not trusted either: rtd-log's writer
//! computes one for every chunk, so zero means damage, and the file is read up to that chunk.
//!
//! What it does not do: check the data section's or the summary's CRC (they come at the end, after
//! every message; the chunks carry all the messages), or interpret records.

mod fields;

use mcap::McapError;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The largest record or (decompressed) chunk accepted, bytes: far above what rtd-log writes (chunks
/// of at most about a second of samples, under 1 MiB at 1 kHz × 6 joints), and a bound on what a
/// damaged length field can make the reader allocate.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// Why a walk stopped before the end of the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Damage {
    /// What the MCAP reader found: a bad CRC, a truncated or malformed record.
    #[error(transparent)]
    Mcap(#[from] McapError),
    /// A chunk without a CRC, which rtd-log never writes.
    #[error("the chunk at byte {offset} carries no CRC (rtd-log writes one for every chunk): damaged")]
    ChunkWithoutCrc {
        /// Where the chunk record starts in the file.
        offset: usize,
    },
    /// A top-level record that rtd-log never writes at that place in the data section: a damaged opcode byte
    /// (see `first_damage`).
    #[error("a record of opcode {opcode:#04x} at byte {offset}, where rtd-log writes none: damaged")]
    UnexpectedRecord {
        /// Where the record starts in the file.
        offset: usize,
        /// Its opcode.
        opcode: u8,
    },
    /// A record of an opcode MCAP does not define. MCAP readers skip such records, but rtd-log writes none:
    /// here it is a damaged opcode byte, and skipping it would drop a whole chunk of states without a word
    /// (found by the `mcap_reader` fuzz target).
    #[error("a record of unknown opcode {opcode:#04x} (rtd-log writes none): damaged")]
    UnknownRecord {
        /// The opcode read.
        opcode: u8,
    },
    /// A record with a string longer than the record itself: a damaged length field, refused before the
    /// MCAP parser would reserve its length (up to 4 GiB; found by the `mcap_reader` fuzz target).
    #[error("a record of opcode {opcode:#04x} holds a string longer than the record: damaged")]
    OverlongString {
        /// The record's opcode.
        opcode: u8,
    },
}

/// The records rtd-log's reader interprets: schemas, channels, messages, metadata and the footer. Every
/// other record MCAP defines is stepped over unparsed (its framing is the reader's), so `mcap`'s parsers for
/// records nobody reads here never see damaged bytes: they trusted fields they should not have (a chunk
/// index's compression string, an attachment's CRC that panicked the parser when missing; found by the
/// `mcap_reader` fuzz target).
const INTERPRETED: [u8; 5] = [op::SCHEMA, op::CHANNEL, op::MESSAGE, op::METADATA, op::FOOTER];

/// The opcodes MCAP defines (header 0x01 to data end 0x0f).
const DEFINED: std::ops::RangeInclusive<u8> = op::HEADER..=op::DATA_END;

/// The records of an MCAP file that the reader interprets ([`INTERPRETED`]), in file order, chunks unpacked;
/// an `Err` ends the stream.
pub struct Records<'a> {
    rest: &'a [u8],
    reader: LinearReader,
    /// The damage that cut `rest` short, reported once the records before it are read.
    cut: Option<Damage>,
    done: bool,
}

impl std::fmt::Debug for Records<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Records")
            .field("rest", &self.rest.len())
            .field("cut", &self.cut)
            .field("done", &self.done)
            .finish_non_exhaustive()
    }
}

impl<'a> Records<'a> {
    /// The records of `bytes`, a whole MCAP file (magic first; the end magic may be missing).
    #[must_use]
    pub fn new(bytes: &'a [u8]) -> Self {
        let (rest, cut) = match first_damage(bytes) {
            Some((offset, damage)) => (bytes.get(..offset).unwrap_or(bytes), Some(damage)),
            None => (bytes, None),
        };
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES);
        Self {
            rest,
            reader: LinearReader::new_with_options(options),
            cut,
            done: false,
        }
    }
}

impl Iterator for Records<'_> {
    type Item = Result<Record<'static>, Damage>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let (now, later) = self.rest.split_at(need.min(self.rest.len()));
                    self.reader.insert(now.len()).copy_from_slice(now);
                    self.reader.notify_read(now.len());
                    self.rest = later;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    if !INTERPRETED.contains(&opcode) {
                        if DEFINED.contains(&opcode) {
                            continue;
                        }
                        self.done = true;
                        return Some(Err(Damage::UnknownRecord { opcode }));
                    }
                    if !fields::fit(opcode, data) {
                        self.done = true;
                        return Some(Err(Damage::OverlongString { opcode }));
                    }
                    return Some(match mcap::parse_record(opcode, data) {
                        Ok(record) => Ok(record.into_owned()),
                        Err(e) => {
                            self.done = true;
                            Err(e.into())
                        }
                    });
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e.into()));
                }
            }
        }
        self.done = true;
        self.cut.take().map(Err)
    }
}

/// The first place where the file is not what rtd-log writes, and why: a chunk whose CRC field is zero (the
/// chunk body's CRC field follows its start time, end time and uncompressed size, MCAP spec), or a top-level
/// record rtd-log never writes there. rtd-log's data section is the header, then chunks, each followed by at
/// most one message index per channel, with metadata records between them, then the data end (a 4-byte
/// body); after it only summary records (schemas, channels, statistics, indexes, summary offsets) up to the
/// footer. Any other record (a summary record before the data end, a chunk or message after it, a channel or
/// message outside a chunk, a footer before the data end, an opcode MCAP does not define, a data end of
/// another length) or a message index that follows no chunk or repeats a channel is a damaged opcode byte:
/// MCAP readers would skip such a record, and with it a whole chunk of states (found by the `mcap_reader`
/// fuzz target: a chunk's opcode 0x06 flipped to 0x07 read as a message index, and to 0x0f as the data end,
/// after which the next chunk was read as if nothing was missing).
///
/// The structure is checked only in files whose header names rtd-log's profile (`writer::PROFILE`); another
/// writer's file (a foreign recording) is read as MCAP allows, and the chunk CRC rule alone applies.
fn first_damage(bytes: &[u8]) -> Option<(usize, Damage)> {
    const CRC_AT: usize = 24;
    /// A data end record's body: the data section's CRC.
    const DATA_END_LEN: u64 = 4;
    let no_crc = |f: &Frame| bytes.get(f.body + CRC_AT..f.body + CRC_AT + 4) == Some(&[0; 4][..]);
    let mut indexed: Vec<u16> = Vec::new();
    let mut after_chunk = false;
    let mut strict = false;
    let mut summary = false;
    for (k, f) in frames(bytes).enumerate() {
        if k == 0 && f.opcode == op::HEADER {
            strict = header_profile(bytes, f.body) == Some(crate::writer::PROFILE.as_bytes());
            continue;
        }
        if !strict {
            if f.opcode == op::CHUNK && no_crc(&f) {
                return Some((f.offset, Damage::ChunkWithoutCrc { offset: f.offset }));
            }
            continue;
        }
        let unexpected = Some((
            f.offset,
            Damage::UnexpectedRecord {
                offset: f.offset,
                opcode: f.opcode,
            },
        ));
        if summary {
            match f.opcode {
                op::SCHEMA
                | op::CHANNEL
                | op::STATISTICS
                | op::CHUNK_INDEX
                | op::ATTACHMENT_INDEX
                | op::METADATA_INDEX
                | op::SUMMARY_OFFSET => continue,
                op::FOOTER => return None,
                _ => return unexpected,
            }
        }
        match f.opcode {
            op::DATA_END if f.len == DATA_END_LEN => summary = true,
            op::CHUNK => {
                if no_crc(&f) {
                    return Some((f.offset, Damage::ChunkWithoutCrc { offset: f.offset }));
                }
                indexed.clear();
                after_chunk = true;
            }
            op::MESSAGE_INDEX => {
                let channel = bytes
                    .get(f.body..f.body + 2)
                    .and_then(|b| <[u8; 2]>::try_from(b).ok())
                    .map(u16::from_le_bytes);
                match channel {
                    Some(c) if after_chunk && !indexed.contains(&c) => indexed.push(c),
                    _ => return unexpected,
                }
            }
            op::METADATA => after_chunk = false,
            _ => return unexpected,
        }
    }
    None
}

/// The profile string of the header record whose body starts at `body` (a u32 length, then the bytes).
fn header_profile(bytes: &[u8], body: usize) -> Option<&[u8]> {
    let len: [u8; 4] = bytes.get(body..body + 4)?.try_into().ok()?;
    let len = usize::try_from(u32::from_le_bytes(len)).ok()?;
    bytes.get(body + 4..body.checked_add(4)?.checked_add(len)?)
}

/// A top-level record's place in the file.
#[derive(Clone, Copy, Debug)]
struct Frame {
    offset: usize,
    opcode: u8,
    /// Where its body starts.
    body: usize,
    /// Its body's length as its record says.
    len: u64,
}

/// The top-level records by their framing (opcode u8, length u64 LE, body), from after the magic to
/// the footer or to a record header that does not fit.
fn frames(bytes: &[u8]) -> impl Iterator<Item = Frame> + '_ {
    let mut at = Some(mcap::MAGIC.len());
    std::iter::from_fn(move || {
        let offset = at.take()?;
        let opcode = *bytes.get(offset)?;
        let len: [u8; 8] = bytes.get(offset + 1..offset + 9)?.try_into().ok()?;
        let len = u64::from_le_bytes(len);
        let body = offset + 9;
        if opcode != op::FOOTER {
            at = usize::try_from(len).ok().and_then(|len| body.checked_add(len));
        }
        Some(Frame {
            offset,
            opcode,
            body,
            len,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::{RecordingWriter, Rotation};
    use rtd_ipc_types::StateSample;

    /// A recording of 300 one-joint samples, a chunk per flush (every 60).
    fn recording() -> Vec<u8> {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("rtd-log-checked-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.mcap");
        let mut w = RecordingWriter::create(&path, Rotation::default(), Default::default(), vec!["j".into()])
            .unwrap();
        for seq in 1..=300u64 {
            let mut s = StateSample::ZERO;
            s.seq = seq;
            s.joint_count = 1;
            s.joints_mut()[0].position_rad = seq as f64 * 1e-3;
            w.write_state(&s).unwrap();
            if seq % 60 == 0 {
                w.flush().unwrap();
            }
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        bytes
    }

    fn chunks(bytes: &[u8]) -> Vec<Frame> {
        frames(bytes).filter(|f| f.opcode == op::CHUNK).collect()
    }

    /// Messages read, and the error that ended the walk.
    fn walk(bytes: &[u8]) -> (usize, Option<Damage>) {
        let mut messages = 0;
        for r in Records::new(bytes) {
            match r {
                Ok(Record::Message { .. }) => messages += 1,
                Ok(_) => {}
                Err(e) => return (messages, Some(e)),
            }
        }
        (messages, None)
    }

    #[test]
    fn a_whole_recording_yields_every_message() {
        let bytes = recording();
        assert!(chunks(&bytes).len() >= 5, "a chunk per flush");
        let (n, err) = walk(&bytes);
        assert_eq!(n, 300);
        assert!(err.is_none(), "{err:?}");
    }

    #[test]
    fn a_damaged_chunk_yields_none_of_its_messages() {
        let mut bytes = recording();
        let third = chunks(&bytes)[2];
        let next = chunks(&bytes)[3].offset;
        let before = walk(&bytes[..third.offset]).0;
        assert!(before > 0 && before < walk(&bytes[..next]).0);
        // A bit flipped in the middle of the third chunk's compressed records.
        bytes[(third.body + next) / 2] ^= 0x40;
        let (n, err) = walk(&bytes);
        assert_eq!(n, before, "the chunks before it, nothing of it");
        assert!(matches!(err, Some(Damage::Mcap(_))), "{err:?}");
    }

    #[test]
    fn a_chunk_whose_opcode_is_damaged_ends_the_walk_before_it() {
        let mut bytes = recording();
        let third = chunks(&bytes)[2];
        let before = walk(&bytes[..third.offset]).0;
        // The chunk's opcode (0x06) with a bit flipped: an opcode MCAP does not define, which its readers skip.
        bytes[third.offset] ^= 0x80;
        let (n, err) = walk(&bytes);
        assert_eq!(n, before, "nothing after the damaged record");
        assert!(
            matches!(err, Some(Damage::UnexpectedRecord { opcode: 0x86, offset }) if offset == third.offset),
            "{err:?}"
        );
    }

    #[test]
    fn a_chunk_read_as_another_known_record_ends_the_walk_before_it() {
        // 0x06 (chunk) with one bit flipped is a message index (0x07), a channel (0x04), a footer (0x02) or
        // a summary offset (0x0e): each a record MCAP readers accept and would skip with the chunk's states.
        for opcode in [0x07, 0x04, 0x02, 0x0e] {
            let mut bytes = recording();
            let third = chunks(&bytes)[2];
            let before = walk(&bytes[..third.offset]).0;
            bytes[third.offset] = opcode;
            let (n, err) = walk(&bytes);
            assert_eq!(
                n, before,
                "opcode {opcode:#04x}: nothing after the damaged record"
            );
            // A message index is told from the chunk's own index records after it (a repeated channel).
            assert!(
                matches!(err, Some(Damage::UnexpectedRecord { offset, .. }) if offset >= third.offset),
                "opcode {opcode:#04x}: {err:?}"
            );
        }
    }

    #[test]
    fn a_chunk_read_as_the_data_end_ends_the_walk_before_it() {
        // 0x06 ^ 0x09 = 0x0f (the fuzz target's input): MCAP readers took the chunk for the data end, read the
        // next chunk as a summary record would be, and so lost one chunk of states without a word.
        let mut bytes = recording();
        let third = chunks(&bytes)[2];
        let before = walk(&bytes[..third.offset]).0;
        bytes[third.offset] = op::DATA_END;
        let (n, err) = walk(&bytes);
        assert_eq!(n, before, "nothing after the damaged record");
        assert!(
            matches!(err, Some(Damage::UnexpectedRecord { opcode: op::DATA_END, offset }) if offset == third.offset),
            "{err:?}"
        );
    }

    #[test]
    fn a_chunk_after_the_data_end_is_damage() {
        // A well-formed data end (a 4-byte body) before the third chunk: what follows it is the summary, where
        // rtd-log writes no chunk.
        let bytes = recording();
        let third = chunks(&bytes)[2];
        let data_end = record(op::DATA_END, &[0; 4]);
        let moved = third.offset + data_end.len();
        let bytes = [&bytes[..third.offset], &data_end, &bytes[third.offset..]].concat();
        let (n, err) = walk(&bytes);
        assert_eq!(n, walk(&bytes[..third.offset]).0);
        assert!(
            matches!(err, Some(Damage::UnexpectedRecord { opcode: op::CHUNK, offset }) if offset == moved),
            "{err:?}"
        );
    }

    #[test]
    fn a_chunk_without_a_crc_ends_the_walk_before_it() {
        let mut bytes = recording();
        let second = chunks(&bytes)[2];
        let before = walk(&bytes[..second.offset]).0;
        bytes[second.body + 24..second.body + 28].fill(0);
        let (n, err) = walk(&bytes);
        assert_eq!(n, before);
        assert!(
            matches!(err, Some(Damage::ChunkWithoutCrc { offset }) if offset == second.offset),
            "{err:?}"
        );
        assert!(err.unwrap().to_string().contains("carries no CRC"));
    }

    /// A record: opcode, u64 LE length, body.
    fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
        let mut r = vec![opcode];
        r.extend((body.len() as u64).to_le_bytes());
        r.extend_from_slice(body);
        r
    }

    fn string(s: &str) -> Vec<u8> {
        let mut b = (s.len() as u32).to_le_bytes().to_vec();
        b.extend_from_slice(s.as_bytes());
        b
    }

    #[test]
    fn a_string_longer_than_its_record_is_refused_before_it_is_parsed() {
        // A foreign file (another profile: read as MCAP allows) with a metadata record whose name claims 4 GiB:
        // `mcap`'s parser reserved all of it before finding the record's end (the fuzz target's inputs).
        let mut bytes = mcap::MAGIC.to_vec();
        bytes.extend(record(op::HEADER, &[string("ros2"), string("x")].concat()));
        let mut metadata = u32::MAX.to_le_bytes().to_vec();
        metadata.extend(b"name");
        bytes.extend(record(op::METADATA, &metadata));
        let (n, err) = walk(&bytes);
        assert_eq!(n, 0);
        assert!(
            matches!(err, Some(Damage::OverlongString { opcode: op::METADATA })),
            "{err:?}"
        );
        assert!(err.unwrap().to_string().contains("longer than the record"));
    }

    #[test]
    fn a_recording_whose_metadata_string_is_damaged_ends_the_walk_there() {
        let mut bytes = recording();
        let meta = frames(&bytes)
            .find(|f| f.opcode == op::METADATA)
            .expect("a metadata record");
        let before = walk(&bytes[..meta.offset]).0;
        // The top byte of the metadata name's length.
        bytes[meta.body + 3] = 0x7f;
        let (n, err) = walk(&bytes);
        assert_eq!(n, before);
        assert!(
            matches!(err, Some(Damage::OverlongString { opcode: op::METADATA })),
            "{err:?}"
        );
    }

    #[test]
    fn records_the_reader_does_not_interpret_are_stepped_over_unparsed() {
        // In a foreign file: an attachment that ends before its CRC, which panicked mcap 0.26's parser ("slice
        // index starts at 42 but ends at 38"), and a chunk index whose compression string claims 1 GB.
        let mut bytes = mcap::MAGIC.to_vec();
        bytes.extend(record(op::HEADER, &[string("ros2"), string("x")].concat()));
        let mut attachment = vec![0; 16];
        attachment.extend([string("a"), string("")].concat());
        attachment.extend(0u64.to_le_bytes());
        attachment.extend([0; 2]);
        bytes.extend(record(op::ATTACHMENT, &attachment));
        let mut chunk_index = vec![0; 32];
        chunk_index.extend(0u32.to_le_bytes());
        chunk_index.extend(0u64.to_le_bytes());
        chunk_index.extend(0x4141_4141u32.to_le_bytes());
        bytes.extend(record(op::CHUNK_INDEX, &chunk_index));
        bytes.extend(record(
            op::METADATA,
            &[string("m"), 0u32.to_le_bytes().to_vec()].concat(),
        ));
        let seen: Vec<_> = Records::new(&bytes)
            .map(|r| r.map(|r| matches!(r, Record::Metadata(_))))
            .collect();
        assert!(
            matches!(seen.as_slice(), [Ok(true)]),
            "only the metadata: {seen:?}"
        );
    }

    #[test]
    fn a_damaged_length_is_refused_before_it_is_allocated() {
        let mut bytes = recording();
        let first = chunks(&bytes)[0];
        // The chunk's uncompressed size, 8 bytes after its start and end times: about 2^62 bytes.
        bytes[first.body + 16 + 7] = 0x40;
        let (n, err) = walk(&bytes);
        assert_eq!(n, 0);
        assert!(err.is_some());
    }
}
