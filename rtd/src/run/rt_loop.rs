//! The RT thread: RT setup, then one control cycle per period, then the safe stop.
//!
//! Per cycle ([`RtCycle::step`], in this order; issues 3 and 12): the stop events (`rtd/stop`) → the
//! command requests (`rtd/command`, each answered at once) → the planners' setpoints (`rtd/setpoint`) →
//! [`super::wait::cycle`] (SYNC, the wait for the boards' frames within the receive window in one `ppoll`
//! over the buses, control, command frames, joint states) → homing changes to the state-file writer, mode/fault changes to the log ring → timing fields →
//! **the state sample published on `rtd/state`, right after `busy_ns` is taken** → statistics (a snapshot
//! a few times a second, into the stats ring) → heartbeat for the watchdog feeder. The RT thread owns its
//! iceoryx2 ports ([`RtPorts`], made on this thread before the loop: they are `!Send`). [`run`] wraps it in the absolute-deadline timer
//! and the overrun bookkeeping ([`RtCycle::end`]: each overrun goes to the statistics, the log and the
//! engine, which judges them against the `[rt]` overrun budget).
//!
//! Nothing in a cycle allocates from the system, locks, formats or logs: the `StateSample` and the
//! statistics are preallocated, the rings are SPSC, events are fixed-size log records, and the one `Rc`
//! iceoryx2 0.10 allocates per loan comes from the RT pool of the daemon's global allocator. A unit test
//! (`rt_loop_tests.rs`) runs 10 000 publishing cycles with real ports, commands, a move, a jog and a
//! latched fault and counts every allocation past the pool.

use core::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;

use rtd_ipc::{DaemonSetup, IpcError, RtPorts};
use rtd_ipc_types::{JointState, MAX_JOINTS, StateSample};
use rtd_time::Nanos;

use super::bus::AnyBus;
use super::stats::StatsAccumulator;
use crate::engine::{Engine, RestoreOutcome};
use crate::ipc::StatsTx;
use crate::logging::{LogCode, RtLog};
use crate::persist::HomingSink;
use crate::rt::periodic::CycleEnd;
use crate::rt::setup::apply_to_current_thread;
use crate::rt::{Periodic, RtSetupError, RtStatus, RtThreadSettings, Strictness, Wake, monotonic_now};

/// What the RT cycle is made of, built at startup on the main thread (`Send`); the RT thread adds its ports.
pub struct CycleParts {
    /// The engine, its settings applied and its stored homing offered.
    pub engine: Engine,
    /// The opened buses.
    pub buses: Vec<AnyBus>,
    /// The RT end of the stats ring.
    pub stats: StatsTx,
    /// The RT end of the log ring.
    pub log: RtLog,
    /// Homing changes to the state-file writer.
    pub homing: HomingSink,
    /// Receives the executed-cycle count for the watchdog feeder.
    pub heartbeat: Arc<AtomicU64>,
    /// Start of the daemon, ns on CLOCK_MONOTONIC.
    pub start_ns: u64,
}

impl fmt::Debug for CycleParts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("CycleParts")
            .field("buses", &self.buses.len())
            .finish_non_exhaustive()
    }
}

/// Everything the RT thread owns, built at startup.
pub(super) struct RtParts {
    pub cycle: CycleParts,
    /// Where the RT thread makes its iceoryx2 node and ports.
    pub ipc: DaemonSetup,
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

/// Runs the RT thread to its end: makes its iceoryx2 ports (reported on `ports_tx`; without them the
/// thread disables the joints and ends), then RT setup (reported on `setup_tx`), then the loop.
pub(super) fn run(
    p: RtParts,
    settings: &RtThreadSettings,
    strictness: Strictness,
    ports_tx: SyncSender<Result<(), IpcError>>,
    setup_tx: SyncSender<Result<RtStatus, RtSetupError>>,
) -> RtOutcome {
    let RtParts {
        cycle,
        ipc,
        stop,
        period_ns,
        deadline_ns,
    } = p;
    let ports = match RtPorts::create(&ipc) {
        Ok(ports) => {
            let _ = ports_tx.send(Ok(()));
            ports
        }
        Err(e) => {
            let _ = ports_tx.send(Err(e));
            let mut engine = cycle.engine;
            let mut buses = cycle.buses;
            engine.shutdown(Nanos(monotonic_now()), &mut buses);
            return RtOutcome::SetupRefused;
        }
    };
    let mut cycle = RtCycle::new(cycle, ports);
    run_loop(
        &mut cycle,
        &stop,
        period_ns,
        deadline_ns,
        settings,
        strictness,
        setup_tx,
    )
}

fn run_loop(
    cycle: &mut RtCycle,
    stop: &AtomicBool,
    period_ns: u64,
    deadline_ns: Option<u64>,
    settings: &RtThreadSettings,
    strictness: Strictness,
    setup_tx: SyncSender<Result<RtStatus, RtSetupError>>,
) -> RtOutcome {
    let setup = apply_to_current_thread(settings, strictness, |e| tracing::warn!("{e}"));
    let failed = setup.is_err();
    // The main thread waits for this before READY=1; if it is gone there is nobody to tell.
    let _ = setup_tx.send(setup);
    if failed {
        cycle.safe_stop(Nanos(monotonic_now()));
        return RtOutcome::SetupRefused;
    }
    // From here on this thread's small allocations (iceoryx2's loans) come from the RT pool; any that gets
    // past it is counted in `DaemonStats::rt_heap_allocations`.
    let _rt_pool = rtd_rt_alloc::enter_rt();
    let mut timer = Periodic::new(monotonic_now(), period_ns);
    let mut sleep_failures = 0u32;
    while !stop.load(Ordering::Acquire) {
        let wake = match timer.wait() {
            Ok(w) => {
                sleep_failures = 0;
                w
            }
            Err(errno) => {
                sleep_failures += 1;
                cycle
                    .log
                    .push(LogCode::SleepFailed, [cycle.seq as i64, errno as i64, 0, 0]);
                if sleep_failures >= MAX_SLEEP_FAILURES {
                    cycle.safe_stop(Nanos(monotonic_now()));
                    return RtOutcome::ClockFailed { errno: errno as i32 };
                }
                timer.woke(monotonic_now())
            }
        };
        if deadline_ns.is_some_and(|d| wake.now_ns >= d) {
            break;
        }
        cycle.step(wake, timer.overruns());
        let end = timer.finish(monotonic_now());
        cycle.end(&wake, end);
    }
    cycle.safe_stop(Nanos(monotonic_now()));
    RtOutcome::Stopped
}

/// One control cycle's work and the state it carries from cycle to cycle (all preallocated).
pub struct RtCycle {
    engine: Engine,
    buses: Vec<AnyBus>,
    ports: RtPorts,
    stats_tx: StatsTx,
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
    /// Assembles the cycle on the RT thread (startup: allocates the sample and the statistics).
    pub fn new(parts: CycleParts, ports: RtPorts) -> Self {
        let CycleParts {
            engine,
            buses,
            stats: stats_tx,
            log,
            homing,
            heartbeat,
            start_ns,
        } = parts;
        let joint_count = engine.joint_count().min(MAX_JOINTS);
        let mut sample = Box::new(StateSample::ZERO);
        sample.joint_count = u16::try_from(joint_count).unwrap_or(0);
        let stats = StatsAccumulator::new(joint_count, buses.len(), start_ns);
        Self {
            engine,
            buses,
            ports,
            stats_tx,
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

        // Stops, then commands, then setpoints, so that each takes effect in this cycle's control step and a
        // stop is not undone by a command or a setpoint of the same cycle.
        let (engine, stats, log) = (&mut self.engine, &mut self.stats, &mut self.log);
        self.ports.drain_stops(|stop| engine.handle_stop(now, stop));
        self.ports.serve_commands(|request| {
            let reply = engine.handle_request(now, request);
            stats.record_command();
            if !reply.is_accepted() {
                log.push(
                    LogCode::CommandRejected,
                    [seq, i64::from(request.joint), i64::from(request.command.kind), 0],
                );
            }
            reply
        });
        self.ports
            .drain_setpoints(|sample| engine.handle_setpoints(now, sample));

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
            } else if let Some(RestoreOutcome::OutsideLimits { position_rad }) =
                self.engine.restore_outcome(j)
            {
                // Saturating float-to-int: a non-finite or huge position reads as the i64 bound.
                #[allow(clippy::cast_possible_truncation)]
                let micro = (position_rad * 1e6) as i64;
                self.log
                    .push(LogCode::HomingOutsideLimits, [seq, j as i64, micro, 0]);
            }
        }

        let s = &mut *self.sample;
        s.seq = self.seq;
        s.t_ns = wake.now_ns;
        s.lateness_ns = wake.lateness_ns;
        s.overruns = overruns;
        s.busy_ns = monotonic_now().saturating_sub(wake.now_ns);
        // Published last: "cycle end → subscriber" is this call.
        if !self.ports.publish_state(s) {
            let drops = self.ports.counters().publish_errors;
            // One record per power of two of drops: a failing publisher cannot flood the log ring.
            if drops.is_power_of_two() && drops != self.last_state_drops {
                self.log.push(LogCode::StateDropped, [seq, drops as i64, 0, 0]);
                self.last_state_drops = drops;
            }
        }

        self.stats.record_cycle(wake.now_ns, wake.lateness_ns, s.busy_ns);
        let ports = self.ports.counters();
        let (engine, buses) = (&self.engine, &self.buses);
        if let Some(snapshot) = self.stats.snapshot(wake.now_ns, |st| {
            st.state_drops = ports.publish_errors;
            st.stop_events = engine.stop_events();
            let pool = super::alloc_report();
            st.rt_heap_allocations = pool.heap_allocations;
            st.rt_pool_high_water = pool.high_water;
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
            self.stats_tx.push(snapshot);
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
        self.ports.publish_state(&self.sample);
    }

    /// What the RT ports did so far.
    pub fn port_counters(&self) -> rtd_ipc::RtPortCounters {
        self.ports.counters()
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
#[path = "rt_loop_tests.rs"]
mod tests;
