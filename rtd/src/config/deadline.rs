//! A time bound on loading a configuration, so that `rtd --check-config` (a unit's `ExecStartPre`) and the
//! daemon's start can never hang on a file.
//!
//! Every rule of [`super::validate`] is bounded by construction (the root finder refuses coefficient ranges
//! that would overflow, degrees and array lengths are capped) and a real file validates in milliseconds. This
//! is the belt to those braces: should a future rule loop, the caller gets [`super::ConfigError::TimedOut`]
//! and exits with the configuration error code instead of spinning at 100 % CPU. The work runs on a named
//! thread; on a time-out that thread is abandoned (the process is about to exit), never joined. Not for the
//! RT path: it spawns a thread and allocates.

use core::time::Duration;
use std::sync::mpsc;

/// How long loading and validating one configuration may take before [`within`] gives up.
pub const VALIDATION_TIME_LIMIT: Duration = Duration::from_secs(10);

/// Runs `work` on its own thread and waits at most `limit` for its result; `None` when it did not finish
/// in time (or the thread could not be started, or it panicked: both reported by the caller as "did not
/// finish").
pub(super) fn within<T: Send + 'static>(
    limit: Duration,
    work: impl FnOnce() -> T + Send + 'static,
) -> Option<T> {
    let (tx, rx) = mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("rtd-config".into())
        .spawn(move || {
            // The receiver may be gone after a time-out; nothing to do then.
            let _ = tx.send(work());
        })
        .ok()?;
    rx.recv_timeout(limit).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_that_does_not_finish_in_time_gives_none() {
        let got = within(Duration::from_millis(20), || {
            loop {
                std::thread::sleep(Duration::from_secs(1));
            }
        });
        assert_eq!(got, None::<()>);
    }

    #[test]
    fn work_that_finishes_gives_its_result() {
        assert_eq!(within(Duration::from_secs(30), || 6 * 7), Some(42));
    }

    #[test]
    fn work_that_panics_gives_none() {
        assert_eq!(
            within(Duration::from_secs(30), || -> u8 { panic!("a rule panicked") }),
            None
        );
    }
}
