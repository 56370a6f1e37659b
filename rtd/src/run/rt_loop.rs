//! The RT thread: RT setup, then one control cycle per period, then the safe stop.
//!
//! Per cycle ([`RtCycle::step`], in this order; issue 3, "Real time"): commands from the IPC ring into
//! the engine, replies back → [`super::wait::cycle`] (SYNC, the wait for the boards' frames within the
//! receive window in one `ppoll` over the buses, control, command frames, joint states) → timing fields → the state sample into the IPC ring → homing
//! changes to the state-file writer, mode/fault changes to the log ring → statistics (a snapshot a few
//! times a second) → heartbeat for the watchdog feeder. [`run`] wraps it in the absolute-deadline timer
//! and the overrun bookkeeping ([`RtCycle::end`]: each overrun goes to the statistics, the log and the
//! engine, which judges them against the `[rt]` overrun budget).
//!
//! Nothing in a cycle allocates, locks, formats or logs: the `StateSample` and the statistics are
//! preallocated, the rings are SPSC, and events are fixed-size log records. A unit test below runs
//! 10 000 cycles with commands, a move, a jog and a latched fault under a counting allocator.

use core::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;

use rtd_ipc_types::{JointState, MAX_JOINTS, StateSample};
use rtd_time::Nanos;

use super::bus::AnyBus;
use super::stats::StatsAccumulator;
use crate::engine::{Engine, RestoreOutcome};
use crate::ipc::RtIpc;
use crate::logging::{LogCode, RtLog};
use crate::persist::HomingSink;
use crate::rt::periodic::CycleEnd;
use crate::rt::setup::apply_to_current_thread;
use crate::rt::{Periodic, RtSetupError, RtStatus, RtThreadSettings, Strictness, Wake, monotonic_now};

/// Everything the RT thread owns, built at startup.
pub(super) struct RtParts {
    pub cycle: RtCycle,
    /// Set by the signal thread.
    pub stop: Arc<AtomicBool>,
    pub period_ns: u64,
    /// Stop at this time (ns, CLOCK_MONOTONIC) if set (`--duration`).
    pub deadline_ns: Option<u64>,
}

/// How the RT loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtOutcome {
    /// Stop flag or duration: joints disabled and current zeroed; exit 0.
    Stopped,
    /// RT setup was refused under `strictness = "fail"`; the loop never ran.
    SetupRefused,
    /// `clock_nanosleep` kept failing: the loop cannot keep time.
    ClockFailed {
        /// The errno.
        errno: i32,
    },
}

impl fmt::Display for RtOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Stopped => f.write_str("stopped"),
            Self::SetupRefused => f.write_str("real-time setup refused"),
            Self::ClockFailed { errno } => write!(f, "clock_nanosleep failed repeatedly (errno {errno})"),
        }
    }
}

/// Consecutive sleep failures after which the loop gives up.
const MAX_SLEEP_FAILURES: u32 = 100;

/// Runs the RT thread to its end and hands the IPC ends back, so that the main thread can let the
/// publisher drain the last samples before it stops IPC.
pub(super) fn run(
    mut p: RtParts,
    settings: &RtThreadSettings,
    strictness: Strictness,
    setup_tx: SyncSender<Result<RtStatus, RtSetupError>>,
) -> (RtOutcome, RtIpc) {
    let outcome = run_loop(&mut p, settings, strictness, setup_tx);
    (outcome, p.cycle.ipc)
}

fn run_loop(
    p: &mut RtParts,
    settings: &RtThreadSettings,
    strictness: Strictness,
    setup_tx: SyncSender<Result<RtStatus, RtSetupError>>,
) -> RtOutcome {
    let setup = apply_to_current_thread(settings, strictness, |e| tracing::warn!("{e}"));
    let failed = setup.is_err();
    // The main thread waits for this before READY=1; if it is gone there is nobody to tell.
    let _ = setup_tx.send(setup);
    if failed {
        p.cycle.safe_stop(Nanos(monotonic_now()));
        return RtOutcome::SetupRefused;
    }
    let mut timer = Periodic::new(monotonic_now(), p.period_ns);
    let mut sleep_failures = 0u32;
    while !p.stop.load(Ordering::Acquire) {
        let wake = match timer.wait() {
            Ok(w) => {
                sleep_failures = 0;
                w
            }
            Err(errno) => {
                sleep_failures += 1;
                p.cycle
                    .log
                    .push(LogCode::SleepFailed, [p.cycle.seq as i64, errno as i64, 0, 0]);
                if sleep_failures >= MAX_SLEEP_FAILURES {
                    p.cycle.safe_stop(Nanos(monotonic_now()));
                    return RtOutcome::ClockFailed { errno: errno as i32 };
                }
                timer.woke(monotonic_now())
            }
        };
        if p.deadline_ns.is_some_and(|d| wake.now_ns >= d) {
            break;
        }
        p.cycle.step(wake, timer.overruns());
        let end = timer.finish(monotonic_now());
        p.cycle.end(&wake, end);
    }
    p.cycle.safe_stop(Nanos(monotonic_now()));
    RtOutcome::Stopped
}

/// One control cycle's work and the state it carries from cycle to cycle (all preallocated).
pub struct RtCycle {
    engine: Engine,
    buses: Vec<AnyBus>,
    ipc: RtIpc,
    log: RtLog,
    homing: HomingSink,
    heartbeat: Arc<AtomicU64>,
    sample: Box<StateSample>,
    stats: StatsAccumulator,
    events: EventTracker,
    joint_count: usize,
    seq: u64,
    last_state_drops: u64,
}

impl fmt::Debug for RtCycle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("RtCycle")
            .field("seq", &self.seq)
            .field("joints", &self.joint_count)
            .finish_non_exhaustive()
    }
}

impl RtCycle {
    /// Assembles the cycle (startup: allocates the sample and the statistics). `heartbeat` receives the
    /// executed-cycle count for the watchdog feeder.
    pub fn new(
        engine: Engine,
        buses: Vec<AnyBus>,
        ipc: RtIpc,
        log: RtLog,
        homing: HomingSink,
        heartbeat: Arc<AtomicU64>,
        start_ns: u64,
    ) -> Self {
        let joint_count = engine.joint_count().min(MAX_JOINTS);
        let mut sample = Box::new(StateSample::ZERO);
        sample.joint_count = u16::try_from(joint_count).unwrap_or(0);
        let stats = StatsAccumulator::new(joint_count, buses.len(), start_ns);
        Self {
            engine,
            buses,
            ipc,
            log,
            homing,
            heartbeat,
            sample,
            stats,
            events: EventTracker::default(),
            joint_count,
            seq: 0,
            last_state_drops: 0,
        }
    }

    /// Executed cycles so far.
    #[must_use]
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// The buses (tests reach the simulated joints through them).
    pub fn buses_mut(&mut self) -> &mut [AnyBus] {
        &mut self.buses
    }

    /// One control cycle for the wake-up `wake`; `overruns` is the timer's count so far.
    pub fn step(&mut self, wake: Wake, overruns: u64) {
        let now = Nanos(wake.now_ns);
        self.seq += 1;
        let seq = self.seq as i64;

        // Commands first, so that a command takes effect in this cycle's control step.
        while let Some(ticket) = self.ipc.pop_command() {
            let reply = self.engine.handle_request(now, &ticket.request);
            self.stats.record_command();
            if !reply.is_accepted() {
                let r = &ticket.request;
                self.log.push(
                    LogCode::CommandRejected,
                    [seq, i64::from(r.joint), i64::from(r.command.kind), 0],
                );
            }
            self.ipc.push_reply(ticket.id, reply);
        }

        let n = self.joint_count;
        let joints = self.sample.joints.get_mut(..n).unwrap_or(&mut []);
        let report = super::wait::cycle(&mut self.engine, now, &mut self.buses, joints);
        self.events
            .log_changes(self.seq, joints, &self.engine, &mut self.log);
        let mut changed = report.homing_changed;
        while changed != 0 {
            let j = changed.trailing_zeros() as usize;
            changed &= changed - 1;
            if let Some(record) = self.engine.homing_record(j) {
                self.homing.push(j, record);
                self.log
                    .push(LogCode::HomingChanged, [seq, j as i64, record.turns, 0]);
            } else if let Some(RestoreOutcome::Mismatch { difference_counts }) =
                self.engine.restore_outcome(j)
            {
                let tolerance = i64::from(super::HOMING_TOLERANCE_COUNTS);
                self.log.push(
                    LogCode::HomingDiscarded,
                    [seq, j as i64, i64::from(difference_counts), tolerance],
                );
            }
        }

        let s = &mut *self.sample;
        s.seq = self.seq;
        s.t_ns = wake.now_ns;
        s.lateness_ns = wake.lateness_ns;
        s.overruns = overruns;
        s.busy_ns = monotonic_now().saturating_sub(wake.now_ns);
        if !self.ipc.push_state(s) {
            let drops = self.ipc.counters().state_drops;
            // One record per power of two of drops: a stalled publisher cannot flood the log ring.
            if drops.is_power_of_two() && drops != self.last_state_drops {
                self.log.push(LogCode::StateDropped, [seq, drops as i64, 0, 0]);
                self.last_state_drops = drops;
            }
        }

        self.stats.record_cycle(wake.now_ns, wake.lateness_ns, s.busy_ns);
        let drops = self.ipc.counters().state_drops;
        let (engine, buses) = (&self.engine, &self.buses);
        if let Some(snapshot) = self.stats.snapshot(wake.now_ns, |st| {
            st.state_drops = drops;
            for (b, slot) in st.buses.iter_mut().enumerate() {
                if let Some(c) = engine.bus_counters(b) {
                    *slot = c;
                }
                if let Some(bus) = buses.get(b) {
                    bus.transport_counters(slot);
                }
            }
            for (j, slot) in st.joints.iter_mut().enumerate() {
                if let Some(c) = engine.joint_counters(j) {
                    *slot = c;
                }
            }
        }) {
            self.ipc.push_stats(snapshot);
        }
        self.heartbeat.store(self.seq, Ordering::Release);
    }

    /// Bookkeeping after the timer closed the cycle: counts and logs an overrun and hands it to the engine
    /// (at the wake-up, finished `lateness + busy` after its due time).
    pub fn end(&mut self, wake: &Wake, end: CycleEnd) {
        if end.skipped > 0 {
            self.stats.record_overrun(end.skipped);
            self.engine.record_overrun(
                Nanos(wake.now_ns),
                wake.lateness_ns.saturating_add(end.busy_ns),
                end.skipped,
            );
            self.log.push(
                LogCode::Overrun,
                [
                    self.seq as i64,
                    end.skipped as i64,
                    wake.lateness_ns as i64,
                    end.busy_ns as i64,
                ],
            );
        }
    }

    /// Zero current and disable every joint, then publish one last sample that shows it.
    pub fn safe_stop(&mut self, now: Nanos) {
        self.engine.shutdown(now, &mut self.buses);
        let n = self.joint_count;
        if let Some(joints) = self.sample.joints.get_mut(..n) {
            // A cycle after shutdown reads the boards once more and re-sends disable + 0 A.
            super::wait::cycle(&mut self.engine, now, &mut self.buses, joints);
        }
        self.seq += 1;
        self.sample.seq = self.seq;
        self.sample.t_ns = now.0;
        self.ipc.push_state(&self.sample);
    }
}

/// Remembers each joint's mode and fault bits to log changes (fixed arrays: no allocation).
struct EventTracker {
    mode: [u8; MAX_JOINTS],
    faults: [u32; MAX_JOINTS],
}

impl Default for EventTracker {
    fn default() -> Self {
        Self {
            mode: [0; MAX_JOINTS],
            faults: [0; MAX_JOINTS],
        }
    }
}

impl EventTracker {
    fn log_changes(&mut self, seq: u64, joints: &[JointState], engine: &Engine, log: &mut RtLog) {
        for (j, ((state, mode), faults)) in joints
            .iter()
            .zip(&mut self.mode)
            .zip(&mut self.faults)
            .enumerate()
        {
            let m = state.mode().map_or(u8::MAX, |m| m as u8);
            if m != *mode {
                log.push(
                    LogCode::ModeChanged,
                    [seq as i64, j as i64, i64::from(*mode), i64::from(m)],
                );
                *mode = m;
            }
            let f = state.faults.bits();
            if f & !*faults != 0 {
                let overruns = engine.first_fault_overruns(j).map_or(0, |w| w.overruns);
                log.push(
                    LogCode::FaultLatched,
                    [seq as i64, j as i64, i64::from(f), i64::from(overruns)],
                );
            }
            *faults = f;
        }
    }
}

#[cfg(test)]
mod tests {
    //! The RT cycle allocates nothing: 10 000 cycles after warm-up with commands, a move, a jog, a latched
    //! fault, a clear and a re-enable, on the simulated joint with a manual clock, counted by a global
    //! allocator that only counts on this test's thread (the state-file writer allocates on its own).

    use super::*;
    use crate::config::Config;
    use crate::ipc::{self, CommandTicket, RingCapacities};
    use crate::logging;
    use crate::persist;
    use ringbuf::traits::{Consumer, Producer};
    use rtd_ipc_types::{CommandRequest, JointCommand, JointMode, MoveTarget};
    use rtd_time::{Clock, ManualClock};

    #[global_allocator]
    static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;

    fn sim_of(cycle: &mut RtCycle) -> &mut rtd_joint_sim::SimBus {
        match cycle.buses_mut().first_mut() {
            Some(AnyBus::Sim(b)) => b,
            _ => panic!("the sim default has one sim bus"),
        }
    }

    #[test]
    fn ten_thousand_cycles_allocate_nothing() {
        let cfg = Config::sim_default().unwrap();
        let manual = Arc::new(ManualClock::new(Nanos(1_000_000_000)));
        let clock: Arc<dyn Clock> = manual.clone();
        let buses = super::super::bus::open_buses(&cfg, &clock).unwrap();
        let engine = Engine::new(cfg.engine_settings());
        let (rt_ipc, mut rings) = ipc::rings(&RingCapacities::default()).unwrap();
        let (log, mut drain) = logging::ring(256);
        let dir = std::env::temp_dir().join(format!("rtd-noalloc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let target = persist::Target {
            path: dir.join("state.toml"),
            instance: "noalloc".into(),
        };
        let wrist = persist::JointIdentity {
            name: "wrist".into(),
            bus: "sim0".into(),
            resolver_node: 1,
            motor_node: 2,
        };
        let (homing, writer) =
            persist::spawn_writer(target, vec![wrist], Default::default(), Arc::clone(&stop)).unwrap();
        let heartbeat = Arc::new(AtomicU64::new(0));
        let mut cycle = RtCycle::new(
            engine,
            buses,
            rt_ipc,
            log,
            homing,
            Arc::clone(&heartbeat),
            manual.now().0,
        );

        let commands: &[(u64, JointCommand)] = &[
            (10, JointCommand::set_zero(0.0)),
            (20, JointCommand::enable()),
            (30, JointCommand::move_to(MoveTarget::Absolute(1.0), 0.0, 0.0)),
            (3_000, JointCommand::jog(0.5, 10.0, 200)),
            (3_100, JointCommand::jog(0.5, 10.0, 200)),
            (
                5_000,
                JointCommand::move_to(MoveTarget::Relative(-0.5), 2.0, 20.0),
            ),
            (7_200, JointCommand::clear_faults()),
            (7_300, JointCommand::enable()),
            (7_400, JointCommand::move_to(MoveTarget::Absolute(0.0), 0.0, 0.0)),
        ];
        let mut next_command = 0;
        let mut samples = 0u64;
        let mut saw_fault = false;
        let mut last_mode = JointMode::Disabled;
        let warmup = 2_000;
        let mut counted_from = rtd_alloc_count::Allocations::default();
        let total = warmup + 10_000;
        for k in 1..=total {
            if k == warmup {
                counted_from = rtd_alloc_count::this_thread();
            }
            if k == 6_500 {
                sim_of(&mut cycle).joints_mut()[0].faults_mut().resolver_silent = true;
            }
            if k == 7_000 {
                sim_of(&mut cycle).joints_mut()[0].faults_mut().resolver_silent = false;
            }
            while let Some((at, cmd)) = commands.get(next_command) {
                if *at != k {
                    break;
                }
                let ticket = CommandTicket {
                    id: k,
                    request: CommandRequest::new(0, *cmd),
                };
                assert!(rings.command_tx.try_push(ticket).is_ok());
                next_command += 1;
            }
            manual.advance(1_000_000);
            let now = manual.now().0;
            let wake = Wake {
                deadline_ns: now,
                now_ns: now,
                lateness_ns: 0,
            };
            cycle.step(wake, 0);
            // Three overruns (within the budget): counted, logged and judged by the engine, allocation-free.
            let skipped = u64::from((8_000..8_003).contains(&k));
            cycle.end(
                &wake,
                CycleEnd {
                    busy_ns: 100_000 + skipped * 1_000_000,
                    skipped,
                },
            );
            if k == 8_003 {
                let w = cycle.engine.overruns(Nanos(now));
                assert_eq!((w.overruns, w.skipped_periods, w.over_budget), (3, 3, false));
            }
            // The IPC side: consume what the cycle produced (no allocation either).
            while let Some(s) = rings.state_rx.try_pop() {
                samples += 1;
                let j = s.joints[0];
                saw_fault |= j.mode() == Ok(JointMode::Fault);
                last_mode = j.mode().unwrap();
            }
            while rings.reply_rx.try_pop().is_some() {}
            while rings.stats_rx.try_pop().is_some() {}
            drain.drain_with(|_| {});
        }
        let allocations = (rtd_alloc_count::this_thread() - counted_from).allocations;
        assert!(rtd_alloc_count::is_installed());
        stop.store(true, Ordering::Release);
        writer.join().unwrap();

        assert_eq!(allocations, 0, "allocations in 10 000 RT cycles");
        assert_eq!(samples, total);
        assert_eq!(heartbeat.load(Ordering::Acquire), total);
        assert!(saw_fault, "the silenced resolver must latch a fault");
        assert_eq!(cycle.stats.current().overruns, 3);
        assert_eq!(last_mode, JointMode::Enabled, "cleared and re-enabled");
    }
}
