//! The samples `identify` fits: one joint's position, commanded and measured i_q at each cycle, in runs of
//! consecutive cycles (a skipped cycle or a joint that is not enabled ends a run).
//!
//! [`Series::from_recording`] reads an rtd-log MCAP file with rtd-log's reader; tests build a [`Series`]
//! from the simulated joint directly. What it does not do: resample, or join runs across gaps.

use std::path::Path;

use anyhow::Context as _;
use rtd_ipc_types::JointMode;
use rtd_log::reader::Recording;

/// Consecutive cycles, one period apart.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Run {
    /// Cycle start, s, from the recording's first sample.
    pub t_s: Vec<f64>,
    /// Joint position, rad.
    pub position_rad: Vec<f64>,
    /// The i_q command of the cycle, A.
    pub iq_command_a: Vec<f64>,
    /// The i_q the motor board reported in the cycle, A.
    pub iq_measured_a: Vec<f64>,
}

impl Run {
    /// Samples in the run.
    #[must_use]
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when the run has no sample.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Appends one cycle.
    pub fn push(&mut self, t_s: f64, position_rad: f64, iq_command_a: f64, iq_measured_a: f64) {
        self.t_s.push(t_s);
        self.position_rad.push(position_rad);
        self.iq_command_a.push(iq_command_a);
        self.iq_measured_a.push(iq_measured_a);
    }
}

/// One joint's recorded runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The joint's name.
    pub joint: String,
    /// The control period, s.
    pub period_s: f64,
    /// The gear ratio `I`.
    pub gear_ratio: f64,
    /// The runs, in time order.
    pub runs: Vec<Run>,
}

/// Runs shorter than this are dropped (they carry no acceleration information past the smoothing window).
pub const MIN_RUN: usize = 200;

impl Series {
    /// Samples in all runs.
    #[must_use]
    pub fn samples(&self) -> usize {
        self.runs.iter().map(Run::len).sum()
    }

    /// Reads joint `joint` (a name or an index) of an rtd-log recording: the samples where it is enabled.
    ///
    /// # Errors
    /// The file cannot be read or is not rtd-log's, the joint is not in it, its info has no period or gear
    /// ratio, or fewer than [`MIN_RUN`] consecutive enabled samples are in it.
    pub fn from_recording(path: &Path, joint: &str) -> anyhow::Result<Self> {
        let rec = Recording::open(path).with_context(|| format!("open {}", path.display()))?;
        let info = rec.info()?;
        let index = match joint.parse::<usize>() {
            Ok(i) if i < info.joints.len() => i,
            _ => info.joints.iter().position(|n| n == joint).with_context(|| {
                format!(
                    "{}: no joint {joint:?} (the recording has {})",
                    path.display(),
                    info.joints.join(", ")
                )
            })?,
        };
        let period_ns = info
            .period_ns()
            .with_context(|| format!("{}: no period_ns in the recording's info", path.display()))?;
        let gear_ratio: f64 = info
            .info
            .get(&format!("joint.{index}.gear_ratio"))
            .and_then(|v| v.parse().ok())
            .with_context(|| {
                format!(
                    "{}: no joint.{index}.gear_ratio in the recording's info",
                    path.display()
                )
            })?;
        let mut runs = Vec::new();
        let mut run = Run::default();
        let mut last: Option<u64> = None;
        let mut t0: Option<u64> = None;
        rec.for_each_state(|s| {
            let Some(j) = s.joints.get(index) else {
                return Ok(());
            };
            let st = &j.state;
            let consecutive = last.is_some_and(|l| s.seq == l + 1);
            last = Some(s.seq);
            if !consecutive || st.mode() != Ok(JointMode::Enabled) {
                if run.len() >= MIN_RUN {
                    runs.push(std::mem::take(&mut run));
                }
                run = Run::default();
                if st.mode() != Ok(JointMode::Enabled) {
                    return Ok(());
                }
            }
            let t0 = *t0.get_or_insert(s.t_ns);
            run.push(
                s.t_ns.saturating_sub(t0) as f64 * 1e-9,
                st.position_rad,
                st.iq_command_a,
                st.iq_measured_a,
            );
            Ok(())
        })?;
        if run.len() >= MIN_RUN {
            runs.push(run);
        }
        anyhow::ensure!(
            !runs.is_empty(),
            "{}: joint {:?} has no run of {MIN_RUN} consecutive enabled cycles",
            path.display(),
            info.joints.get(index).map_or("?", String::as_str)
        );
        Ok(Self {
            joint: info.joints.get(index).cloned().unwrap_or_default(),
            period_s: period_ns as f64 * 1e-9,
            gear_ratio,
            runs,
        })
    }
}
