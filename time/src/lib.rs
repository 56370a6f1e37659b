//! rtd-time: monotonic time for logic code, at the bottom of the workspace (it depends on no other crate of it).
//!
//! Logic (codecs, links, the daemon engine, the simulator) never reads a clock itself: the shell reads a
//! [`Clock`] once per cycle (or per wake-up) and passes the resulting [`Nanos`] down. [`MonotonicClock`] reads
//! `CLOCK_MONOTONIC`; [`ManualClock`] is owned by a test and moved by hand, so tests never need a global
//! mock. This crate does not sleep: absolute sleeps (`clock_nanosleep`) belong to the daemon's `rt` module.
//! It used to be `rtd_time`; time is no more the CAN crate's than the engine's or the simulator's.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]
#![deny(missing_docs)]

use core::ops::{Add, AddAssign, Sub};
use core::sync::atomic::{AtomicU64, Ordering};
use core::time::Duration;

/// A point on a monotonic time line, in nanoseconds since an arbitrary origin (for [`MonotonicClock`]:
/// the kernel's `CLOCK_MONOTONIC` origin, usually boot). `u64` nanoseconds cover 584 years.
///
/// Arithmetic saturates instead of wrapping: a time never becomes "before the origin" or wraps past the end.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Nanos(pub u64);

impl Nanos {
    /// The origin of the time line.
    pub const ZERO: Nanos = Nanos(0);
    /// The largest representable time.
    pub const MAX: Nanos = Nanos(u64::MAX);

    /// `ms` milliseconds after the origin (saturating).
    #[must_use]
    pub const fn from_millis(ms: u64) -> Self {
        Nanos(ms.saturating_mul(1_000_000))
    }

    /// `us` microseconds after the origin (saturating).
    #[must_use]
    pub const fn from_micros(us: u64) -> Self {
        Nanos(us.saturating_mul(1_000))
    }

    /// `s` seconds after the origin (saturating).
    #[must_use]
    pub const fn from_secs(s: u64) -> Self {
        Nanos(s.saturating_mul(1_000_000_000))
    }

    /// The raw value in nanoseconds.
    #[must_use]
    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    /// The value in seconds as `f64` (exact up to 2^53 ns, about 104 days).
    #[must_use]
    pub fn as_secs_f64(self) -> f64 {
        // u64 -> f64 loses precision only beyond 2^53 ns; documented above.
        #[allow(clippy::cast_precision_loss)]
        let ns = self.0 as f64;
        ns * 1e-9
    }

    /// `self - earlier`, or zero if `earlier` is later than `self`.
    #[must_use]
    pub const fn saturating_sub(self, earlier: Nanos) -> Nanos {
        Nanos(self.0.saturating_sub(earlier.0))
    }

    /// `self - earlier` if `earlier <= self`, else `None`.
    #[must_use]
    pub const fn checked_sub(self, earlier: Nanos) -> Option<Nanos> {
        match self.0.checked_sub(earlier.0) {
            Some(d) => Some(Nanos(d)),
            None => None,
        }
    }

    /// `self + d` (saturating at [`Nanos::MAX`]).
    #[must_use]
    pub fn saturating_add_duration(self, d: Duration) -> Nanos {
        let add = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        Nanos(self.0.saturating_add(add))
    }

    /// This value read as a span of time.
    #[must_use]
    pub const fn as_duration(self) -> Duration {
        Duration::from_nanos(self.0)
    }
}

impl Add for Nanos {
    type Output = Nanos;
    /// Saturating addition.
    fn add(self, rhs: Nanos) -> Nanos {
        Nanos(self.0.saturating_add(rhs.0))
    }
}

impl AddAssign for Nanos {
    fn add_assign(&mut self, rhs: Nanos) {
        *self = *self + rhs;
    }
}

impl Sub for Nanos {
    type Output = Nanos;
    /// Saturating subtraction: a later minus an earlier time is the elapsed span, the reverse is zero.
    fn sub(self, rhs: Nanos) -> Nanos {
        self.saturating_sub(rhs)
    }
}

impl Add<Duration> for Nanos {
    type Output = Nanos;
    /// Saturating addition of a span.
    fn add(self, rhs: Duration) -> Nanos {
        self.saturating_add_duration(rhs)
    }
}

impl From<Duration> for Nanos {
    /// A span read as a time after the origin (saturating at [`Nanos::MAX`]).
    fn from(d: Duration) -> Self {
        Nanos::ZERO.saturating_add_duration(d)
    }
}

/// A source of monotonic time. Implementations must never go backwards.
pub trait Clock: Send + Sync {
    /// The current time.
    fn now(&self) -> Nanos;
}

/// `CLOCK_MONOTONIC`, via `clock_gettime(2)` (a vDSO call: no syscall, no allocation).
#[derive(Clone, Copy, Debug, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now(&self) -> Nanos {
        // CLOCK_MONOTONIC cannot fail on Linux with a valid clock id; if it ever did, returning the origin
        // is safer than panicking in an RT thread, and callers see time standing still (a detectable stall).
        match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
            Ok(ts) => {
                let secs = u64::try_from(ts.tv_sec()).unwrap_or(0);
                let nsec = u64::try_from(ts.tv_nsec()).unwrap_or(0);
                Nanos(secs.saturating_mul(1_000_000_000).saturating_add(nsec))
            }
            Err(_) => Nanos::ZERO,
        }
    }
}

/// A clock moved by hand, for tests and simulation. Interior `AtomicU64`, so one instance can be shared
/// through an `Arc` between the test and the code under test.
#[derive(Debug, Default)]
pub struct ManualClock {
    now_ns: AtomicU64,
}

impl ManualClock {
    /// A clock standing at `start`.
    #[must_use]
    pub const fn new(start: Nanos) -> Self {
        ManualClock {
            now_ns: AtomicU64::new(start.0),
        }
    }

    /// Move the clock to `t`. Setting an earlier time is allowed (tests of clock misuse), but then the
    /// clock is no longer monotonic: real code never does it.
    pub fn set(&self, t: Nanos) {
        self.now_ns.store(t.0, Ordering::Release);
    }

    /// Move the clock forward by `ns` nanoseconds (saturating) and return the new time.
    pub fn advance(&self, ns: u64) -> Nanos {
        let mut cur = self.now_ns.load(Ordering::Acquire);
        loop {
            let next = cur.saturating_add(ns);
            match self
                .now_ns
                .compare_exchange_weak(cur, next, Ordering::AcqRel, Ordering::Acquire)
            {
                Ok(_) => return Nanos(next),
                Err(actual) => cur = actual,
            }
        }
    }

    /// Move the clock forward by a span and return the new time.
    pub fn advance_by(&self, d: Duration) -> Nanos {
        self.advance(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Nanos {
        Nanos(self.now_ns.load(Ordering::Acquire))
    }
}

impl<C: Clock + ?Sized> Clock for std::sync::Arc<C> {
    fn now(&self) -> Nanos {
        (**self).now()
    }
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now(&self) -> Nanos {
        (**self).now()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn nanos_arithmetic_saturates() {
        assert_eq!(Nanos(5) - Nanos(7), Nanos::ZERO);
        assert_eq!(Nanos::MAX + Nanos(1), Nanos::MAX);
        assert_eq!(Nanos(10).checked_sub(Nanos(11)), None);
        assert_eq!(Nanos(10).checked_sub(Nanos(4)), Some(Nanos(6)));
        assert_eq!(Nanos::from_millis(3), Nanos(3_000_000));
        assert_eq!(Nanos::from_micros(3), Nanos(3_000));
        assert_eq!(Nanos::from_secs(u64::MAX), Nanos::MAX);
        assert_eq!(Nanos(1) + Duration::from_micros(2), Nanos(2_001));
        assert!((Nanos::from_millis(1500).as_secs_f64() - 1.5).abs() < 1e-12);
        assert_eq!(
            Nanos::from(Duration::from_millis(2)).as_duration(),
            Duration::from_millis(2)
        );
    }

    #[test]
    fn manual_clock_is_shared_through_arc() {
        let clock = Arc::new(ManualClock::new(Nanos(100)));
        let seen_by_code: Arc<dyn Clock> = clock.clone();
        assert_eq!(seen_by_code.now(), Nanos(100));
        assert_eq!(clock.advance(50), Nanos(150));
        assert_eq!(seen_by_code.now(), Nanos(150));
        clock.set(Nanos::from_secs(2));
        assert_eq!(seen_by_code.now(), Nanos(2_000_000_000));
        assert_eq!(clock.advance(u64::MAX), Nanos::MAX);
    }

    #[test]
    fn monotonic_clock_does_not_go_backwards() {
        let c = MonotonicClock;
        let mut last = c.now();
        assert!(last > Nanos::ZERO);
        for _ in 0..1000 {
            let t = c.now();
            assert!(t >= last);
            last = t;
        }
    }
}
