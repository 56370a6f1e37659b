//! `rtd-log record`: subscribe to the daemon's state and statistics and write every sample.
//!
//! Two threads, so that file I/O never delays draining the subscription:
//! ```text
//!  main thread: iceoryx2 subscriptions ──try_recv──▶ boxed samples ══ bounded queue ══▶ writer thread: CDR + MCAP
//!                           ▲                                                                │
//!                           └──────────────────── free boxes (recycled) ◀───────────────────┘
//! ```
//! The main thread polls every [`POLL`] at SCHED_FIFO [`DEFAULT_PRIORITY`] when the system allows it
//! (see `realtime` for why) and copies each sample into a recycled box (no allocation in steady
//! state); the writer encodes, appends, and flushes a chunk every `flush_interval`. The
//! subscriber's own queue (`STATE_SUBSCRIBER_MAX_BUFFER_SIZE` samples) absorbs stalls of the main
//! thread; the bounded queue ([`QUEUE`] samples) absorbs stalls of the writer (disk). If either
//! overflows, samples are lost and show up as sequence gaps, counted on what reaches the file. The
//! first sample (iceoryx2's history sample) is written only if the next one follows it directly; a
//! jump after it is the subscription starting, not a loss (as in `rtd/tests/daemon_support`).
//!
//! What it deliberately does not do: send commands, retry a daemon that went away (it ends with
//! the file closed; systemd restarts it), or manage disk space.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

use anyhow::Context;
use rtd_ipc::IpcConfig;
use rtd_ipc_types::{DaemonStats, StateSample};

use crate::gap::SequenceTracker;
use crate::source::{RemoteSource, Source};
use crate::writer::{self, FileSummary, RecordingWriter, Rotation};

/// How long the main thread sleeps when the subscriptions are empty (the subscriber's queue holds
/// 64 ms at 1 kHz, so this is polling slack, not a latency).
pub const POLL: Duration = Duration::from_millis(2);
/// Default SCHED_FIFO priority of the draining thread: above every ordinary process, far below the
/// daemon's control thread (80 in the shipped configs).
pub const DEFAULT_PRIORITY: u8 = 10;
/// Samples the queue between the threads holds (8 s at 1 kHz).
pub const QUEUE: usize = 8192;

/// What `record` does.
#[derive(Clone, Debug)]
pub struct RecordOptions {
    /// File or directory (see `RecordArgs::out`); `None` is the current directory.
    pub out: Option<PathBuf>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// When to start new files.
    pub rotation: Rotation,
    /// Chunk flush interval.
    pub flush_interval: Duration,
    /// Wait for the daemon's info this long.
    pub timeout: Duration,
    /// End when no state sample arrives for this long.
    pub idle_timeout: Duration,
    /// SCHED_FIFO priority (1..=99) of the draining thread, `None` for ordinary scheduling.
    pub priority: Option<u8>,
    /// Record from this bridge instead of the local daemon ([`crate::source`]).
    pub remote: Option<RemoteSource>,
}

/// Why recording ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// `--duration` elapsed.
    Duration,
    /// SIGINT or SIGTERM.
    Signal,
    /// No state sample for `idle_timeout` (the daemon stopped or hangs).
    DaemonSilent,
}

impl StopReason {
    /// Short name, as printed.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Duration => "duration",
            Self::Signal => "signal",
            Self::DaemonSilent => "daemon-silent",
        }
    }
}

/// What a finished recording holds.
#[derive(Clone, Debug)]
pub struct RecordReport {
    /// The files, in order.
    pub files: Vec<FileSummary>,
    /// State samples over all files and their sequence accounting (across file boundaries too).
    pub states: SequenceTracker,
    /// Statistics snapshots written.
    pub stats: u64,
    /// Total bytes of all files.
    pub bytes: u64,
    /// Wall time from the first sample to the end, s.
    pub elapsed_s: f64,
    /// The daemon's own count of samples dropped before publishing (last snapshot), if any came.
    pub daemon_state_drops: Option<u64>,
    /// Why it ended.
    pub reason: StopReason,
    /// The SCHED_FIFO priority the draining thread got, `None` if it ran at ordinary priority
    /// (not asked for, or refused: see [`RecordReport::priority_error`]).
    pub priority: Option<u8>,
    /// Why the asked-for priority was refused, if it was.
    pub priority_error: Option<String>,
}

impl RecordReport {
    /// Megabytes (10^6 bytes) written per minute of wall time.
    pub fn mb_per_min(&self) -> f64 {
        if self.elapsed_s > 0.0 {
            self.bytes as f64 / 1e6 / self.elapsed_s * 60.0
        } else {
            0.0
        }
    }
}

enum Item {
    State(Box<StateSample>),
    Stats(Box<DaemonStats>),
}

/// `YYYYMMDDTHHMMSSZ` of a UNIX time (proleptic Gregorian, UTC).
pub fn utc_stamp(unix_s: u64) -> String {
    let (days, secs) = (unix_s / 86_400, unix_s % 86_400);
    // Howard Hinnant's civil_from_days.
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

/// The first file's path for `out` (a file, an existing directory, or `None` for `.`).
pub fn output_path(out: Option<&Path>, instance: &str, now: SystemTime) -> PathBuf {
    let dir = match out {
        Some(p) if !p.is_dir() => return p.to_owned(),
        Some(p) => p.to_owned(),
        None => PathBuf::from("."),
    };
    let unix = now
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    dir.join(format!("rtd-{instance}-{}.mcap", utc_stamp(unix)))
}

/// The first sample a new subscriber gets is the history one (the latest when it subscribed); live
/// samples start when the publisher thread picks up the new connection, so a jump after it is
/// iceoryx2's late-joiner window, not a lost cycle. `Some(None)`: nothing received yet;
/// `Some(Some(s))`: holding the first sample until the second shows whether it is contiguous;
/// `None`: past the start.
type LateJoiner = Option<Option<Box<StateSample>>>;

/// The samples to forward for the received `s`, in order.
fn admit(hold: &mut LateJoiner, s: Box<StateSample>) -> [Option<Box<StateSample>>; 2] {
    match hold.take() {
        None => [Some(s), None],
        Some(None) => {
            *hold = Some(Some(s));
            [None, None]
        }
        Some(Some(first)) if s.seq == first.seq.wrapping_add(1) => [Some(first), Some(s)],
        Some(Some(_)) => [Some(s), None],
    }
}

fn writer_thread(
    mut w: RecordingWriter,
    rx: Receiver<Item>,
    free: SyncSender<Box<StateSample>>,
    flush_interval: Duration,
) -> anyhow::Result<(Vec<FileSummary>, Option<u64>)> {
    let mut last_flush = Instant::now();
    let mut drops = None;
    loop {
        let wait = flush_interval.saturating_sub(last_flush.elapsed());
        match rx.recv_timeout(wait) {
            Ok(Item::State(s)) => {
                w.write_state(&s)?;
                // The reader may have enough boxes already; then this one is freed.
                let _ = free.try_send(s);
            }
            Ok(Item::Stats(s)) => {
                drops = Some(s.state_drops);
                w.write_stats(&s)?;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if last_flush.elapsed() >= flush_interval {
            w.flush()?;
            last_flush = Instant::now();
        }
    }
    Ok((w.finish()?, drops))
}

/// Record until `opts.duration`, `stop`, or a silent daemon.
///
/// # Errors
/// No daemon ([`rtd_ipc::ClientError::NotRunning`] in the chain), no info within the timeout, a
/// file that cannot be created or written.
pub fn record(config: &IpcConfig, opts: &RecordOptions, stop: &AtomicBool) -> anyhow::Result<RecordReport> {
    // A viewer (or the bridge's watcher): the recorder takes no command slot.
    let source = Source::connect(config, opts.remote.as_ref())?;
    let info = source
        .info(opts.timeout)
        .context("waiting for the daemon's info")?;
    let path = output_path(opts.out.as_deref(), config.instance(), SystemTime::now());
    let w = RecordingWriter::create(
        &path,
        opts.rotation,
        writer::info_metadata(&info, config.instance()),
        writer::joint_names(&info),
    )
    .context("creating the recording")?;

    let (tx, rx) = mpsc::sync_channel::<Item>(QUEUE);
    let (free_tx, free_rx) = mpsc::sync_channel::<Box<StateSample>>(QUEUE);
    let flush_interval = opts.flush_interval;
    let writer: JoinHandle<anyhow::Result<(Vec<FileSummary>, Option<u64>)>> = std::thread::Builder::new()
        .name("rtd-log-writer".into())
        .spawn(move || writer_thread(w, rx, free_tx, flush_interval))
        .context("spawning the writer thread")?;

    // After spawning the writer, which keeps ordinary scheduling (threads inherit the policy).
    let (priority, priority_error) = match opts.priority.map(realtime) {
        None => (None, None),
        Some(Ok(p)) => (Some(p), None),
        Some(Err(e)) => (None, Some(e)),
    };

    let start = Instant::now();
    let mut last_sample = start;
    let mut first_sample: Option<Instant> = None;
    let mut writer_gone = false;
    let mut late_joiner: LateJoiner = Some(None);
    let reason = 'outer: loop {
        if stop.load(Ordering::SeqCst) {
            break StopReason::Signal;
        }
        let now = Instant::now();
        if opts.duration.is_some_and(|d| now.duration_since(start) >= d) {
            break StopReason::Duration;
        }
        let mut got = false;
        while let Some(s) = source.try_state()? {
            got = true;
            let mut b = free_rx.try_recv().unwrap_or_else(|_| Box::new(StateSample::ZERO));
            *b = s;
            for live in admit(&mut late_joiner, b).into_iter().flatten() {
                if tx.send(Item::State(live)).is_err() {
                    writer_gone = true;
                    break 'outer StopReason::Signal;
                }
            }
        }
        while let Some(s) = source.try_stats()? {
            match tx.try_send(Item::Stats(Box::new(s))) {
                Ok(()) | Err(TrySendError::Full(_)) => {}
                Err(TrySendError::Disconnected(_)) => {
                    writer_gone = true;
                    break 'outer StopReason::Signal;
                }
            }
        }
        if got {
            last_sample = now;
            first_sample.get_or_insert(now);
        } else {
            let silent_for = if first_sample.is_some() {
                opts.idle_timeout
            } else {
                opts.timeout.max(opts.idle_timeout)
            };
            if now.duration_since(last_sample) >= silent_for {
                break StopReason::DaemonSilent;
            }
            std::thread::sleep(POLL);
        }
    };
    drop(tx);
    let elapsed_s = first_sample.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let joined = writer
        .join()
        .map_err(|_| anyhow::anyhow!("the writer thread panicked"))?;
    let (files, daemon_state_drops) = joined?;
    if writer_gone {
        anyhow::bail!("the writer thread stopped early");
    }
    let mut total = SequenceTracker::new();
    for f in &files {
        total.extend(&f.states);
    }
    Ok(RecordReport {
        bytes: files.iter().map(|f| f.bytes).sum(),
        stats: files.iter().map(|f| f.stats).sum(),
        files,
        states: total,
        elapsed_s,
        daemon_state_drops,
        reason,
        priority,
        priority_error,
    })
}

/// Put the calling thread under SCHED_FIFO at `priority`.
///
/// Why: the subscriber's queue holds 64 ms of samples at 1 kHz, and an ordinary process on a loaded
/// machine can wait longer than that for the CPU (measured in docs/recorder.md: 1210 samples lost in
/// 60 s at load 9 on 2 CPUs, none under SCHED_FIFO 10). The thread only copies samples and sleeps.
fn realtime(priority: u8) -> Result<u8, String> {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    let value = ThreadPriority::Crossplatform(priority.try_into().map_err(|e| format!("{e:?}"))?);
    set_thread_priority_and_policy(
        thread_native_id(),
        value,
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map(|()| priority)
    .map_err(|e| format!("{e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seqs(hold: &mut LateJoiner, seq: u64) -> Vec<u64> {
        let mut s = Box::new(StateSample::ZERO);
        s.seq = seq;
        admit(hold, s).into_iter().flatten().map(|s| s.seq).collect()
    }

    #[test]
    fn the_history_sample_is_kept_only_when_contiguous() {
        let mut hold: LateJoiner = Some(None);
        assert_eq!(seqs(&mut hold, 10), Vec::<u64>::new());
        assert_eq!(seqs(&mut hold, 11), vec![10, 11]);
        assert_eq!(seqs(&mut hold, 13), vec![13]);
        let mut hold: LateJoiner = Some(None);
        assert_eq!(seqs(&mut hold, 10), Vec::<u64>::new());
        assert_eq!(seqs(&mut hold, 25), vec![25]);
        assert_eq!(seqs(&mut hold, 26), vec![26]);
    }

    #[test]
    fn utc_stamps_match_known_dates() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        assert_eq!(utc_stamp(951_782_400), "20000229T000000Z");
        // 2026-12-14 22:51:08 UTC.
        assert_eq!(utc_stamp(1_797_288_668), "20261214T225108Z");
    }

    #[test]
    fn output_path_names_a_file_in_a_directory() {
        let t = SystemTime::UNIX_EPOCH + Duration::from_secs(86_400);
        assert_eq!(
            output_path(None, "default", t),
            PathBuf::from("./rtd-default-19700102T000000Z.mcap")
        );
        let dir = std::env::temp_dir();
        assert_eq!(
            output_path(Some(&dir), "x", t),
            dir.join("rtd-x-19700102T000000Z.mcap")
        );
        assert_eq!(
            output_path(Some(Path::new("/nonexistent/a.mcap")), "x", t),
            PathBuf::from("/nonexistent/a.mcap")
        );
    }
}
