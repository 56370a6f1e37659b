//! cannelloni's UDP data-frame format, sans-I/O: encode frames into a datagram, validate and decode one.
//!
//! The layout, checked against cannelloni's own source (repository `mguentner/cannelloni`: `cannelloni.h`
//! for the header struct and constants, `parser.cpp` `parseFrames`/`buildPacket` for the frame records,
//! `doc/udp_format.md` for the prose, `udpthread.h` for the payload size), everything big-endian:
//!
//! | offset | bytes | field     | value                                                                      |
//! |--------|-------|-----------|----------------------------------------------------------------------------|
//! | 0      | 1     | version   | [`VERSION`] = 2 (`CANNELLONI_FRAME_VERSION`)                               |
//! | 1      | 1     | op code   | [`OP_DATA`] = 0 (`enum op_codes {DATA, ACK, NACK}`)                        |
//! | 2      | 1     | seq no    | sender's datagram counter, +1 per datagram, wraps at 256                   |
//! | 3      | 2     | count     | number of CAN frame records that follow (`htons`)                          |
//! | 5      | ...   | records   | `count` times: can_id (4, `htonl`), len (1), [flags (1), FD only], data    |
//!
//! A record's `can_id` is SocketCAN's `canid_t`: bits 0..=10 the standard id (or 0..=28 with
//! [`CAN_EFF_FLAG`]), plus [`CAN_EFF_FLAG`], [`CAN_RTR_FLAG`] and [`CAN_ERR_FLAG`] as `<linux/can.h>` defines
//! them. `len` is the payload length; its top bit [`CANFD_FRAME_FLAG`] (cannelloni's `CANFD_FRAME`) marks a
//! CAN FD frame, which inserts a `flags` byte before the data. A remote (RTR) frame carries no data bytes
//! although its `len` says how many it requests (`parser.cpp`: "RTR Frames have no data section although
//! they have a dlc"). The header is `CANNELLONI_DATA_PACKET_BASE_SIZE` = 5 bytes, a record at least
//! `CANNELLONI_FRAME_BASE_SIZE` = 5; cannelloni fills datagrams up to `UDP_PAYLOAD_SIZE` = 1472 bytes
//! ([`CANNELLONI_PAYLOAD`]).
//!
//! # Where this is stricter than cannelloni
//! cannelloni delivers the records it parsed before hitting a truncated one and ignores bytes after the
//! last record. Here a datagram is validated whole first and then accepted whole or rejected whole
//! ([`MalformedDatagram`]): trailing bytes, a classic `len` above 8, an FD `len` above 64 and a standard
//! id with bits above bit 10 are rejected. Datagrams that cannelloni itself builds pass all of these.
//! An empty datagram (`count` = 0) is valid and carries nothing (cannelloni ignores it silently too).
//!
//! # What this module does not do
//! No sockets, no sequence policy (see [`super::sequence`]) and no allocation: encoding writes into a
//! caller's buffer, decoding reads from one.

use crate::bus::BusErrorEvent;
use crate::bus::socketcan::classify_error_frame;
use crate::frame::{CanFrame, MAX_DATA_LEN, MAX_STANDARD_ID};

/// The format version this module speaks (`CANNELLONI_FRAME_VERSION`).
pub const VERSION: u8 = 2;
/// Op code of a data datagram (`DATA` in cannelloni's `enum op_codes`).
pub const OP_DATA: u8 = 0;
/// Op code `ACK` (defined by cannelloni's `enum op_codes`; its UDP path rejects it, and so does this).
pub const OP_ACK: u8 = 1;
/// Op code `NACK` (as [`OP_ACK`]).
pub const OP_NACK: u8 = 2;
/// Bytes of the datagram header (`CANNELLONI_DATA_PACKET_BASE_SIZE`).
pub const HEADER_LEN: usize = 5;
/// Bytes of a record before its data: can_id and len (`CANNELLONI_FRAME_BASE_SIZE`).
pub const RECORD_BASE_LEN: usize = 5;
/// Bytes of a record carrying a full classic frame (8 data bytes).
pub const MAX_CLASSIC_RECORD_LEN: usize = RECORD_BASE_LEN + MAX_DATA_LEN;
/// Top bit of `len`: the record is a CAN FD frame and a flags byte follows (`CANFD_FRAME`).
pub const CANFD_FRAME_FLAG: u8 = 0x80;
/// Largest CAN FD payload, bytes.
pub const MAX_FD_DATA_LEN: usize = 64;
/// `canid_t` flag: 29-bit extended frame (`CAN_EFF_FLAG` in `<linux/can.h>`).
pub const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// `canid_t` flag: remote transmission request (`CAN_RTR_FLAG`).
pub const CAN_RTR_FLAG: u32 = 0x4000_0000;
/// `canid_t` flag: error message frame (`CAN_ERR_FLAG`).
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// `canid_t` mask of a standard (11-bit) id (`CAN_SFF_MASK`).
pub const CAN_SFF_MASK: u32 = 0x0000_07FF;
/// `canid_t` mask of an extended (29-bit) id (`CAN_EFF_MASK`).
pub const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;
/// The datagram payload cannelloni fills up to (`UDP_PAYLOAD_SIZE`: a 1500-byte Ethernet MTU minus the
/// IPv4 and UDP headers). The default largest datagram [`super::UdpBus`] sends.
pub const CANNELLONI_PAYLOAD: usize = 1472;
/// The largest UDP payload over IPv4 (65 535 − 20 − 8), bytes.
pub const MAX_UDP_PAYLOAD: usize = 65_507;

/// Why a received datagram was rejected. `Copy`: produced on the receive path. Indices count records
/// from 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, thiserror::Error)]
#[non_exhaustive]
pub enum MalformedDatagram {
    /// Fewer than [`HEADER_LEN`] bytes.
    #[error("datagram of {len} bytes is shorter than the 5-byte header")]
    ShortHeader {
        /// Received length, bytes.
        len: usize,
    },
    /// The version byte is not [`VERSION`].
    #[error("datagram version {0} (expected 2)")]
    WrongVersion(u8),
    /// The op code is not [`OP_DATA`].
    #[error("datagram op code {0} (expected DATA = 0)")]
    WrongOpCode(u8),
    /// The datagram ends inside a record (its base, FD flags or data).
    #[error("datagram ends inside record {index}")]
    TruncatedRecord {
        /// The record that does not fit.
        index: u16,
    },
    /// A record's length is above 8 (classic) or 64 (CAN FD).
    #[error("record {index} has length {len} (classic max 8, FD max 64)")]
    OversizeLength {
        /// The record.
        index: u16,
        /// Its length, without the FD flag.
        len: u8,
        /// Whether the FD flag was set.
        fd: bool,
    },
    /// A standard-format record's id has bits above the 11-bit range set.
    #[error("record {index} has standard id {can_id:#x} beyond 11 bits")]
    BadStandardId {
        /// The record.
        index: u16,
        /// Its raw `can_id`.
        can_id: u32,
    },
    /// Bytes are left after the `count` records the header announced.
    #[error("datagram announces {count} records but {trailing} bytes follow them")]
    CountMismatch {
        /// The header's count.
        count: u16,
        /// Bytes after the last announced record.
        trailing: usize,
    },
}

/// A frame the transport receives but does not deliver as a [`CanFrame`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ForeignFrame {
    /// A 29-bit extended frame.
    Extended,
    /// A remote (RTR) frame.
    Remote,
    /// A CAN FD frame.
    Fd,
}

/// One decoded record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Record {
    /// A classic data frame with an 11-bit id.
    Data(CanFrame),
    /// A SocketCAN error frame (`CAN_ERR_FLAG`), classified as the SocketCAN backend does.
    Error(BusErrorEvent),
    /// Traffic the joint protocol does not use.
    Foreign(ForeignFrame),
}

impl Record {
    /// Whether the transport delivers this record as a bus event.
    #[must_use]
    pub const fn is_deliverable(&self) -> bool {
        !matches!(self, Record::Foreign(_))
    }
}

/// The header of a datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Header {
    /// Sequence number, 0..=255.
    pub seq: u8,
    /// Number of records that follow.
    pub count: u16,
}

/// What [`validate`] learned about a well-formed datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Summary {
    /// The header.
    pub header: Header,
    /// Records that are deliverable ([`Record::Data`] or [`Record::Error`]).
    pub deliverable: u16,
    /// Records that are [`Record::Foreign`].
    pub foreign: u16,
}

/// Bytes a classic frame takes in a datagram.
#[must_use]
pub const fn record_len(frame: &CanFrame) -> usize {
    RECORD_BASE_LEN + frame.len()
}

/// Write the header into `buf[..5]`. `None` if `buf` is shorter than [`HEADER_LEN`].
pub fn write_header(buf: &mut [u8], header: Header) -> Option<()> {
    let [c0, c1] = header.count.to_be_bytes();
    let out = buf.get_mut(..HEADER_LEN)?;
    out.copy_from_slice(&[VERSION, OP_DATA, header.seq, c0, c1]);
    Some(())
}

/// Write `frame` as a record at the start of `buf`; the number of bytes written, or `None` if it does
/// not fit.
pub fn write_record(buf: &mut [u8], frame: &CanFrame) -> Option<usize> {
    let n = record_len(frame);
    let out = buf.get_mut(..n)?;
    let (id, rest) = out.split_at_mut(4);
    id.copy_from_slice(&u32::from(frame.id()).to_be_bytes());
    let (len, data) = rest.split_first_mut()?;
    // CanFrame::len() <= 8: lossless.
    #[allow(clippy::cast_possible_truncation)]
    let len_u8 = frame.len() as u8;
    *len = len_u8;
    data.copy_from_slice(frame.data());
    Some(n)
}

/// Why [`encode_datagram`] could not encode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeDatagramError {
    /// The frames do not fit `out` (which needs [`HEADER_LEN`] plus every [`record_len`]).
    #[error("{needed} bytes needed, the buffer has {available}")]
    BufferTooSmall {
        /// Bytes the datagram needs.
        needed: usize,
        /// Bytes `out` has.
        available: usize,
    },
    /// More than 65 535 frames.
    #[error("{0} frames do not fit the 16-bit count")]
    TooManyFrames(usize),
}

/// Encode `frames` as one datagram with sequence number `seq` into `out`; the datagram's length.
///
/// # Errors
/// As [`EncodeDatagramError`] says; nothing useful is left in `out` then.
pub fn encode_datagram(seq: u8, frames: &[CanFrame], out: &mut [u8]) -> Result<usize, EncodeDatagramError> {
    let count = u16::try_from(frames.len()).map_err(|_| EncodeDatagramError::TooManyFrames(frames.len()))?;
    let needed = HEADER_LEN + frames.iter().map(record_len).sum::<usize>();
    let too_small = EncodeDatagramError::BufferTooSmall {
        needed,
        available: out.len(),
    };
    write_header(out, Header { seq, count }).ok_or(too_small)?;
    let mut at = HEADER_LEN;
    for f in frames {
        let rest = out.get_mut(at..).ok_or(too_small)?;
        at += write_record(rest, f).ok_or(too_small)?;
    }
    Ok(at)
}

/// Read the header of `datagram`, checking length, version and op code.
///
/// # Errors
/// [`MalformedDatagram::ShortHeader`], [`MalformedDatagram::WrongVersion`] or
/// [`MalformedDatagram::WrongOpCode`].
pub fn read_header(datagram: &[u8]) -> Result<Header, MalformedDatagram> {
    let Some(&[version, op, seq, c0, c1]) = datagram.first_chunk::<HEADER_LEN>() else {
        return Err(MalformedDatagram::ShortHeader { len: datagram.len() });
    };
    if version != VERSION {
        return Err(MalformedDatagram::WrongVersion(version));
    }
    if op != OP_DATA {
        return Err(MalformedDatagram::WrongOpCode(op));
    }
    Ok(Header {
        seq,
        count: u16::from_be_bytes([c0, c1]),
    })
}

/// Decode the record at the start of `bytes` (record number `index`, for errors): the record and the
/// bytes it took.
///
/// # Errors
/// [`MalformedDatagram::TruncatedRecord`], [`MalformedDatagram::OversizeLength`] or
/// [`MalformedDatagram::BadStandardId`].
pub fn read_record(bytes: &[u8], index: u16) -> Result<(Record, usize), MalformedDatagram> {
    let truncated = MalformedDatagram::TruncatedRecord { index };
    let Some(&[i0, i1, i2, i3, raw_len]) = bytes.first_chunk::<RECORD_BASE_LEN>() else {
        return Err(truncated);
    };
    let can_id = u32::from_be_bytes([i0, i1, i2, i3]);
    let fd = raw_len & CANFD_FRAME_FLAG != 0;
    let len = raw_len & !CANFD_FRAME_FLAG;
    let max = if fd { MAX_FD_DATA_LEN } else { MAX_DATA_LEN };
    if usize::from(len) > max {
        return Err(MalformedDatagram::OversizeLength { index, len, fd });
    }
    let data_at = RECORD_BASE_LEN + usize::from(fd);
    let remote = can_id & CAN_RTR_FLAG != 0;
    let data_len = if remote { 0 } else { usize::from(len) };
    let end = data_at + data_len;
    let data = bytes.get(data_at..end).ok_or(truncated)?;
    let extended = can_id & CAN_EFF_FLAG != 0;
    let error = can_id & CAN_ERR_FLAG != 0;
    // An error frame's low 29 bits are its error classes (`CAN_ERR_MASK`), not an id.
    if !extended && !error && can_id & CAN_EFF_MASK & !CAN_SFF_MASK != 0 {
        return Err(MalformedDatagram::BadStandardId { index, can_id });
    }
    let record = if error {
        // Error frames are classic 8-byte frames (CAN_ERR_DLC); shorter payloads read as zero-padded.
        let mut payload = [0u8; MAX_DATA_LEN];
        for (dst, src) in payload.iter_mut().zip(data) {
            *dst = *src;
        }
        Record::Error(classify_error_frame(can_id, &payload))
    } else if fd {
        Record::Foreign(ForeignFrame::Fd)
    } else if remote {
        Record::Foreign(ForeignFrame::Remote)
    } else if extended {
        Record::Foreign(ForeignFrame::Extended)
    } else {
        let mut payload = [0u8; MAX_DATA_LEN];
        for (dst, src) in payload.iter_mut().zip(data) {
            *dst = *src;
        }
        // The id check above leaves 11 bits: lossless.
        #[allow(clippy::cast_possible_truncation)]
        let id = (can_id & CAN_SFF_MASK) as u16 & MAX_STANDARD_ID;
        Record::Data(CanFrame::from_parts(id, payload, data_len))
    };
    Ok((record, end))
}

/// Check a whole datagram: header, every announced record, nothing after them.
///
/// # Errors
/// The first problem found, as a [`MalformedDatagram`].
pub fn validate(datagram: &[u8]) -> Result<Summary, MalformedDatagram> {
    let header = read_header(datagram)?;
    let mut at = HEADER_LEN;
    let mut deliverable = 0u16;
    for index in 0..header.count {
        let rest = datagram.get(at..).unwrap_or(&[]);
        let (record, used) = read_record(rest, index)?;
        at += used;
        if record.is_deliverable() {
            deliverable += 1;
        }
    }
    let trailing = datagram.len().saturating_sub(at);
    if trailing != 0 {
        return Err(MalformedDatagram::CountMismatch {
            count: header.count,
            trailing,
        });
    }
    Ok(Summary {
        header,
        deliverable,
        foreign: header.count - deliverable,
    })
}

/// The records of a datagram that passed [`validate`], in order.
#[derive(Clone, Debug)]
pub struct Records<'a> {
    rest: &'a [u8],
    index: u16,
    left: u16,
}

impl<'a> Records<'a> {
    /// Iterate over the records of `datagram`, after validating it.
    ///
    /// # Errors
    /// As [`validate`].
    pub fn new(datagram: &'a [u8]) -> Result<(Summary, Records<'a>), MalformedDatagram> {
        let summary = validate(datagram)?;
        let rest = datagram.get(HEADER_LEN..).unwrap_or(&[]);
        Ok((
            summary,
            Records {
                rest,
                index: 0,
                left: summary.header.count,
            },
        ))
    }
}

impl Iterator for Records<'_> {
    type Item = Record;

    fn next(&mut self) -> Option<Record> {
        if self.left == 0 {
            return None;
        }
        // Validated: every announced record decodes.
        let (record, used) = read_record(self.rest, self.index).ok()?;
        self.rest = self.rest.get(used..).unwrap_or(&[]);
        self.index += 1;
        self.left -= 1;
        Some(record)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trips_and_rejects() {
        let mut buf = [0u8; 5];
        write_header(
            &mut buf,
            Header {
                seq: 7,
                count: 0x0102,
            },
        )
        .unwrap();
        assert_eq!(buf, [2, 0, 7, 1, 2]);
        assert_eq!(
            read_header(&buf),
            Ok(Header {
                seq: 7,
                count: 0x0102
            })
        );
        assert_eq!(
            read_header(&buf[..4]),
            Err(MalformedDatagram::ShortHeader { len: 4 })
        );
        assert!(write_header(&mut [0u8; 4], Header { seq: 0, count: 0 }).is_none());
    }

    #[test]
    fn record_fits_or_not() {
        let f = CanFrame::new(0x123, &[9, 8, 7]).unwrap();
        let mut buf = [0u8; 8];
        assert_eq!(write_record(&mut buf, &f), Some(8));
        assert_eq!(buf, [0, 0, 0x01, 0x23, 3, 9, 8, 7]);
        assert_eq!(write_record(&mut buf[..7], &f), None);
        assert_eq!(read_record(&buf, 0), Ok((Record::Data(f), 8)));
    }
}
