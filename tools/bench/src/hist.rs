//! Exact latency statistics over a run's samples.
//!
//! A run keeps every sample (preallocated before the timed region, so recording is a store), and
//! [`Summary::from_samples`] sorts them once afterwards: the percentiles are exact order statistics, not
//! bucket estimates. `rtd_ipc_types::LatencyHistogram` (log buckets, built for the daemon's RT path) is not
//! used here because a benchmark can afford the memory and wants exact p99.9 values; [`Summary::buckets`]
//! gives a coarse log histogram for the report and the plots.
//!
//! Nothing here measures time; it only does the arithmetic.

use serde::Serialize;

/// A sample buffer with a fixed capacity, filled without reallocating.
#[derive(Clone, Debug)]
pub struct Samples {
    values: Vec<u64>,
}

impl Samples {
    /// A buffer for up to `capacity` samples (allocated now, never grown).
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            values: Vec::with_capacity(capacity),
        }
    }

    /// Records `value_ns` if there is room; returns whether it was kept.
    pub fn push(&mut self, value_ns: u64) -> bool {
        if self.values.len() < self.values.capacity() {
            self.values.push(value_ns);
            true
        } else {
            false
        }
    }

    /// Samples recorded.
    #[must_use]
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether no sample was recorded.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Appends every sample of `other` (growing this buffer if needed; not for a timed region).
    pub fn extend(&mut self, other: &Samples) {
        self.values.extend_from_slice(&other.values);
    }

    /// The recorded samples, in recording order.
    #[must_use]
    pub fn as_slice(&self) -> &[u64] {
        &self.values
    }
}

/// Order statistics of one run, all in ns.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Samples.
    pub count: u64,
    /// Smallest, ns.
    pub min_ns: u64,
    /// Mean, ns.
    pub mean_ns: f64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 90th percentile, ns.
    pub p90_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// Largest, ns.
    pub max_ns: u64,
    /// Log histogram: `(upper bound ns, count)` per power-of-two bucket from the smallest to the largest
    /// non-empty one; bucket `k` holds values in `[2^(k-1), 2^k)` (the first also holds 0).
    pub buckets: Vec<(u64, u64)>,
}

impl Summary {
    /// Exact statistics of `samples` (nearest-rank percentiles: the smallest value with at least `p` % of
    /// the samples at or below it). An empty input gives all zeros.
    #[must_use]
    pub fn from_samples(samples: &[u64]) -> Self {
        let mut v = samples.to_vec();
        v.sort_unstable();
        let count = v.len() as u64;
        let sum: u128 = v.iter().map(|&x| u128::from(x)).sum();
        let mean_ns = if v.is_empty() {
            0.0
        } else {
            sum as f64 / v.len() as f64
        };
        Self {
            count,
            min_ns: v.first().copied().unwrap_or(0),
            mean_ns,
            p50_ns: percentile_sorted(&v, 50.0),
            p90_ns: percentile_sorted(&v, 90.0),
            p99_ns: percentile_sorted(&v, 99.0),
            p999_ns: percentile_sorted(&v, 99.9),
            max_ns: v.last().copied().unwrap_or(0),
            buckets: log_buckets(&v),
        }
    }

    /// The statistic named `name` (`p50`, `p90`, `p99`, `p99.9`, `max`), ns.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<u64> {
        Some(match name {
            "p50" => self.p50_ns,
            "p90" => self.p90_ns,
            "p99" => self.p99_ns,
            "p99.9" => self.p999_ns,
            "max" => self.max_ns,
            _ => return None,
        })
    }
}

/// The percentile names every report shows, in order.
pub const PERCENTILES: [&str; 5] = ["p50", "p90", "p99", "p99.9", "max"];

/// Nearest-rank percentile `p` (0 < p ≤ 100) of sorted `v`; 0 for an empty slice.
#[must_use]
pub fn percentile_sorted(v: &[u64], p: f64) -> u64 {
    if v.is_empty() {
        return 0;
    }
    let n = v.len();
    // rank = ceil(p/100 · n), 1-based, clamped to 1..=n; the epsilon keeps 99.9 % of 1000 at 999 despite
    // 99.9 not being exact in binary.
    let rank = (p * n as f64 / 100.0 - 1e-9).ceil() as usize;
    let idx = rank.clamp(1, n) - 1;
    v.get(idx).copied().unwrap_or(0)
}

fn log_buckets(sorted: &[u64]) -> Vec<(u64, u64)> {
    let bucket = |x: u64| 64 - x.leading_zeros() as usize; // 0 -> 0, 1 -> 1, 2..3 -> 2, ...
    let (Some(&lo), Some(&hi)) = (sorted.first(), sorted.last()) else {
        return Vec::new();
    };
    let (b0, b1) = (bucket(lo), bucket(hi));
    let mut out: Vec<(u64, u64)> = (b0..=b1)
        .map(|b| (1u64.checked_shl(b as u32).unwrap_or(u64::MAX), 0))
        .collect();
    for &x in sorted {
        if let Some(slot) = out.get_mut(bucket(x) - b0) {
            slot.1 += 1;
        }
    }
    out
}

/// Ratios `ours / baseline` per percentile (`None` where the baseline is 0).
#[must_use]
pub fn ratios(ours: &Summary, baseline: &Summary) -> Vec<(&'static str, Option<f64>)> {
    PERCENTILES
        .iter()
        .map(|&p| {
            let a = ours.get(p).unwrap_or(0) as f64;
            let b = baseline.get(p).unwrap_or(0) as f64;
            (p, (b > 0.0).then(|| a / b))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles_of_1_to_1000() {
        let v: Vec<u64> = (1..=1000).rev().collect();
        let s = Summary::from_samples(&v);
        assert_eq!(s.count, 1000);
        assert_eq!((s.min_ns, s.max_ns), (1, 1000));
        assert_eq!(s.p50_ns, 500);
        assert_eq!(s.p90_ns, 900);
        assert_eq!(s.p99_ns, 990);
        assert_eq!(s.p999_ns, 999);
        assert!((s.mean_ns - 500.5).abs() < 1e-9);
    }

    #[test]
    fn a_single_outlier_shows_only_in_the_tail() {
        let mut v = vec![10u64; 999];
        v.push(1_000_000);
        let s = Summary::from_samples(&v);
        assert_eq!((s.p50_ns, s.p99_ns, s.p999_ns), (10, 10, 10));
        assert_eq!(s.max_ns, 1_000_000);
        v.push(1_000_000);
        assert_eq!(Summary::from_samples(&v).p999_ns, 1_000_000);
    }

    #[test]
    fn empty_input_is_all_zero() {
        let s = Summary::from_samples(&[]);
        assert_eq!((s.count, s.p50_ns, s.max_ns), (0, 0, 0));
        assert!(s.buckets.is_empty());
    }

    #[test]
    fn buckets_count_every_sample_in_its_power_of_two() {
        let s = Summary::from_samples(&[0, 1, 2, 3, 4, 1000]);
        let total: u64 = s.buckets.iter().map(|b| b.1).sum();
        assert_eq!(total, 6);
        assert_eq!(s.buckets.first(), Some(&(1, 1))); // 0 in [0, 1)
        assert_eq!(s.buckets.get(1), Some(&(2, 1))); // 1 in [1, 2)
        assert_eq!(s.buckets.get(2), Some(&(4, 2))); // 2, 3 in [2, 4)
        assert_eq!(s.buckets.last(), Some(&(1024, 1)));
    }

    #[test]
    fn ratios_divide_percentile_by_percentile() {
        let a = Summary::from_samples(&[20; 10]);
        let b = Summary::from_samples(&[10; 10]);
        let r = ratios(&a, &b);
        assert_eq!(r.len(), 5);
        assert!(r.iter().all(|(_, x)| (x.unwrap() - 2.0).abs() < 1e-12));
        let zero = Summary::from_samples(&[0; 3]);
        assert!(ratios(&a, &zero).iter().all(|(_, x)| x.is_none()));
    }

    #[test]
    fn a_full_buffer_refuses_more() {
        let mut s = Samples::with_capacity(2);
        assert!(s.push(1) && s.push(2));
        assert!(!s.push(3));
        assert_eq!(s.as_slice(), &[1, 2]);
    }
}
