//! Daemon statistics ([`crate::service::STATS`], a few Hz) and the fixed-bucket [`LatencyHistogram`].
//!
//! The histogram is written by the RT thread every cycle, so [`LatencyHistogram::record`] is a few
//! integer operations on a fixed array: no allocation, no floating point, no branches that depend on
//! history. All counters and histograms in [`DaemonStats`] are cumulative since the daemon started;
//! tools take differences between snapshots for rates.
//!
//! The counter records and the loop counters are each listed once ([`BusCounters::FIELDS`],
//! [`JointCanCounters::FIELDS`], [`DaemonStats::COUNTERS`], [`DaemonStats::HISTOGRAMS`]); the tools' views
//! derive from these lists (see [`crate::counters`]).

use iceoryx2::prelude::ZeroCopySend;

use crate::counters::Counter;
use crate::{MAX_BUSES, MAX_JOINTS, counter, counter_record};

/// Values below `2^MIN_EXP` ns share bucket 0.
const MIN_EXP: u32 = 8;
/// Values at or above `2^MAX_EXP` ns (≈ 4.3 s) share the last bucket.
const MAX_EXP: u32 = 32;
/// log2 of the sub-buckets per octave (8 sub-buckets: ≤ 12.5 % relative bucket width).
const SUB_BITS: u32 = 3;
const SUBS: usize = 1 << SUB_BITS;

/// Number of buckets of a [`LatencyHistogram`]: one underflow (< 256 ns), 8 per octave from 256 ns to
/// 2^32 ns, one overflow.
pub const HISTOGRAM_BUCKETS: usize = 2 + (MAX_EXP - MIN_EXP) as usize * SUBS;

/// Log-spaced histogram of durations in ns, 256 ns .. 4.3 s with ≤ 12.5 % bucket width, plus exact
/// count, sum, min and max.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
#[type_name("rtd.LatencyHistogram.v1")]
#[repr(C)]
pub struct LatencyHistogram {
    /// Samples recorded.
    pub count: u64,
    /// Sum of all samples, ns (saturating).
    pub sum_ns: u64,
    /// Smallest sample, ns (`u64::MAX` when empty).
    pub min_ns: u64,
    /// Largest sample, ns (0 when empty).
    pub max_ns: u64,
    /// Sample counts per bucket; bucket `i` covers `bucket_bounds_ns(i)`.
    pub buckets: [u64; HISTOGRAM_BUCKETS],
}

const _: () = assert!(HISTOGRAM_BUCKETS == 194);
const _: () = assert!(core::mem::size_of::<LatencyHistogram>() == 32 + 8 * HISTOGRAM_BUCKETS);

impl LatencyHistogram {
    /// No samples.
    pub const EMPTY: Self = Self {
        count: 0,
        sum_ns: 0,
        min_ns: u64::MAX,
        max_ns: 0,
        buckets: [0; HISTOGRAM_BUCKETS],
    };

    /// The bucket a value falls in.
    pub const fn bucket_index(value_ns: u64) -> usize {
        if value_ns < (1 << MIN_EXP) {
            return 0;
        }
        let exp = 63 - value_ns.leading_zeros();
        if exp >= MAX_EXP {
            return HISTOGRAM_BUCKETS - 1;
        }
        let sub = ((value_ns >> (exp - SUB_BITS)) as usize) & (SUBS - 1);
        1 + (exp - MIN_EXP) as usize * SUBS + sub
    }

    /// `[lower, upper)` of bucket `index` in ns; the last bucket's upper bound is `u64::MAX`.
    /// Indices past the last bucket give the last bucket's bounds.
    pub const fn bucket_bounds_ns(index: usize) -> (u64, u64) {
        const fn lower(i: usize) -> u64 {
            if i == 0 {
                0
            } else if i >= HISTOGRAM_BUCKETS - 1 {
                1 << MAX_EXP
            } else {
                let octave = ((i - 1) / SUBS) as u32;
                let sub = ((i - 1) % SUBS) as u64;
                (SUBS as u64 + sub) << (MIN_EXP + octave - SUB_BITS)
            }
        }
        if index >= HISTOGRAM_BUCKETS - 1 {
            (1 << MAX_EXP, u64::MAX)
        } else {
            (lower(index), lower(index + 1))
        }
    }

    /// Add one sample. Constant time, no allocation (safe to call in the RT cycle).
    pub fn record(&mut self, value_ns: u64) {
        self.count = self.count.saturating_add(1);
        self.sum_ns = self.sum_ns.saturating_add(value_ns);
        self.min_ns = self.min_ns.min(value_ns);
        self.max_ns = self.max_ns.max(value_ns);
        if let Some(b) = self.buckets.get_mut(Self::bucket_index(value_ns)) {
            *b = b.saturating_add(1);
        }
    }

    /// Add all of `other`'s samples.
    pub fn merge(&mut self, other: &Self) {
        self.count = self.count.saturating_add(other.count);
        self.sum_ns = self.sum_ns.saturating_add(other.sum_ns);
        self.min_ns = self.min_ns.min(other.min_ns);
        self.max_ns = self.max_ns.max(other.max_ns);
        for (a, b) in self.buckets.iter_mut().zip(other.buckets.iter()) {
            *a = a.saturating_add(*b);
        }
    }

    /// Forget all samples.
    pub fn reset(&mut self) {
        *self = Self::EMPTY;
    }

    /// True if nothing was recorded.
    pub const fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Mean, ns; `None` when empty.
    pub fn mean_ns(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum_ns as f64 / self.count as f64)
    }

    /// The `q`-quantile (`q` in `0.0..=1.0`, e.g. 0.99), ns: the upper edge of the bucket holding that
    /// rank, clamped to the exact `[min, max]`, so it over-estimates by less than one bucket width
    /// (12.5 %). `q = 0` gives the minimum and `q = 1` the maximum exactly. `None` when empty or `q`
    /// is outside `0..=1` (NaN included).
    pub fn percentile(&self, q: f64) -> Option<u64> {
        if self.count == 0 || !(0.0..=1.0).contains(&q) {
            return None;
        }
        if q == 0.0 {
            return Some(self.min_ns);
        }
        // rank in 1..=count; the float product is exact enough for counts below 2^52.
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0u64;
        for (i, &n) in self.buckets.iter().enumerate() {
            seen = seen.saturating_add(n);
            if seen >= rank {
                let upper_inclusive = Self::bucket_bounds_ns(i).1.saturating_sub(1);
                return Some(upper_inclusive.clamp(self.min_ns, self.max_ns));
            }
        }
        Some(self.max_ns)
    }
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::EMPTY
    }
}

counter_record! {
    /// CAN counters of one bus, cumulative since start.
    /// The `udp_*` counters are the CAN-over-UDP transport's (`rtd_can::bus::udp::UdpStats`), zero on other
    /// transports.
    BusCounters, "rtd.BusCounters.v2" {
        rx_frames: "rx", "Data frames received.", always;
        tx_frames: "tx", "Frames sent.", always;
        error_frames: "error frames", "Error frames received (any kind).", always;
        bus_off_events: "bus-off", "Transitions into bus-off.", always;
        error_passive_events: "error-passive", "Transitions into error-passive.", always;
        tx_full: "tx full", "Sends refused because the transmit queue was full.", always;
        rx_unclaimed: "unclaimed", "Received frames that no configured joint claims (foreign ids, undecodable).", always;
        udp_malformed: "udp malformed", "CAN over UDP: malformed datagrams received and ignored.", when_nonzero;
        udp_lost: "udp lost", "CAN over UDP: datagrams missing by sequence number (skipped, not arrived late).", when_nonzero;
        udp_late: "udp late", "CAN over UDP: datagrams that arrived after later ones (reordered).", when_nonzero;
        udp_duplicates: "udp duplicates", "CAN over UDP: datagrams received twice (dropped).", when_nonzero;
        udp_resyncs: "udp resyncs", "CAN over UDP: restarts of the peer detected by its sequence numbers.", when_nonzero;
        udp_skipped_frames: "udp skipped frames", "CAN over UDP: extended, remote and CAN FD frames received and skipped.", when_nonzero;
        udp_tx_dropped: "udp tx dropped", "CAN over UDP: datagrams dropped on a send error other than a full queue.", when_nonzero;
    }
}

counter_record! {
    /// Counters of one joint, cumulative since start: its two boards' CAN traffic, and its setpoint stream.
    JointCanCounters, "rtd.JointCanCounters.v2" {
        rx_frames: "rx", "Valid frames received from the joint's boards.", always;
        tx_frames: "tx", "Command frames sent to the joint's motor board.", always;
        missed: "missed", "Expected frames that did not arrive in their cycle.", always;
        late: "late", "Frames that arrived after their cycle's deadline.", always;
        crc_errors: "crc errors", "Frames with a bad CRC.", always;
        counter_errors: "counter errors", "Frames whose rolling counter skipped or repeated.", always;
        setpoints_applied: "setpoints", "Streamed setpoints applied (setpoint service and stream commands).", when_nonzero;
        setpoints_late: "setpoints late", "Streamed setpoints applied more than one cycle after the state they answer.", when_nonzero;
        setpoints_superseded: "setpoints passed over", "Streamed setpoints never applied: a newer one came in the same cycle.", when_nonzero;
        setpoints_refused: "setpoints refused", "Streamed setpoints refused: from a client that does not hold the stream, another schema, or not finite.", when_nonzero;
    }
}

/// One of the [`DaemonStats`] histograms, by name (the key in every view) and accessor.
#[derive(Clone, Copy, Debug)]
pub struct HistogramField {
    /// The field's name.
    pub name: &'static str,
    /// Its meaning in one line.
    pub doc: &'static str,
    /// Reads it.
    pub get: fn(&DaemonStats) -> &LatencyHistogram,
    /// Writes it.
    pub get_mut: fn(&mut DaemonStats) -> &mut LatencyHistogram,
}

/// Snapshot of the daemon's statistics, published a few times a second.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
#[type_name("rtd.DaemonStats.v3")]
#[repr(C)]
pub struct DaemonStats {
    /// Snapshot counter, +1 per snapshot.
    pub seq: u64,
    /// Time of the snapshot, ns on CLOCK_MONOTONIC.
    pub t_ns: u64,
    /// Control cycles executed.
    pub cycles: u64,
    /// Cycles that overran their period.
    pub overruns: u64,
    /// Whole periods skipped after overruns.
    pub skipped_periods: u64,
    /// State samples dropped because the ring to the publisher thread was full.
    pub state_drops: u64,
    /// Commands handled by the RT thread.
    pub commands: u64,
    /// Stop events (the stop service) handled by the RT thread.
    pub stop_events: u64,
    /// Calls into the system allocator made on the RT thread after its setup (past its pool): should stay 0.
    pub rt_heap_allocations: u64,
    /// Most blocks of the RT thread's allocation pool in use at once.
    pub rt_pool_high_water: u64,
    /// Valid entries of `joints`.
    pub joint_count: u16,
    /// Valid entries of `buses`.
    pub bus_count: u16,
    /// Must be zero.
    pub reserved: [u8; 4],
    /// Time between consecutive wake-ups, ns (the realised period).
    pub period: LatencyHistogram,
    /// Wake-up lateness after the deadline, ns.
    pub lateness: LatencyHistogram,
    /// Busy time from wake-up to the end of the cycle's work, ns.
    pub busy: LatencyHistogram,
    /// Per-bus counters; `buses[..bus_count]` are meaningful.
    pub buses: [BusCounters; MAX_BUSES],
    /// Per-joint counters; `joints[..joint_count]` are meaningful.
    pub joints: [JointCanCounters; MAX_JOINTS],
}

const _: () = assert!(
    core::mem::size_of::<DaemonStats>()
        == 8 * DaemonStats::COUNTERS.len()
            + 8
            + DaemonStats::HISTOGRAMS.len() * core::mem::size_of::<LatencyHistogram>()
            + core::mem::size_of::<BusCounters>() * MAX_BUSES
            + core::mem::size_of::<JointCanCounters>() * MAX_JOINTS
);
// Every `u64` before `joint_count` is in `COUNTERS` (and `joint_count`, `bus_count`, `reserved` fill 8 bytes).
const _: () = assert!(core::mem::offset_of!(DaemonStats, joint_count) == 8 * DaemonStats::COUNTERS.len());
const _: () = assert!(
    core::mem::offset_of!(DaemonStats, buses)
        == core::mem::offset_of!(DaemonStats, period)
            + DaemonStats::HISTOGRAMS.len() * core::mem::size_of::<LatencyHistogram>()
);

impl DaemonStats {
    /// The loop counters at the head of the snapshot, in field (wire and recording) order: the one list every
    /// view (rtd-log's schema, encoder and decoder, `jog status`) derives from.
    pub const COUNTERS: &'static [Counter<Self>] = &[
        counter!(
            DaemonStats,
            seq,
            "snapshot",
            "Snapshot counter, +1 per snapshot.",
            always
        ),
        counter!(
            DaemonStats,
            t_ns,
            "t ns",
            "Time of the snapshot, ns on CLOCK_MONOTONIC.",
            always
        ),
        counter!(DaemonStats, cycles, "cycles", "Control cycles executed.", always),
        counter!(
            DaemonStats,
            overruns,
            "overruns",
            "Cycles that overran their period.",
            always
        ),
        counter!(
            DaemonStats,
            skipped_periods,
            "skipped periods",
            "Whole periods skipped after overruns.",
            always
        ),
        counter!(
            DaemonStats,
            state_drops,
            "state drops",
            "State samples dropped because the ring to the publisher thread was full.",
            always
        ),
        counter!(
            DaemonStats,
            commands,
            "commands",
            "Commands handled by the RT thread.",
            always
        ),
        counter!(
            DaemonStats,
            stop_events,
            "stop events",
            "Stop events (the stop service) handled by the RT thread.",
            always
        ),
        counter!(
            DaemonStats,
            rt_heap_allocations,
            "rt heap allocations",
            "Calls into the system allocator made on the RT thread after its setup (past its pool): should stay 0.",
            always
        ),
        counter!(
            DaemonStats,
            rt_pool_high_water,
            "rt pool high water",
            "Most blocks of the RT thread's allocation pool in use at once.",
            always
        ),
    ];

    /// The histograms, in field (wire and recording) order.
    pub const HISTOGRAMS: &'static [HistogramField] = &[
        HistogramField {
            name: "period",
            doc: "Time between consecutive wake-ups, ns (the realised period).",
            get: |s| &s.period,
            get_mut: |s| &mut s.period,
        },
        HistogramField {
            name: "lateness",
            doc: "Wake-up lateness after the deadline, ns.",
            get: |s| &s.lateness,
            get_mut: |s| &mut s.lateness,
        },
        HistogramField {
            name: "busy",
            doc: "Busy time from wake-up to the end of the cycle's work, ns.",
            get: |s| &s.busy,
            get_mut: |s| &mut s.busy,
        },
    ];

    /// Nothing counted yet.
    pub const ZERO: Self = Self {
        seq: 0,
        t_ns: 0,
        cycles: 0,
        overruns: 0,
        skipped_periods: 0,
        state_drops: 0,
        commands: 0,
        stop_events: 0,
        rt_heap_allocations: 0,
        rt_pool_high_water: 0,
        joint_count: 0,
        bus_count: 0,
        reserved: [0; 4],
        period: LatencyHistogram::EMPTY,
        lateness: LatencyHistogram::EMPTY,
        busy: LatencyHistogram::EMPTY,
        buses: [BusCounters::ZERO; MAX_BUSES],
        joints: [JointCanCounters::ZERO; MAX_JOINTS],
    };

    /// The valid bus counters (count clamped to capacity).
    pub fn buses(&self) -> &[BusCounters] {
        let n = usize::from(self.bus_count).min(MAX_BUSES);
        self.buses.get(..n).unwrap_or(&[])
    }

    /// The valid joint counters (count clamped to capacity).
    pub fn joints(&self) -> &[JointCanCounters] {
        let n = usize::from(self.joint_count).min(MAX_JOINTS);
        self.joints.get(..n).unwrap_or(&[])
    }
}

impl Default for DaemonStats {
    fn default() -> Self {
        Self::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each entry reads and writes its own field: set one, every other reads zero; names are unique.
    fn check_table<T: Copy + Default + PartialEq + core::fmt::Debug>(table: &[Counter<T>]) {
        for (i, c) in table.iter().enumerate() {
            let mut r = T::default();
            (c.set)(&mut r, 7);
            assert_ne!(r, T::default(), "{} writes nothing", c.name);
            for (k, other) in table.iter().enumerate() {
                assert_eq!(
                    (other.get)(&r),
                    if k == i { 7 } else { 0 },
                    "{} vs {}",
                    c.name,
                    other.name
                );
                assert!(k == i || other.name != c.name, "{} twice", c.name);
            }
        }
    }

    #[test]
    fn every_counter_table_entry_is_its_own_field() {
        check_table(BusCounters::FIELDS);
        check_table(JointCanCounters::FIELDS);
        check_table(DaemonStats::COUNTERS);
        let mut s = DaemonStats::ZERO;
        for (i, h) in DaemonStats::HISTOGRAMS.iter().enumerate() {
            (h.get_mut)(&mut s).record(1000 + i as u64);
        }
        assert_eq!(
            (s.period.min_ns, s.lateness.min_ns, s.busy.min_ns),
            (1000, 1001, 1002)
        );
    }

    #[test]
    fn buckets_tile_the_range_without_gaps() {
        assert_eq!(LatencyHistogram::bucket_bounds_ns(0), (0, 256));
        for i in 0..HISTOGRAM_BUCKETS - 1 {
            let (lo, hi) = LatencyHistogram::bucket_bounds_ns(i);
            assert!(lo < hi);
            assert_eq!(
                hi,
                LatencyHistogram::bucket_bounds_ns(i + 1).0,
                "gap after bucket {i}"
            );
            assert_eq!(LatencyHistogram::bucket_index(lo), i);
            assert_eq!(LatencyHistogram::bucket_index(hi - 1), i);
            if i > 0 {
                assert!(
                    (hi - lo) as f64 / lo as f64 <= 0.125 + 1e-12,
                    "bucket {i} too wide"
                );
            }
        }
        assert_eq!(LatencyHistogram::bucket_index(u64::MAX), HISTOGRAM_BUCKETS - 1);
        assert_eq!(LatencyHistogram::bucket_index(1 << 32), HISTOGRAM_BUCKETS - 1);
    }

    #[test]
    fn percentiles_bound_the_exact_value() {
        let mut h = LatencyHistogram::EMPTY;
        assert_eq!(h.percentile(0.5), None);
        // 1..=1000 µs: exact p50 = 500 µs, p99 = 990 µs.
        for us in 1..=1000u64 {
            h.record(us * 1000);
        }
        for (q, exact) in [(0.5, 500_000u64), (0.99, 990_000), (0.999, 999_000)] {
            let p = h.percentile(q).unwrap();
            assert!(
                p >= exact && (p as f64) <= exact as f64 * 1.125,
                "q {q}: {p} vs {exact}"
            );
        }
        assert_eq!(h.percentile(0.0), Some(1000));
        assert_eq!(h.percentile(1.0), Some(1_000_000));
        assert_eq!(h.percentile(1.5), None);
        assert_eq!(h.percentile(f64::NAN), None);
        assert_eq!(h.count, 1000);
        assert_eq!(h.mean_ns(), Some(500_500.0));
    }

    #[test]
    fn merge_equals_recording_everything_once() {
        let (mut a, mut b, mut all) = (
            LatencyHistogram::EMPTY,
            LatencyHistogram::EMPTY,
            LatencyHistogram::EMPTY,
        );
        for v in [10u64, 300, 5_000, 1_000_000, 9_000_000_000] {
            a.record(v);
            all.record(v);
        }
        for v in [700u64, 70_000, 7_000_000] {
            b.record(v);
            all.record(v);
        }
        a.merge(&b);
        assert_eq!(a, all);
        a.reset();
        assert!(a.is_empty());
    }
}
