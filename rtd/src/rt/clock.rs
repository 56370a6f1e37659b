//! `CLOCK_MONOTONIC` reads and absolute sleeps for the RT loop.
//!
//! Times are `u64` nanoseconds on `CLOCK_MONOTONIC` (the same origin as rtd-can's `MonotonicClock` and
//! the `t_ns` fields on IPC). Sleeping is absolute (`TIMER_ABSTIME`), so a late wake-up never shifts the
//! schedule of later cycles.

use nix::errno::Errno;
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

const NANOS_PER_SEC: u64 = 1_000_000_000;

/// Nanoseconds on `CLOCK_MONOTONIC`. Never fails on Linux; a failing read (impossible for this clock
/// id) yields 0 rather than a panic.
#[must_use]
pub fn monotonic_now() -> u64 {
    match clock_gettime(ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => timespec_to_ns(ts),
        Err(_) => 0,
    }
}

/// Sleeps until `deadline_ns` on `CLOCK_MONOTONIC` (`clock_nanosleep` with `TIMER_ABSTIME`).
/// Returns at once if the deadline has passed. On `EINTR` it sleeps again to the same deadline.
///
/// # Errors
/// The errno of `clock_nanosleep` other than `EINTR` (`EINVAL` for an unrepresentable deadline).
pub fn sleep_until(deadline_ns: u64) -> Result<(), Errno> {
    let ts = ns_to_timespec(deadline_ns);
    loop {
        match clock_nanosleep(ClockId::CLOCK_MONOTONIC, ClockNanosleepFlags::TIMER_ABSTIME, &ts) {
            Ok(_) => return Ok(()),
            Err(Errno::EINTR) => {}
            Err(e) => return Err(e),
        }
    }
}

fn timespec_to_ns(ts: TimeSpec) -> u64 {
    let secs = u64::try_from(ts.tv_sec()).unwrap_or(0);
    let nanos = u64::try_from(ts.tv_nsec()).unwrap_or(0);
    secs.saturating_mul(NANOS_PER_SEC).saturating_add(nanos)
}

fn ns_to_timespec(ns: u64) -> TimeSpec {
    let secs = i64::try_from(ns / NANOS_PER_SEC).unwrap_or(i64::MAX);
    // < 1e9, always fits.
    let nanos = i64::try_from(ns % NANOS_PER_SEC).unwrap_or(0);
    TimeSpec::new(secs, nanos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timespec_round_trips() {
        for ns in [0, 1, 999_999_999, 1_000_000_000, 123_456_789_012_345] {
            assert_eq!(timespec_to_ns(ns_to_timespec(ns)), ns);
        }
    }

    #[test]
    fn sleep_until_reaches_the_deadline() {
        let deadline = monotonic_now() + 2_000_000;
        sleep_until(deadline).unwrap();
        assert!(monotonic_now() >= deadline);
    }

    #[test]
    fn sleep_until_a_past_deadline_returns() {
        sleep_until(monotonic_now().saturating_sub(1_000_000)).unwrap();
    }
}
