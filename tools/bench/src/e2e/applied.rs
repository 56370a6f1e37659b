//! Which cycle applied a streamed setpoint, read on the vehicle from shared memory.
//!
//! How the daemon applies a streamed setpoint (rtd/src/engine/cycle.rs, command.rs, motion.rs): the
//! cycle takes the sample waiting in the setpoint service, passes it through the stream's gate and puts
//! the joint's motion in `Stream` mode; the same cycle's `motion.update` makes the reference `position
//! + velocity · age`, with age 0 in the applying cycle, and the state it publishes carries that
//! reference as `setpoint_position_rad`. The peer streams velocity 0 and a new position each time, so
//! the **first** state whose `setpoint_position_rad` equals a sent position, bit for bit, is the cycle
//! that applied it; its `t_ns` (the cycle's start) is the application time. The match is exact when the
//! log saw the state just before it (no `seq` gap): otherwise an earlier cycle could have applied it
//! unseen, and the setpoint is counted `inexact` and left out.
//!
//! What it does not do: judge anything about the path the setpoint came by (it sees only the daemon's
//! shared memory). Used by `rtd-bench e2e` (the planner's setpoint path) and `rtd-bench topside`.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use anyhow::anyhow;
use rtd_ipc::{IpcConfig, Viewer};

/// The first cycle that showed each reference value of the joint.
#[derive(Debug, Default)]
pub struct AppliedLog {
    /// Position bits → (t_ns of the first cycle that showed it, whether the cycle before was seen).
    pub first: HashMap<u64, (u64, bool)>,
    /// States the log missed (seq gaps).
    pub gaps: u64,
    /// The joint's setpoint counters over the log's run (last snapshot − first).
    pub counters: SetpointCounters,
}

/// The daemon's setpoint counters of the joint (`JointCanCounters::setpoints_*`), as a difference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SetpointCounters {
    /// Applied (through the stream's gate).
    pub applied: u64,
    /// Refused (not the holder, not enabled or homed, outside the limits, ...).
    pub refused: u64,
    /// Passed over (a newer one came in the same cycle).
    pub superseded: u64,
    /// Applied more than one cycle after the state they answer.
    pub late: u64,
}

impl SetpointCounters {
    fn of(s: &rtd_ipc_types::DaemonStats, joint: u16) -> Self {
        let j = &s.joints[usize::from(joint)];
        Self {
            applied: j.setpoints_applied,
            refused: j.setpoints_refused,
            superseded: j.setpoints_superseded,
            late: j.setpoints_late,
        }
    }

    fn since(self, first: Self) -> Self {
        Self {
            applied: self.applied.wrapping_sub(first.applied),
            refused: self.refused.wrapping_sub(first.refused),
            superseded: self.superseded.wrapping_sub(first.superseded),
            late: self.late.wrapping_sub(first.late),
        }
    }
}

/// Logs the daemon's states until the returned flag is set; join the handle for the log.
///
/// # Errors
/// The viewer could not connect (in the handle's result).
pub fn start(
    config: &IpcConfig,
    joint: u16,
) -> (Arc<AtomicBool>, thread::JoinHandle<anyhow::Result<AppliedLog>>) {
    let stop = Arc::new(AtomicBool::new(false));
    let (flag, config) = (Arc::clone(&stop), config.clone());
    let handle = thread::spawn(move || {
        let viewer = Viewer::connect(&config).map_err(|e| anyhow!("applied-cycle log: {e}"))?;
        let states = viewer.subscribe_state().map_err(|e| anyhow!("{e}"))?;
        let stats = viewer.subscribe_stats().map_err(|e| anyhow!("{e}"))?;
        let (mut first, mut latest) = (None, None);
        let mut log = AppliedLog::default();
        let (mut last_seq, mut last_bits) = (None::<u64>, None::<u64>);
        while !flag.load(Ordering::Acquire) {
            let mut any = false;
            while let Some(s) = states.try_recv().map_err(|e| anyhow!("{e}"))? {
                any = true;
                let contiguous = last_seq.is_some_and(|p| s.seq == p + 1);
                if let Some(p) = last_seq {
                    log.gaps += s.seq.saturating_sub(p + 1);
                }
                last_seq = Some(s.seq);
                let Some(j) = s.joints().get(usize::from(joint)) else {
                    continue;
                };
                let bits = j.setpoint_position_rad.to_bits();
                if last_bits != Some(bits) {
                    log.first.entry(bits).or_insert((s.t_ns, contiguous));
                }
                last_bits = Some(bits);
            }
            if let Some(st) = stats.latest().map_err(|e| anyhow!("{e}"))? {
                let c = SetpointCounters::of(&st, joint);
                first.get_or_insert(c);
                latest = Some(c);
            }
            if !any {
                thread::sleep(Duration::from_micros(200));
            }
        }
        // The statistics come a few times a second: wait for one after the last setpoint.
        let until = std::time::Instant::now() + Duration::from_secs(2);
        while std::time::Instant::now() < until {
            if let Some(st) = stats.latest().map_err(|e| anyhow!("{e}"))? {
                latest = Some(SetpointCounters::of(&st, joint));
                break;
            }
            thread::sleep(Duration::from_millis(20));
        }
        if let (Some(f), Some(l)) = (first, latest) {
            log.counters = l.since(f);
        }
        Ok(log)
    });
    (stop, handle)
}

/// Setpoint latencies of `sent` ((position bits, send ns)): applying cycle's `t_ns` − send time, for those
/// matched exactly; returns (latencies, never applied, inexact).
#[must_use]
pub fn latencies(log: &AppliedLog, sent: &[(u64, u64)]) -> (Vec<u64>, u64, u64) {
    let (mut lat, mut lost, mut inexact) = (Vec::with_capacity(sent.len()), 0, 0);
    for (bits, t_send) in sent {
        match log.first.get(bits) {
            Some(&(t, true)) => lat.push(t.saturating_sub(*t_send)),
            Some(&(_, false)) => inexact += 1,
            None => lost += 1,
        }
    }
    (lat, lost, inexact)
}
