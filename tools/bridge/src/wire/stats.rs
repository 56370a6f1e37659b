//! The statistics message: the daemon's [`DaemonStats`], written from its counter tables
//! ([`DaemonStats::COUNTERS`], [`DaemonStats::HISTOGRAMS`], [`BusCounters::FIELDS`],
//! [`JointCanCounters::FIELDS`]), so a counter added there travels without an edit here.
//!
//! Layout after the header: the table lengths (u16 each: counters, histograms, bus fields, joint fields; a
//! peer with other tables is refused), the loop counters (u64 each), per histogram `count, sum_ns, min_ns,
//! max_ns` (u64) and its non-zero buckets (a list of `index` u16, `count` u64), then the buses (a list, each
//! its counters) and the joints (a list, each its counters).

use rtd_ipc_types::stats::HISTOGRAM_BUCKETS;
use rtd_ipc_types::{BusCounters, DaemonStats, JointCanCounters, MAX_BUSES, MAX_JOINTS};

use super::codec::{Reader, Writer};
use super::{Kind, WireError};

/// Encode `stats` into `buf`.
pub fn encode_stats(stats: &DaemonStats, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf, Kind::Stats);
    for n in [
        DaemonStats::COUNTERS.len(),
        DaemonStats::HISTOGRAMS.len(),
        BusCounters::FIELDS.len(),
        JointCanCounters::FIELDS.len(),
    ] {
        w.len(n);
    }
    for c in DaemonStats::COUNTERS {
        w.u64((c.get)(stats));
    }
    for h in DaemonStats::HISTOGRAMS {
        let h = (h.get)(stats);
        for v in [h.count, h.sum_ns, h.min_ns, h.max_ns] {
            w.u64(v);
        }
        w.len(h.buckets.iter().filter(|b| **b != 0).count());
        for (i, b) in h.buckets.iter().enumerate().filter(|(_, b)| **b != 0) {
            w.u16(i as u16);
            w.u64(*b);
        }
    }
    w.len(stats.buses().len());
    for b in stats.buses() {
        for c in BusCounters::FIELDS {
            w.u64((c.get)(b));
        }
    }
    w.len(stats.joints().len());
    for j in stats.joints() {
        for c in JointCanCounters::FIELDS {
            w.u64((c.get)(j));
        }
    }
}

/// Decode a statistics message.
///
/// # Errors
/// [`WireError`] for anything but a complete statistics message with this build's counter tables.
pub fn decode_stats(data: &[u8]) -> Result<DaemonStats, WireError> {
    let mut r = Reader::new(data, Kind::Stats)?;
    for (n, field) in [
        (DaemonStats::COUNTERS.len(), "counter table"),
        (DaemonStats::HISTOGRAMS.len(), "histogram table"),
        (BusCounters::FIELDS.len(), "bus counter table"),
        (JointCanCounters::FIELDS.len(), "joint counter table"),
    ] {
        let got = r.u16()?;
        if usize::from(got) != n {
            return Err(WireError::Value {
                field,
                value: got.into(),
            });
        }
    }
    let mut s = DaemonStats::ZERO;
    for c in DaemonStats::COUNTERS {
        (c.set)(&mut s, r.u64()?);
    }
    for h in DaemonStats::HISTOGRAMS {
        let h = (h.get_mut)(&mut s);
        h.count = r.u64()?;
        h.sum_ns = r.u64()?;
        h.min_ns = r.u64()?;
        h.max_ns = r.u64()?;
        for _ in 0..r.len(HISTOGRAM_BUCKETS, "bucket count")? {
            let i = r.u16()?;
            let slot = h.buckets.get_mut(usize::from(i)).ok_or(WireError::Value {
                field: "bucket index",
                value: i.into(),
            })?;
            *slot = r.u64()?;
        }
    }
    let buses = r.len(MAX_BUSES, "bus_count")?;
    s.bus_count = buses as u16;
    for b in s.buses.iter_mut().take(buses) {
        for c in BusCounters::FIELDS {
            (c.set)(b, r.u64()?);
        }
    }
    let joints = r.len(MAX_JOINTS, "joint_count")?;
    s.joint_count = joints as u16;
    for j in s.joints.iter_mut().take(joints) {
        for c in JointCanCounters::FIELDS {
            (c.set)(j, r.u64()?);
        }
    }
    r.finish()?;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_round_trip_from_the_tables() {
        let mut s = DaemonStats::ZERO;
        for (i, c) in DaemonStats::COUNTERS.iter().enumerate() {
            (c.set)(&mut s, 100 + i as u64);
        }
        s.period.record(1_000_000);
        s.busy.record(30_000);
        s.busy.record(31_000);
        s.bus_count = 1;
        for (i, c) in BusCounters::FIELDS.iter().enumerate() {
            (c.set)(&mut s.buses[0], 7 + i as u64);
        }
        s.joint_count = 2;
        for (i, c) in JointCanCounters::FIELDS.iter().enumerate() {
            (c.set)(&mut s.joints[1], 9 + i as u64);
        }
        let mut buf = Vec::new();
        encode_stats(&s, &mut buf);
        assert_eq!(decode_stats(&buf), Ok(s));
        assert!(decode_stats(&buf[..buf.len() - 1]).is_err());
    }
}
