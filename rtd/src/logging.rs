//! The RT log ring: the RT thread pushes fixed-size [`LogRecord`]s, a non-RT thread formats them with
//! `tracing`.
//!
//! The control cycle may not format, allocate or take a lock, so it never calls `tracing` itself.
//! [`RtLog::push`] is a wait-free SPSC push into a ring preallocated at startup (ringbuf 0.6); when the
//! ring is full the record is dropped and counted, never waited for. [`LogDrain`] pops records and emits
//! one `tracing` event each; a [`LogCode::Dropped`] event reports losses. Codes and argument meanings
//! are defined once here, next to the text they turn into.

use core::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use ringbuf::traits::{Consumer, Producer, Split};
use ringbuf::{HeapCons, HeapProd, HeapRb};

/// What happened; each code documents the meaning of `args`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum LogCode {
    /// The cycle overran: `[cycle, periods skipped, wake-up lateness ns, busy ns]`.
    Overrun,
    /// A joint latched a fault: `[cycle, joint index, fault bits (rtd-ipc-types FaultBits), overruns of the
    /// loop within the overrun window when the first of them latched]`.
    FaultLatched,
    /// A joint changed mode: `[cycle, joint index, old mode, new mode]` (rtd-ipc-types JointMode as u8).
    ModeChanged,
    /// A command was rejected: `[cycle, joint index, command kind, reject reason]` (rtd-ipc-types codes).
    CommandRejected,
    /// The state ring towards IPC was full and samples were dropped: `[cycle, dropped in total, 0, 0]`.
    StateDropped,
    /// A joint's homing changed and was handed to the state-file writer: `[cycle, joint index, turns, 0]`.
    HomingChanged,
    /// A joint's stored homing was discarded because the live motor angle disagrees with the stored one:
    /// `[cycle, joint index, difference in resolver counts, tolerance in counts]`.
    HomingDiscarded,
    /// A joint's stored homing was discarded because it would put the joint outside its soft limits:
    /// `[cycle, joint index, the position it gives, µrad (saturated), 0]`.
    HomingOutsideLimits,
    /// `clock_nanosleep` failed: `[cycle, errno, 0, 0]`.
    SleepFailed,
    /// Records were lost because this ring was full: `[records dropped since the last report, 0, 0, 0]`
    /// (emitted by the drain, never pushed).
    Dropped,
}

/// One fixed-size log record: no heap, no strings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogRecord {
    /// What happened.
    pub code: LogCode,
    /// Its values, as documented on the code.
    pub args: [i64; 4],
}

impl fmt::Display for LogRecord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [a, b, c, d] = self.args;
        match self.code {
            LogCode::Overrun => write!(
                f,
                "cycle {a}: overrun, {b} period(s) skipped (late {c} ns, busy {d} ns)"
            ),
            LogCode::FaultLatched if d > 0 => write!(
                f,
                "cycle {a}: joint {b} latched fault bits {c:#x} ({d} loop overrun(s) within the window before)"
            ),
            LogCode::FaultLatched => write!(f, "cycle {a}: joint {b} latched fault bits {c:#x}"),
            LogCode::ModeChanged => write!(f, "cycle {a}: joint {b} mode {c} -> {d}"),
            LogCode::CommandRejected => {
                write!(f, "cycle {a}: joint {b} command kind {c} rejected (reason {d})")
            }
            LogCode::StateDropped => write!(f, "cycle {a}: state ring full, {b} sample(s) dropped in total"),
            LogCode::HomingChanged => write!(f, "cycle {a}: joint {b} homing changed (turns {c}), saving"),
            LogCode::HomingDiscarded => write!(
                f,
                "cycle {a}: joint {b}: stored homing discarded: the live motor angle is {c} counts (of 65536 per \
                 motor turn) from the stored one, more than the tolerance of {d}: the motor turned while the \
                 daemon was down; the joint starts unhomed, home it again"
            ),
            LogCode::HomingOutsideLimits => write!(
                f,
                "cycle {a}: joint {b}: stored homing discarded: it puts the joint at {} rad, outside its soft \
                 limits (limits changed, or the record is stale or another joint's); the joint starts unhomed, \
                 home it again",
                c as f64 * 1e-6
            ),
            LogCode::SleepFailed => write!(f, "cycle {a}: clock_nanosleep failed with errno {b}"),
            LogCode::Dropped => write!(f, "RT log ring full: {a} record(s) lost"),
        }
    }
}

impl LogRecord {
    /// Whether the record reports a problem (logged at WARN) rather than an event (INFO).
    #[must_use]
    pub fn is_warning(&self) -> bool {
        !matches!(self.code, LogCode::ModeChanged | LogCode::HomingChanged)
    }
}

/// The RT thread's end of the ring.
pub struct RtLog {
    prod: HeapProd<LogRecord>,
    dropped: Arc<AtomicU64>,
}

impl fmt::Debug for RtLog {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RtLog")
            .field("dropped", &self.dropped.load(Ordering::Relaxed))
            .finish()
    }
}

impl RtLog {
    /// Pushes a record; if the ring is full it is dropped and counted. Wait-free, no allocation.
    pub fn push(&mut self, code: LogCode, args: [i64; 4]) -> bool {
        let ok = self.prod.try_push(LogRecord { code, args }).is_ok();
        if !ok {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }
}

/// The non-RT end of the ring.
pub struct LogDrain {
    cons: HeapCons<LogRecord>,
    dropped: Arc<AtomicU64>,
}

impl fmt::Debug for LogDrain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LogDrain").finish_non_exhaustive()
    }
}

/// Creates the ring with room for `capacity` records (at least 1), allocated now.
#[must_use]
pub fn ring(capacity: usize) -> (RtLog, LogDrain) {
    let (prod, cons) = HeapRb::<LogRecord>::new(capacity.max(1)).split();
    let dropped = Arc::new(AtomicU64::new(0));
    (
        RtLog {
            prod,
            dropped: Arc::clone(&dropped),
        },
        LogDrain { cons, dropped },
    )
}

impl LogDrain {
    /// Pops every queued record into `sink`, then a [`LogCode::Dropped`] record if any were lost since
    /// the last call. Returns the number of records passed to `sink`.
    pub fn drain_with(&mut self, mut sink: impl FnMut(&LogRecord)) -> usize {
        let mut n = 0;
        while let Some(rec) = self.cons.try_pop() {
            sink(&rec);
            n += 1;
        }
        let lost = self.dropped.swap(0, Ordering::Relaxed);
        if lost > 0 {
            sink(&LogRecord {
                code: LogCode::Dropped,
                args: [i64::try_from(lost).unwrap_or(i64::MAX), 0, 0, 0],
            });
            n += 1;
        }
        n
    }

    /// Pops every queued record and emits it with `tracing` (target `rtd::rt`).
    pub fn drain(&mut self) -> usize {
        self.drain_with(|rec| {
            if rec.is_warning() {
                tracing::warn!(target: "rtd::rt", "{rec}");
            } else {
                tracing::info!(target: "rtd::rt", "{rec}");
            }
        })
    }

    /// Runs [`LogDrain::drain`] every `interval` on a new thread until `stop` is set, then drains once more.
    ///
    /// # Errors
    /// The thread could not be spawned.
    pub fn spawn(mut self, interval: Duration, stop: Arc<AtomicBool>) -> std::io::Result<JoinHandle<()>> {
        std::thread::Builder::new()
            .name("rtd-log".into())
            .stack_size(256 * 1024)
            .spawn(move || {
                while !stop.load(Ordering::Acquire) {
                    self.drain();
                    std::thread::sleep(interval);
                }
                self.drain();
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_arrive_in_order_and_format() {
        let (mut log, mut drain) = ring(8);
        assert!(log.push(LogCode::Overrun, [7, 2, 1500, 2_100_000]));
        assert!(log.push(LogCode::ModeChanged, [8, 0, 0, 1]));
        let mut out = Vec::new();
        assert_eq!(drain.drain_with(|r| out.push(r.to_string())), 2);
        assert_eq!(
            out,
            [
                "cycle 7: overrun, 2 period(s) skipped (late 1500 ns, busy 2100000 ns)",
                "cycle 8: joint 0 mode 0 -> 1"
            ]
        );
    }

    #[test]
    fn a_full_ring_drops_and_reports_the_loss() {
        let (mut log, mut drain) = ring(2);
        assert!(log.push(LogCode::FaultLatched, [1, 0, 4, 0]));
        assert!(log.push(LogCode::FaultLatched, [2, 0, 4, 0]));
        assert!(!log.push(LogCode::FaultLatched, [3, 0, 4, 0]));
        assert!(!log.push(LogCode::FaultLatched, [4, 0, 4, 0]));
        let mut codes = Vec::new();
        drain.drain_with(|r| codes.push((r.code, r.args[0])));
        assert_eq!(
            codes,
            [
                (LogCode::FaultLatched, 1),
                (LogCode::FaultLatched, 2),
                (LogCode::Dropped, 2)
            ]
        );
        // The loss is reported once.
        assert_eq!(drain.drain_with(|_| {}), 0);
    }

    #[test]
    fn the_drain_thread_empties_the_ring_before_it_stops() {
        let (mut log, drain) = ring(16);
        let stop = Arc::new(AtomicBool::new(false));
        let handle = drain.spawn(Duration::from_millis(1), Arc::clone(&stop)).unwrap();
        for i in 0..10 {
            log.push(LogCode::HomingChanged, [i, 0, 0, 0]);
        }
        stop.store(true, Ordering::Release);
        handle.join().unwrap();
    }
}
