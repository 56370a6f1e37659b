//! cannelloni's UDP wire format (`rtd_can::bus::udp::wire`) and the receiver's sequence tracker.
//!
//! `udp_datagram`: a datagram is accepted or rejected whole; the error is the one its bytes call for; an
//! accepted one yields exactly `count` records whose summary adds up, and one that carries only classic
//! data frames re-encodes byte for byte (a mixed one: its data frames re-encode and decode back).
//! `udp_sequence`: any run of sequence numbers keeps the tracker's counters consistent.

use rtd_can::CanFrame;
use rtd_can::bus::udp::sequence::{Arrival, SequenceTracker, WINDOW};
use rtd_can::bus::udp::wire::{self, MalformedDatagram, Record, Records};

/// The fuzz target `udp_datagram`.
pub fn udp_datagram(data: &[u8]) {
    let validated = wire::validate(data);
    let walked = Records::new(data);
    let summary = match (validated, walked) {
        (Err(e), Err(e2)) => {
            assert_eq!(e, e2, "validate and Records::new disagree");
            check_error(data, e);
            return;
        }
        (Ok(s), Ok((s2, _))) => {
            assert_eq!(s, s2, "validate and Records::new disagree");
            s
        }
        (a, b) => panic!("validate gave {a:?} but Records::new {:?}", b.map(|(s, _)| s)),
    };
    assert_eq!(summary.header.seq, data[2], "seq is byte 2");
    assert_eq!(
        summary.header.count,
        u16::from_be_bytes([data[3], data[4]]),
        "count is bytes 3-4, big-endian"
    );
    let records: Vec<Record> = Records::new(data).expect("validated").1.collect();
    assert_eq!(records.len(), usize::from(summary.header.count), "record count");
    let deliverable = records.iter().filter(|r| r.is_deliverable()).count();
    assert_eq!(deliverable, usize::from(summary.deliverable), "deliverable count");
    assert_eq!(
        records.len() - deliverable,
        usize::from(summary.foreign),
        "foreign count"
    );
    let frames: Vec<CanFrame> = records
        .iter()
        .filter_map(|r| match r {
            Record::Data(f) => Some(*f),
            _ => None,
        })
        .collect();
    let mut out = vec![0u8; wire::HEADER_LEN + frames.len() * wire::MAX_CLASSIC_RECORD_LEN];
    let n = wire::encode_datagram(summary.header.seq, &frames, &mut out)
        .unwrap_or_else(|e| panic!("{} decoded frames do not re-encode: {e}", frames.len()));
    let again = &out[..n];
    if frames.len() == records.len() {
        assert_eq!(
            again, data,
            "a datagram of classic data frames must re-encode byte for byte"
        );
    }
    let back: Vec<Record> = Records::new(again).expect("own datagram valid").1.collect();
    let back: Vec<CanFrame> = back
        .into_iter()
        .map(|r| match r {
            Record::Data(f) => f,
            other => panic!("own datagram of data frames yields {other:?}"),
        })
        .collect();
    assert_eq!(back, frames, "re-encoded data frames decode to others");
}

/// The error names the first thing that is wrong with the bytes.
fn check_error(data: &[u8], e: MalformedDatagram) {
    match e {
        MalformedDatagram::ShortHeader { len } => {
            assert!(
                len == data.len() && len < wire::HEADER_LEN,
                "ShortHeader for {} bytes",
                data.len()
            );
        }
        MalformedDatagram::WrongVersion(v) => assert!(v == data[0] && v != wire::VERSION, "{e}"),
        MalformedDatagram::WrongOpCode(op) => {
            assert!(
                data[0] == wire::VERSION && op == data[1] && op != wire::OP_DATA,
                "{e}"
            );
        }
        MalformedDatagram::TruncatedRecord { index }
        | MalformedDatagram::OversizeLength { index, .. }
        | MalformedDatagram::BadStandardId { index, .. } => {
            let count = u16::from_be_bytes([data[3], data[4]]);
            assert!(index < count, "{e}: beyond the {count} announced records");
        }
        MalformedDatagram::CountMismatch { trailing, .. } => {
            assert!(trailing > 0 && trailing <= data.len() - wire::HEADER_LEN, "{e}");
        }
        _ => {}
    }
}

/// The fuzz target `udp_sequence`: each byte is the sequence number of one datagram.
pub fn udp_sequence(data: &[u8]) {
    let mut t = SequenceTracker::new();
    let mut arrivals = [0u64; 5];
    let mut skipped = 0u64;
    for &seq in data {
        let (before, expected_before) = (t.counters(), t.expected());
        let a = t.observe(seq);
        let after = t.counters();
        let expected_now = match a {
            Arrival::InOrder | Arrival::AfterGap { .. } | Arrival::Resync => Some(seq.wrapping_add(1)),
            Arrival::Late | Arrival::Duplicate => expected_before,
        };
        assert_eq!(
            t.expected(),
            expected_now,
            "{a:?} for {seq}: the next expected number"
        );
        if let (Arrival::Late | Arrival::Duplicate, Some(e)) = (a, expected_before) {
            let behind = e.wrapping_sub(seq).wrapping_sub(1);
            assert!(
                behind < WINDOW,
                "{a:?} for {seq}: {behind} behind, outside the window"
            );
        }
        match a {
            Arrival::InOrder => arrivals[0] += 1,
            Arrival::AfterGap { skipped: s } => {
                assert!((1..128).contains(&s), "{a:?}: skipped out of 1..=127");
                skipped += u64::from(s);
                arrivals[1] += 1;
            }
            Arrival::Late => arrivals[2] += 1,
            Arrival::Duplicate => arrivals[3] += 1,
            Arrival::Resync => arrivals[4] += 1,
        }
        assert!(
            after.gaps >= before.gaps && after.late >= before.late,
            "counters never decrease"
        );
        assert!(
            after.late <= after.gaps,
            "more late datagrams ({}) than skipped numbers ({})",
            after.late,
            after.gaps
        );
    }
    let c = t.counters();
    assert_eq!(c.gaps, skipped, "gaps = numbers skipped by forward jumps");
    assert_eq!(
        (c.late, c.duplicates, c.resyncs),
        (arrivals[2], arrivals[3], arrivals[4]),
        "counters = arrivals"
    );
    assert_eq!(c.lost(), c.gaps - c.late, "lost = gaps - late");
    assert_eq!(
        arrivals.iter().sum::<u64>(),
        data.len() as u64,
        "one arrival per datagram"
    );
}
