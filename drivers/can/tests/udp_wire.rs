//! cannelloni's UDP data-frame format, byte by byte. The golden datagrams are written out by hand from the
//! layout in cannelloni's source (`cannelloni.h`: `struct CannelloniDataPacket { uint8_t version; uint8_t
//! op_code; uint8_t seq_no; uint16_t count; }`, packed, `CANNELLONI_FRAME_VERSION 2`, `DATA = 0`;
//! `parser.cpp` `buildPacket`: per frame `htonl(can_id)`, `len`, [`flags` if `len & CANFD_FRAME`], data
//! unless `CAN_RTR_FLAG`), not produced by the encoder under test.

use proptest::prelude::*;
use rtd_can::CanFrame;
use rtd_can::bus::BusErrorEvent;
use rtd_can::bus::udp::wire::{
    self, EncodeDatagramError, ForeignFrame, Header, MalformedDatagram, Record, Records, Summary,
};

fn frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::new(id, data).unwrap()
}

fn records(datagram: &[u8]) -> Result<(Summary, Vec<Record>), MalformedDatagram> {
    Records::new(datagram).map(|(s, r)| (s, r.collect()))
}

/// SYNC, a full 8-byte frame at the top id and an empty frame at id 0, sequence number 0x2A.
const GOLDEN_THREE: [u8; 5 + 7 + 13 + 5] = [
    0x02, 0x00, 0x2A, 0x00, 0x03, // version 2, DATA, seq 42, count 3
    0x00, 0x00, 0x00, 0x80, 0x02, 0x2A, 0x64, // 0x080, len 2
    0x00, 0x00, 0x07, 0xFF, 0x08, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88, // 0x7FF, len 8
    0x00, 0x00, 0x00, 0x00, 0x00, // 0x000, len 0
];

fn golden_three_frames() -> [CanFrame; 3] {
    [
        frame(0x080, &[0x2A, 0x64]),
        frame(0x7FF, &[0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88]),
        frame(0x000, &[]),
    ]
}

#[test]
fn encoder_writes_the_golden_datagram() {
    let mut out = [0u8; 64];
    let n = wire::encode_datagram(0x2A, &golden_three_frames(), &mut out).unwrap();
    assert_eq!(&out[..n], &GOLDEN_THREE[..]);
}

#[test]
fn decoder_reads_the_golden_datagram() {
    let (summary, recs) = records(&GOLDEN_THREE).unwrap();
    assert_eq!(summary.header, Header { seq: 0x2A, count: 3 });
    assert_eq!((summary.deliverable, summary.foreign), (3, 0));
    let expected: Vec<Record> = golden_three_frames().into_iter().map(Record::Data).collect();
    assert_eq!(recs, expected);
}

#[test]
fn the_count_is_big_endian_and_an_empty_datagram_is_valid() {
    let frames = vec![frame(0x123, &[]); 0x0102];
    let mut out = vec![0u8; 5 + 5 * 0x0102];
    let n = wire::encode_datagram(255, &frames, &mut out).unwrap();
    assert_eq!(n, out.len());
    assert_eq!(&out[..5], &[2, 0, 255, 0x01, 0x02]);
    assert_eq!(&out[5..10], &[0, 0, 0x01, 0x23, 0]);
    assert_eq!(records(&out).unwrap().1.len(), 0x0102);
    // count = 0: nothing to deliver (cannelloni's parser ignores such packets silently).
    let (s, r) = records(&[2, 0, 9, 0, 0]).unwrap();
    assert_eq!((s.header, r.len()), (Header { seq: 9, count: 0 }, 0));
}

#[test]
fn foreign_and_error_records_are_decoded_and_skipped_correctly() {
    #[rustfmt::skip]
    let datagram = [
        0x02, 0x00, 0x07, 0x00, 0x06,
        // 29-bit id 0x1234 (CAN_EFF_FLAG), 2 data bytes
        0x80, 0x00, 0x12, 0x34, 0x02, 0xAA, 0xBB,
        // remote frame 0x123 requesting 8 bytes: no data section
        0x40, 0x00, 0x01, 0x23, 0x08,
        // CAN FD frame 0x124, len 3 | CANFD_FRAME, flags 0x01 (BRS), 3 data bytes
        0x00, 0x00, 0x01, 0x24, 0x83, 0x01, 0xD1, 0xD2, 0xD3,
        // error frame: CAN_ERR_FLAG | CAN_ERR_BUSOFF (0x40), CAN_ERR_DLC = 8
        0x20, 0x00, 0x00, 0x40, 0x08, 0, 0, 0, 0, 0, 0, 0, 0,
        // error frame: CAN_ERR_CRTL (0x04), data[1] = CAN_ERR_CRTL_TX_PASSIVE (0x20)
        0x20, 0x00, 0x00, 0x04, 0x08, 0, 0x20, 0, 0, 0, 0, 0, 0,
        // and a classic frame after all of them
        0x00, 0x00, 0x01, 0x81, 0x01, 0x5A,
    ];
    let (s, recs) = records(&datagram).unwrap();
    assert_eq!((s.deliverable, s.foreign), (3, 3));
    assert_eq!(
        recs,
        [
            Record::Foreign(ForeignFrame::Extended),
            Record::Foreign(ForeignFrame::Remote),
            Record::Foreign(ForeignFrame::Fd),
            Record::Error(BusErrorEvent::BusOff),
            Record::Error(BusErrorEvent::ErrorPassive),
            Record::Data(frame(0x181, &[0x5A])),
        ]
    );
}

#[test]
fn malformed_datagrams_are_typed() {
    use MalformedDatagram as M;
    let cases: [(&[u8], MalformedDatagram); 9] = [
        (&[], M::ShortHeader { len: 0 }),
        (&[2, 0, 0, 0], M::ShortHeader { len: 4 }),
        (&[1, 0, 0, 0, 0], M::WrongVersion(1)),
        (&[2, 1, 0, 0, 0], M::WrongOpCode(1)), // ACK
        // count says 2, one record present
        (
            &[2, 0, 0, 0, 2, 0, 0, 0, 0x80, 0],
            M::TruncatedRecord { index: 1 },
        ),
        // record base cut short
        (&[2, 0, 0, 0, 1, 0, 0, 0], M::TruncatedRecord { index: 0 }),
        // len 4 but 3 data bytes
        (
            &[2, 0, 0, 0, 1, 0, 0, 0, 0x80, 4, 1, 2, 3],
            M::TruncatedRecord { index: 0 },
        ),
        // classic len 9
        (
            &[2, 0, 0, 0, 1, 0, 0, 0, 0x80, 9, 0, 0, 0, 0, 0, 0, 0, 0, 0],
            M::OversizeLength {
                index: 0,
                len: 9,
                fd: false,
            },
        ),
        // one record announced, two bytes more
        (
            &[2, 0, 0, 0, 1, 0, 0, 0, 0x80, 0, 0xFF, 0xFF],
            M::CountMismatch {
                count: 1,
                trailing: 2,
            },
        ),
    ];
    for (bytes, why) in cases {
        assert_eq!(wire::validate(bytes), Err(why), "{bytes:02X?}");
    }
    // FD len 65, and a standard id with bit 11 set.
    let fd65 = [2, 0, 0, 0, 1, 0, 0, 0, 1, 0x80 | 65, 0];
    assert_eq!(
        wire::validate(&fd65),
        Err(M::OversizeLength {
            index: 0,
            len: 65,
            fd: true
        })
    );
    let wide = [2, 0, 0, 0, 1, 0, 0, 0x08, 0, 0];
    assert_eq!(
        wire::validate(&wide),
        Err(M::BadStandardId {
            index: 0,
            can_id: 0x800
        })
    );
}

#[test]
fn encoder_reports_what_does_not_fit() {
    let frames = golden_three_frames();
    let mut small = [0u8; 29];
    assert_eq!(
        wire::encode_datagram(0, &frames, &mut small),
        Err(EncodeDatagramError::BufferTooSmall {
            needed: 30,
            available: 29
        })
    );
    let many = vec![frame(1, &[]); 65_536];
    let mut big = vec![0u8; 5 + 5 * 65_536];
    assert_eq!(
        wire::encode_datagram(0, &many, &mut big),
        Err(EncodeDatagramError::TooManyFrames(65_536))
    );
}

fn any_frame() -> impl Strategy<Value = CanFrame> {
    (0u16..=0x7FF, proptest::collection::vec(any::<u8>(), 0..=8)).prop_map(|(id, d)| frame(id, &d))
}

proptest! {
    #[test]
    fn frames_round_trip_through_a_datagram(seq in any::<u8>(), frames in proptest::collection::vec(any_frame(), 0..120)) {
        let mut out = vec![0u8; 5 + 13 * frames.len()];
        let n = wire::encode_datagram(seq, &frames, &mut out).unwrap();
        prop_assert_eq!(n, 5 + frames.iter().map(wire::record_len).sum::<usize>());
        let (s, recs) = records(&out[..n]).unwrap();
        prop_assert_eq!(s.header, Header { seq, count: frames.len() as u16 });
        let expected: Vec<Record> = frames.into_iter().map(Record::Data).collect();
        prop_assert_eq!(recs, expected);
    }

    #[test]
    fn any_truncation_of_a_datagram_is_rejected(frames in proptest::collection::vec(any_frame(), 1..20), cut in any::<prop::sample::Index>()) {
        let mut out = vec![0u8; 5 + 13 * frames.len()];
        let n = wire::encode_datagram(1, &frames, &mut out).unwrap();
        let cut = cut.index(n);
        prop_assert!(wire::validate(&out[..cut]).is_err());
    }

    #[test]
    fn arbitrary_bytes_never_panic_and_valid_ones_are_consistent(tail in proptest::collection::vec(any::<u8>(), 0..200)) {
        // A valid version and op code in front, so the records are reached.
        let bytes = [&[2u8, 0][..], &tail].concat();
        if let Ok((s, recs)) = records(&bytes) {
            let recs: Vec<Record> = recs;
            prop_assert_eq!(recs.len(), usize::from(s.header.count));
            prop_assert_eq!(recs.iter().filter(|r| r.is_deliverable()).count(), usize::from(s.deliverable));
        }
    }

    #[test]
    fn a_header_with_plausible_records_decodes(seq in any::<u8>(), recs in proptest::collection::vec((any::<u32>(), 0u8..=8, any::<bool>()), 0..30)) {
        // Random can_ids with random flags; every record classic with a valid length.
        let mut bytes = vec![2, 0, seq];
        bytes.extend_from_slice(&(recs.len() as u16).to_be_bytes());
        for &(id, len, _) in &recs {
            bytes.extend_from_slice(&id.to_be_bytes());
            bytes.push(len);
            if id & wire::CAN_RTR_FLAG == 0 {
                bytes.extend(std::iter::repeat_n(0xA5, usize::from(len)));
            }
        }
        match wire::validate(&bytes) {
            Ok(s) => prop_assert_eq!(usize::from(s.header.count), recs.len()),
            Err(MalformedDatagram::BadStandardId { can_id, .. }) => {
                prop_assert!(can_id & (wire::CAN_EFF_FLAG | wire::CAN_ERR_FLAG) == 0 && can_id & 0x1FFF_F800 != 0);
            }
            Err(e) => prop_assert!(false, "unexpected {e}"),
        }
    }
}
