//! Every recorder run of the soak accounted for: what each file holds (sequence range, samples, gaps
//! inside it, clean close or not), and at each kill, how many samples fell between two files and
//! whether the timing explains them: the killed recorder lost at most its unflushed tail (its
//! `--flush-interval`), and the next file starts with the restarted recorder's subscription.
//! Reads the files with `rtd-log`'s reader; it does not run the recorder.

use std::path::PathBuf;

use rtd_log::reader::Recording;
use serde::{Deserialize, Serialize};

/// One recorder run, as the soak ran it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RecorderRun {
    /// Its file.
    pub path: PathBuf,
    /// Spawned at, ns (CLOCK_MONOTONIC).
    pub spawned_ns: u64,
    /// Killed, stopped or found exited at, ns.
    pub ended_ns: u64,
    /// `SIGKILL` (killed on schedule), `SIGINT` (stopped at the end) or how it exited by itself.
    pub ended_by: String,
}

/// What one file holds and how its run ended.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FileAccount {
    /// The file name.
    pub file: String,
    /// How the run ended.
    pub ended_by: String,
    /// Closed cleanly (footer and counts written).
    pub clean: bool,
    /// Bytes.
    pub bytes: u64,
    /// State samples.
    pub samples: u64,
    /// First and last `seq`.
    pub seq: Option<(u64, u64)>,
    /// Jumps inside the file and the samples they miss.
    pub gaps: u64,
    /// Samples missing inside the file.
    pub missing: u64,
    /// From spawning the recorder to its first recorded sample, s.
    pub start_delay_s: Option<f64>,
    /// From its last recorded sample to the kill or stop, s (the unflushed tail of a killed one).
    pub tail_lost_s: Option<f64>,
    /// Why the file could not be read, if so.
    pub error: Option<String>,
}

/// The samples between two consecutive files.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Boundary {
    /// The earlier file.
    pub after: String,
    /// Samples missing between its last and the next file's first `seq`.
    pub missing: u64,
    /// Of which the killed recorder's unflushed tail (its last sample to the kill), s.
    pub tail_s: f64,
    /// And the outage: the kill to the next file's first sample, s.
    pub outage_s: f64,
    /// The lost samples lie between the kill's tail and the restart (both within their bounds).
    pub explained: bool,
}

/// The whole account.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RecorderAccount {
    /// One entry per run, in order.
    pub files: Vec<FileAccount>,
    /// One per consecutive pair.
    pub boundaries: Vec<Boundary>,
    /// Samples in all files.
    pub samples: u64,
    /// Samples missing inside files (goal 0).
    pub missing_inside_files: u64,
    /// Samples missing at the kills (explained or not).
    pub missing_at_kills: u64,
    /// `seq` span from the first file's first to the last file's last sample.
    pub span: u64,
    /// samples + inside + at kills == span.
    pub balanced: bool,
}

/// Account for `runs`. A tail longer than `tail_bound_s` or a first sample later than
/// `start_bound_s` after the spawn makes a boundary unexplained.
pub fn account(runs: &[RecorderRun], tail_bound_s: f64, start_bound_s: f64) -> RecorderAccount {
    let mut acc = RecorderAccount::default();
    let mut prev: Option<(String, u64, u64, u64)> = None; // (file, last seq, last t, ended)
    let (mut first_seq, mut last_seq) = (None, None);
    for run in runs {
        let file = run
            .path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let info = Recording::open(&run.path).and_then(|r| r.info());
        let mut fa = FileAccount {
            file: file.clone(),
            ended_by: run.ended_by.clone(),
            clean: false,
            bytes: 0,
            samples: 0,
            seq: None,
            gaps: 0,
            missing: 0,
            start_delay_s: None,
            tail_lost_s: None,
            error: None,
        };
        match info {
            Err(e) => fa.error = Some(e.to_string()),
            Ok(info) => {
                let st = info.states;
                fa.clean = info.clean;
                fa.bytes = info.bytes;
                fa.samples = st.samples;
                fa.gaps = st.gaps;
                fa.missing = st.missing;
                fa.seq = st.first.zip(st.last());
                if let Some((t0, t1)) = info.time_range_ns {
                    fa.start_delay_s = Some(t0.saturating_sub(run.spawned_ns) as f64 * 1e-9);
                    fa.tail_lost_s = Some(run.ended_ns.saturating_sub(t1) as f64 * 1e-9);
                    if let (Some((pf, plast, pt, pend)), Some((s0, s1))) = (&prev, fa.seq) {
                        let missing = s0.saturating_sub(plast + 1);
                        let tail_s = pend.saturating_sub(*pt) as f64 * 1e-9;
                        let outage_s = t0.saturating_sub(*pend) as f64 * 1e-9;
                        let explained = missing == 0
                            || (tail_s <= tail_bound_s
                                && t0 >= *pend
                                && fa.start_delay_s.is_some_and(|d| d <= start_bound_s));
                        acc.missing_at_kills += missing;
                        acc.boundaries.push(Boundary {
                            after: pf.clone(),
                            missing,
                            tail_s,
                            outage_s,
                            explained,
                        });
                        let _ = s1;
                    }
                    if let Some((s0, s1)) = fa.seq {
                        first_seq.get_or_insert(s0);
                        last_seq = Some(s1);
                        prev = Some((file, s1, t1, run.ended_ns));
                    }
                }
            }
        }
        acc.samples += fa.samples;
        acc.missing_inside_files += fa.missing;
        acc.files.push(fa);
    }
    acc.span = match (first_seq, last_seq) {
        (Some(a), Some(b)) if b >= a => b - a + 1,
        _ => 0,
    };
    acc.balanced = acc.samples + acc.missing_inside_files + acc.missing_at_kills == acc.span;
    acc
}
