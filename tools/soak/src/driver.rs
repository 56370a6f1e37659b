//! The soak's own client, on a thread of its own: the subscriber that must see every state sample
//! (sequence gaps), the mover that keeps the joints it owns in continuous profiled moves, and the
//! operator that clears a latched fault and re-enables the joint (each fault is recorded first, with
//! the cycle it appeared in). It also keeps the first and the last statistics snapshot.
//!
//! One iceoryx2 client (one command slot and one state subscriber of the daemon's) for all three, on
//! one thread that polls every millisecond at SCHED_FIFO 10 (the recorder's default draining
//! priority), so a gap it sees is the daemon's or the machine's, not a starved subscriber's. It
//! does not start or stop processes.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::time::{Duration, Instant};

use anyhow::Context;
use rtd_ipc::{Client, ClientError, IpcConfig};
use rtd_ipc_types::{
    CommandRequest, DaemonStats, FaultBits, JointCommand, JointMode, MoveTarget, StateSample,
};
use rtd_log::gap::SequenceTracker;
use serde::{Deserialize, Serialize};

/// What the driver does.
#[derive(Clone, Debug)]
pub struct DriverConfig {
    /// The daemon's iceoryx2 configuration.
    pub ipc: IpcConfig,
    /// Joints the driver moves (the others are streamed to by the planner).
    pub move_joints: Vec<u16>,
    /// A new move every this long, alternating between `+amplitude` and `-amplitude` rad.
    pub move_every: Duration,
    /// Target of the moves, rad (absolute, after homing at 0).
    pub amplitude: f64,
    /// SCHED_FIFO priority of the thread (0: ordinary scheduling).
    pub priority: u8,
}

/// A fault as the subscriber saw it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FaultSeen {
    /// The first sample that showed it.
    pub seq: u64,
    /// Its time, ns (daemon CLOCK_MONOTONIC).
    pub t_ns: u64,
    /// Joint index.
    pub joint: u16,
    /// The latched bits.
    pub bits: u32,
    /// Their names.
    pub names: String,
}

/// A gap in the subscriber's stream.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct GapSeen {
    /// The sample after the gap.
    pub seq: u64,
    /// Samples missing before it.
    pub missing: u64,
    /// Its time, ns.
    pub t_ns: u64,
}

/// The daemon's statistics between two snapshots of one run.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct StatsDelta {
    /// Cycles executed.
    pub cycles: u64,
    /// Overruns.
    pub overruns: u64,
    /// Periods skipped.
    pub skipped_periods: u64,
    /// State samples the daemon dropped before publishing.
    pub state_drops: u64,
    /// Wake-up lateness, ns: p50, p99, p99.9, max (the max since the daemon started).
    pub lateness_ns: [u64; 4],
}

impl StatsDelta {
    /// `last − first` (cumulative counters of one daemon run).
    pub fn between(first: &DaemonStats, last: &DaemonStats) -> Self {
        let (a, b) = (&first.lateness, &last.lateness);
        let mut h = *b;
        h.count = b.count.saturating_sub(a.count);
        h.sum_ns = b.sum_ns.saturating_sub(a.sum_ns);
        for (x, y) in h.buckets.iter_mut().zip(a.buckets.iter()) {
            *x = x.saturating_sub(*y);
        }
        Self {
            cycles: last.cycles.saturating_sub(first.cycles),
            overruns: last.overruns.saturating_sub(first.overruns),
            skipped_periods: last.skipped_periods.saturating_sub(first.skipped_periods),
            state_drops: last.state_drops.saturating_sub(first.state_drops),
            lateness_ns: [0.5, 0.99, 0.999, 1.0].map(|q| h.percentile(q).unwrap_or(0)),
        }
    }
}

/// A [`SequenceTracker`]'s figures.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct Sequence {
    /// First and last `seq`.
    pub first: Option<u64>,
    /// Last `seq`.
    pub last: Option<u64>,
    /// Samples seen.
    pub samples: u64,
    /// Jumps.
    pub gaps: u64,
    /// Samples missing.
    pub missing: u64,
    /// `seq` going back (a daemon restart).
    pub restarts: u64,
}

impl From<&SequenceTracker> for Sequence {
    fn from(t: &SequenceTracker) -> Self {
        Self {
            first: t.first,
            last: t.last(),
            samples: t.samples,
            gaps: t.gaps,
            missing: t.missing,
            restarts: t.restarts,
        }
    }
}

/// What the driver saw and did.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DriverReport {
    /// The subscriber's sequence accounting (the subscription's history sample left out).
    #[serde(skip)]
    pub states: SequenceTracker,
    /// The same, for the JSON.
    pub sequence: Sequence,
    /// Each gap.
    pub gaps: Vec<GapSeen>,
    /// Each new fault.
    pub faults: Vec<FaultSeen>,
    /// Moves accepted / rejected (with the reasons).
    pub moves_accepted: u64,
    /// Rejected moves by reason.
    pub moves_rejected: BTreeMap<String, u64>,
    /// Clear-faults and enable commands sent to recover a faulted joint.
    pub recoveries: u64,
    /// Commands that got no reply in time.
    pub command_timeouts: u64,
    /// The longest time between two polls of the subscription, ms.
    pub max_poll_interval_ms: f64,
    /// The priority the thread got, or why not.
    pub priority: String,
    /// The daemon's statistics over the load (last snapshot minus first).
    pub stats: Option<StatsDelta>,
    /// The first statistics snapshot after the load started.
    #[serde(skip)]
    pub stats_first: Option<Box<DaemonStats>>,
    /// The last one.
    #[serde(skip)]
    pub stats_last: Option<Box<DaemonStats>>,
}

fn set_priority(priority: u8) -> String {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    if priority == 0 {
        return "ordinary".into();
    }
    let Ok(value) = priority.try_into() else {
        return format!("priority {priority} out of range");
    };
    match set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    ) {
        Ok(()) => format!("SCHED_FIFO {priority}"),
        Err(e) => format!("ordinary (SCHED_FIFO {priority} refused: {e:?})"),
    }
}

struct Driver {
    client: Client,
    cfg: DriverConfig,
    report: DriverReport,
    joint_faults: Vec<FaultBits>,
    next_recovery: Vec<Instant>,
    history_pending: bool,
}

impl Driver {
    fn command(&mut self, joint: u16, cmd: JointCommand) -> Result<(), String> {
        match self
            .client
            .command(&CommandRequest::new(joint, cmd), Duration::from_secs(1))
        {
            Ok(reply) => reply.outcome().map_err(|r| r.to_string()),
            Err(ClientError::Timeout { .. }) => {
                self.report.command_timeouts += 1;
                Err("no reply within 1 s".into())
            }
            Err(e) => Err(e.to_string()),
        }
    }

    fn observe(&mut self, s: &StateSample) {
        let tracker = &mut self.report.states;
        if self.history_pending && tracker.samples == 1 {
            // The subscription's first sample is iceoryx2's history sample; a jump right after it
            // is the subscription starting, not a loss (rtd-log's rule): start counting afresh.
            self.history_pending = false;
            if tracker.last().is_some_and(|l| s.seq != l + 1) {
                *tracker = SequenceTracker::new();
            }
        }
        let missing = tracker.observe(s.seq);
        if missing > 0 {
            self.report.gaps.push(GapSeen {
                seq: s.seq,
                missing,
                t_ns: s.t_ns,
            });
        }
        for (j, js) in s.joints().iter().enumerate() {
            let prev = self.joint_faults.get(j).copied().unwrap_or(FaultBits::empty());
            let new = js.faults.bits() & !prev.bits();
            if new != 0 {
                self.report.faults.push(FaultSeen {
                    seq: s.seq,
                    t_ns: s.t_ns,
                    joint: u16::try_from(j).unwrap_or(u16::MAX),
                    bits: js.faults.bits(),
                    names: js.faults.to_string(),
                });
            }
            if let Some(slot) = self.joint_faults.get_mut(j) {
                *slot = js.faults;
            }
        }
    }

    /// A faulted joint gets clear-faults, a disabled one enable; at most every 250 ms per joint.
    fn recover(&mut self, s: &StateSample) {
        let now = Instant::now();
        for (j, js) in s.joints().iter().enumerate() {
            let cmd = match js.mode() {
                Ok(JointMode::Fault) => JointCommand::clear_faults(),
                Ok(JointMode::Disabled) => JointCommand::enable(),
                _ => continue,
            };
            if self.next_recovery.get(j).is_some_and(|t| now < *t) {
                continue;
            }
            if let Some(t) = self.next_recovery.get_mut(j) {
                *t = now + Duration::from_millis(250);
            }
            self.report.recoveries += 1;
            let _ = self.command(u16::try_from(j).unwrap_or(u16::MAX), cmd);
        }
    }

    fn moves(&mut self, s: &StateSample, sign: f64) {
        for j in self.cfg.move_joints.clone() {
            let enabled = s
                .joint(usize::from(j))
                .is_some_and(|js| js.mode() == Ok(JointMode::Enabled));
            if !enabled {
                continue;
            }
            let cmd = JointCommand::move_to(MoveTarget::Absolute(sign * self.cfg.amplitude), 0.0, 0.0);
            match self.command(j, cmd) {
                Ok(()) => self.report.moves_accepted += 1,
                Err(r) => *self.report.moves_rejected.entry(r).or_insert(0) += 1,
            }
        }
    }
}

/// Connect, home every joint at 0 and enable it, tell `ready`, then drive until `stop`.
///
/// # Errors
/// No daemon, or homing or enabling refused (sent on `ready` as well).
pub fn run(
    cfg: DriverConfig,
    stop: &Arc<AtomicBool>,
    ready: &Sender<Result<(), String>>,
) -> anyhow::Result<DriverReport> {
    let priority = set_priority(cfg.priority);
    let setup = (|| -> anyhow::Result<_> {
        let client = Client::connect(&cfg.ipc).context("driver: connect")?;
        let info = client
            .info(Duration::from_secs(2))
            .context("driver: daemon info")?;
        let states = client.subscribe_state().context("driver: subscribe state")?;
        let stats = client.subscribe_stats().context("driver: subscribe stats")?;
        let n = usize::from(info.joint_count);
        let mut d = Driver {
            client,
            cfg: cfg.clone(),
            report: DriverReport {
                priority,
                ..DriverReport::default()
            },
            joint_faults: vec![FaultBits::empty(); n],
            next_recovery: vec![Instant::now(); n],
            history_pending: true,
        };
        for j in 0..info.joint_count {
            d.command(j, JointCommand::set_zero(0.0))
                .map_err(|r| anyhow::anyhow!("driver: home joint {j}: {r}"))?;
            d.command(j, JointCommand::enable())
                .map_err(|r| anyhow::anyhow!("driver: enable joint {j}: {r}"))?;
        }
        Ok((d, states, stats))
    })();
    let (mut d, states, stats) = match setup {
        Ok(v) => {
            let _ = ready.send(Ok(()));
            v
        }
        Err(e) => {
            let _ = ready.send(Err(format!("{e:#}")));
            return Err(e);
        }
    };
    let (mut next_move, mut sign) = (Instant::now(), 1.0);
    let mut last_poll = Instant::now();
    let mut latest: Option<StateSample> = None;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let dt = now.duration_since(last_poll).as_secs_f64() * 1e3;
        d.report.max_poll_interval_ms = d.report.max_poll_interval_ms.max(dt);
        last_poll = now;
        while let Some(s) = states.try_recv()? {
            d.observe(&s);
            latest = Some(s);
        }
        while let Some(st) = stats.try_recv()? {
            if d.report.stats_first.is_none() {
                d.report.stats_first = Some(Box::new(st));
            }
            d.report.stats_last = Some(Box::new(st));
        }
        if let Some(s) = latest {
            d.recover(&s);
            if now >= next_move {
                d.moves(&s, sign);
                sign = -sign;
                next_move = now + d.cfg.move_every;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // What is still queued belongs to the run.
    while let Some(s) = states.try_recv()? {
        d.observe(&s);
    }
    d.report.sequence = Sequence::from(&d.report.states);
    if let (Some(a), Some(b)) = (&d.report.stats_first, &d.report.stats_last) {
        d.report.stats = Some(StatsDelta::between(a, b));
    }
    Ok(d.report)
}
