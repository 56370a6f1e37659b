//! The statistics message in a recording: its `ros2msg` schema text, CDR encoder and decoder, all derived from
//! the counter tables of `rtd_ipc_types` ([`DaemonStats::COUNTERS`], [`DaemonStats::HISTOGRAMS`],
//! [`BusCounters::FIELDS`], [`JointCanCounters::FIELDS`]), so a counter added there is in every recording, and
//! in `rtd-log info`, without an edit here.
//!
//! The decoder reads a message by the schema text the file carries ([`StatsLayout::parse`]), matching fields by
//! name: a recording made before a counter was added decodes with that counter at zero, and a newer file's
//! unknown counters are skipped, never shifted into the wrong field.
//!
//! What it does not do: the state message (see [`crate::schema`]) or choose what the daemon counts.

use std::fmt::Write as _;

use rtd_ipc_types::counters::{self, Counter};
use rtd_ipc_types::stats::HISTOGRAM_BUCKETS;
use rtd_ipc_types::{
    BusCounters, DaemonStats, HistogramField, JointCanCounters, LatencyHistogram, MAX_BUSES, MAX_JOINTS,
};

use crate::cdr::{CdrReader, CdrWriter};
use crate::schema::DecodeError;

/// Schema name of the statistics message.
pub const STATS_SCHEMA_NAME: &str = "rtd_msgs/msg/DaemonStats";

const SEPARATOR: &str = "================================================================================";
const HISTOGRAM_MSG: &str = "rtd_msgs/Histogram";
const BUS_MSG: &str = "rtd_msgs/BusCounters";
const JOINT_MSG: &str = "rtd_msgs/JointCanCounters";
/// The histogram message's fields: the exact ones of `LatencyHistogram`, three percentiles for Foxglove, the
/// buckets.
const HISTOGRAM_FIELDS: [&str; 8] = [
    "uint64 count",
    "uint64 sum_ns",
    "uint64 min_ns",
    "uint64 max_ns",
    "uint64 p50_ns",
    "uint64 p99_ns",
    "uint64 p999_ns",
    "uint64[] buckets",
];
const PERCENTILES: [f64; 3] = [0.5, 0.99, 0.999];

fn counter_lines<T>(out: &mut String, table: &[Counter<T>]) {
    for c in table {
        let _ = writeln!(out, "{:<28} # {}", format!("uint64 {}", c.name), c.doc);
    }
}

/// The statistics message's `ros2msg` schema, from the counter tables (the field order is the wire order).
#[must_use]
pub fn stats_schema() -> String {
    let mut s = String::from(
        "# A statistics snapshot of the rtd daemon (rtd_ipc_types::DaemonStats); counters are cumulative.\n",
    );
    counter_lines(&mut s, DaemonStats::COUNTERS);
    for h in DaemonStats::HISTOGRAMS {
        let _ = writeln!(s, "{:<28} # {}", format!("{HISTOGRAM_MSG} {}", h.name), h.doc);
    }
    let _ = writeln!(s, "{BUS_MSG}[] buses");
    let _ = writeln!(s, "{JOINT_MSG}[] joints");
    let _ = writeln!(s, "{SEPARATOR}\nMSG: {HISTOGRAM_MSG}");
    s.push_str(
        "# rtd_ipc_types::LatencyHistogram: bucket 0 < 256 ns, then 8 log-spaced buckets per octave up to 2^32 ns, \
         then overflow; p50/p99/p999 are upper bucket edges clamped to [min, max], 0 when empty.\n",
    );
    for f in HISTOGRAM_FIELDS {
        let _ = writeln!(s, "{f}");
    }
    let _ = writeln!(s, "{SEPARATOR}\nMSG: {BUS_MSG}");
    counter_lines(&mut s, BusCounters::FIELDS);
    let _ = writeln!(s, "{SEPARATOR}\nMSG: {JOINT_MSG}");
    counter_lines(&mut s, JointCanCounters::FIELDS);
    s
}

fn encode_histogram(w: &mut CdrWriter<'_>, h: &LatencyHistogram) {
    for v in [h.count, h.sum_ns, h.min_ns, h.max_ns] {
        w.u64(v);
    }
    for q in PERCENTILES {
        w.u64(h.percentile(q).unwrap_or(0));
    }
    w.len(h.buckets.len());
    for b in &h.buckets {
        w.u64(*b);
    }
}

/// Encode one statistics snapshot in [`stats_schema`]'s layout.
pub fn encode_stats(stats: &DaemonStats, buf: &mut Vec<u8>) {
    let mut w = CdrWriter::new(buf);
    for c in DaemonStats::COUNTERS {
        w.u64((c.get)(stats));
    }
    for h in DaemonStats::HISTOGRAMS {
        encode_histogram(&mut w, (h.get)(stats));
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

/// One top-level field of a recorded statistics message.
#[derive(Clone, Copy, Debug)]
enum Item {
    /// A `uint64`; `None` if this build has no counter of that name (skipped).
    Counter(Option<&'static Counter<DaemonStats>>),
    /// A histogram; `None` if unknown here (skipped).
    Histogram(Option<&'static HistogramField>),
    Buses,
    Joints,
}

/// How a recorded statistics message is laid out: parsed from the schema text stored with it.
#[derive(Clone, Debug)]
pub struct StatsLayout {
    items: Vec<Item>,
    bus: Vec<Option<&'static Counter<BusCounters>>>,
    joint: Vec<Option<&'static Counter<JointCanCounters>>>,
}

/// The fields of one message section: `(type, name)` per line, comments and blank lines dropped.
fn fields(section: &str) -> Vec<(usize, &str, &str)> {
    section
        .lines()
        .enumerate()
        .filter_map(|(i, line)| {
            let code = line.split('#').next().unwrap_or("").trim();
            let mut words = code.split_whitespace();
            match (words.next(), words.next()) {
                (Some(t), Some(n)) if t != "MSG:" => Some((i, t, n)),
                _ => None,
            }
        })
        .collect()
}

fn counters_of<T>(
    table: &'static [Counter<T>],
    section: &[(usize, &str, &str)],
) -> Result<Vec<Option<&'static Counter<T>>>, DecodeError> {
    section
        .iter()
        .map(|&(line, ty, name)| {
            if ty == "uint64" {
                Ok(counters::find(table, name))
            } else {
                Err(DecodeError::Schema { line })
            }
        })
        .collect()
}

impl StatsLayout {
    /// The layout this build writes.
    #[must_use]
    pub fn current() -> Self {
        // The generated schema always parses; the fallback is never taken.
        Self::parse(&stats_schema()).unwrap_or(Self {
            items: Vec::new(),
            bus: Vec::new(),
            joint: Vec::new(),
        })
    }

    /// Read a recorded `ros2msg` statistics schema (this build's or an older or newer one).
    ///
    /// # Errors
    /// [`DecodeError::Schema`] with the offending line (0-based) if the text is not one rtd-log wrote: a field
    /// type other than those [`stats_schema`] uses, or a histogram message of another shape.
    pub fn parse(schema: &str) -> Result<Self, DecodeError> {
        let (mut top, mut bus, mut joint) = (Vec::new(), Vec::new(), Vec::new());
        // Line numbers are the whole text's: a section starts on its separator's line.
        let mut base = 0;
        for (k, section) in schema.split(SEPARATOR).enumerate() {
            let f: Vec<(usize, &str, &str)> = fields(section)
                .into_iter()
                .map(|(i, t, n)| (base + i, t, n))
                .collect();
            let name = section
                .lines()
                .find_map(|l| l.trim().strip_prefix("MSG:"))
                .map(str::trim);
            match (k, name) {
                (0, _) => top = f,
                (_, Some(HISTOGRAM_MSG)) => {
                    let found: Vec<String> = f.iter().map(|(_, t, n)| format!("{t} {n}")).collect();
                    if found != HISTOGRAM_FIELDS {
                        return Err(DecodeError::Schema {
                            line: f.first().map_or(base, |x| x.0),
                        });
                    }
                }
                (_, Some(BUS_MSG)) => bus = counters_of(BusCounters::FIELDS, &f)?,
                (_, Some(JOINT_MSG)) => joint = counters_of(JointCanCounters::FIELDS, &f)?,
                _ => return Err(DecodeError::Schema { line: base }),
            }
            base += section.lines().count();
        }
        let items = top
            .iter()
            .map(|&(line, ty, name)| match ty {
                "uint64" => Ok(Item::Counter(counters::find(DaemonStats::COUNTERS, name))),
                t if t == HISTOGRAM_MSG => Ok(Item::Histogram(
                    DaemonStats::HISTOGRAMS.iter().find(|h| h.name == name),
                )),
                t if t.strip_suffix("[]") == Some(BUS_MSG) => Ok(Item::Buses),
                t if t.strip_suffix("[]") == Some(JOINT_MSG) => Ok(Item::Joints),
                _ => Err(DecodeError::Schema { line }),
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { items, bus, joint })
    }

    /// Decode one statistics message of this layout. Counters the layout lacks stay zero; histograms keep
    /// count, sum, min, max and buckets (the percentiles are derived again from them).
    ///
    /// # Errors
    /// [`DecodeError::Cdr`] for malformed bytes, or more buses, joints or buckets than this build holds.
    pub fn decode(&self, data: &[u8]) -> Result<DaemonStats, DecodeError> {
        let mut r = CdrReader::new(data)?;
        let mut s = DaemonStats::ZERO;
        for item in &self.items {
            match *item {
                Item::Counter(c) => {
                    let v = r.u64()?;
                    if let Some(c) = c {
                        (c.set)(&mut s, v);
                    }
                }
                Item::Histogram(h) => {
                    let decoded = decode_histogram(&mut r)?;
                    if let Some(h) = h {
                        *(h.get_mut)(&mut s) = decoded;
                    }
                }
                Item::Buses => {
                    let n = r.len(MAX_BUSES)?;
                    s.bus_count = u16::try_from(n).unwrap_or(0);
                    for slot in s.buses.iter_mut().take(n) {
                        read_counters(&mut r, &self.bus, slot)?;
                    }
                }
                Item::Joints => {
                    let n = r.len(MAX_JOINTS)?;
                    s.joint_count = u16::try_from(n).unwrap_or(0);
                    for slot in s.joints.iter_mut().take(n) {
                        read_counters(&mut r, &self.joint, slot)?;
                    }
                }
            }
        }
        Ok(s)
    }
}

fn read_counters<T>(
    r: &mut CdrReader<'_>,
    layout: &[Option<&'static Counter<T>>],
    into: &mut T,
) -> Result<(), DecodeError> {
    for c in layout {
        let v = r.u64()?;
        if let Some(c) = c {
            (c.set)(into, v);
        }
    }
    Ok(())
}

fn decode_histogram(r: &mut CdrReader<'_>) -> Result<LatencyHistogram, DecodeError> {
    let mut h = LatencyHistogram::EMPTY;
    (h.count, h.sum_ns, h.min_ns, h.max_ns) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
    for _ in PERCENTILES {
        r.u64()?;
    }
    let n = r.len(HISTOGRAM_BUCKETS)?;
    for b in h.buckets.iter_mut().take(n) {
        *b = r.u64()?;
    }
    Ok(h)
}

/// Decode a statistics message written by this build's [`encode_stats`].
///
/// # Errors
/// As [`StatsLayout::decode`].
pub fn decode_stats(data: &[u8]) -> Result<DaemonStats, DecodeError> {
    StatsLayout::current().decode(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every counter of every table set to a distinct value.
    fn full() -> DaemonStats {
        let mut s = DaemonStats::ZERO;
        let mut v = 0u64;
        let mut next = || {
            v += 1;
            v
        };
        for c in DaemonStats::COUNTERS {
            (c.set)(&mut s, next());
        }
        s.period.record(1_000_000);
        s.lateness.record(20_000);
        s.busy.record(9_000);
        s.busy.record(400_000);
        s.bus_count = 2;
        s.joint_count = 3;
        for b in s.buses.iter_mut().take(2) {
            for c in BusCounters::FIELDS {
                (c.set)(b, next());
            }
        }
        for j in s.joints.iter_mut().take(3) {
            for c in JointCanCounters::FIELDS {
                (c.set)(j, next());
            }
        }
        s
    }

    #[test]
    fn every_counter_round_trips() {
        let s = full();
        let mut buf = Vec::new();
        encode_stats(&s, &mut buf);
        assert_eq!(decode_stats(&buf).unwrap(), s);
        assert!(decode_stats(&buf[..buf.len() - 8]).is_err());
    }

    #[test]
    fn the_schema_names_every_counter_once_in_table_order() {
        let schema = stats_schema();
        let layout = StatsLayout::parse(&schema).unwrap();
        assert_eq!(layout.bus.len(), BusCounters::FIELDS.len());
        assert_eq!(layout.joint.len(), JointCanCounters::FIELDS.len());
        let names = |l: &[Option<&'static Counter<BusCounters>>]| -> Vec<&str> {
            l.iter().map(|c| c.map_or("?", |c| c.name)).collect()
        };
        let want: Vec<&str> = BusCounters::FIELDS.iter().map(|c| c.name).collect();
        assert_eq!(names(&layout.bus), want);
        for c in DaemonStats::COUNTERS {
            assert_eq!(
                schema.matches(&format!("uint64 {} ", c.name)).count(),
                1,
                "{}",
                c.name
            );
        }
    }

    #[test]
    fn an_older_layout_decodes_by_name_and_unknown_fields_are_skipped() {
        // A schema without `rx_unclaimed` and with a counter this build does not know, in a different order.
        let schema = stats_schema()
            .replace("uint64 rx_unclaimed", "uint64 from_a_newer_build")
            .replace("uint64 cycles ", "uint64 cycles_renamed ");
        let layout = StatsLayout::parse(&schema).unwrap();
        let s = full();
        let mut buf = Vec::new();
        encode_stats(&s, &mut buf);
        let d = layout.decode(&buf).unwrap();
        assert_eq!(d.cycles, 0, "an unknown name is skipped, not assigned");
        assert_eq!(d.buses[1].rx_unclaimed, 0);
        assert_eq!(d.buses[1].tx_full, s.buses[1].tx_full);
        assert_eq!(d.joints, s.joints);
        assert_eq!(d.commands, s.commands);
    }

    #[test]
    fn a_foreign_schema_is_refused_with_its_line() {
        let bad = stats_schema().replace("uint64 tx_full", "float64 tx_full");
        let line = bad
            .lines()
            .position(|l| l.starts_with("float64 tx_full"))
            .unwrap();
        assert_eq!(
            StatsLayout::parse(&bad).unwrap_err(),
            DecodeError::Schema { line }
        );
        assert!(StatsLayout::parse(&stats_schema().replace("uint64 p99_ns", "uint64 p95_ns")).is_err());
    }
}
