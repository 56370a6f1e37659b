//! Measurement 4: the cost of one control cycle (`rtd::engine::Engine::cycle`) against the number of
//! joints, as a fraction of the period.
//!
//! For each joint count the paper's experiment is run on every joint at once (enable, set zero, a 3π/2 rad
//! move) against simulated joints ([`rtd_joint_sim::SimBus`], a `ManualClock` advanced one period per
//! cycle, up to 32 joints per bus). That pass is recorded ([`crate::replay`]) and timed as "engine + sim".
//! A fresh engine then replays the recording with the same commands at the same cycles, and only that pass
//! is the figure of merit: the simulator's cost is not in it. Cycles run back to back (no sleeping), each
//! timed with `CLOCK_MONOTONIC` around the `cycle` call; after every 5 ms of such work the loop rests as
//! long, untimed, so that a `SCHED_FIFO` run never holds its CPU for long.
//!
//! It does not measure the bus transfer time or the wait for frames (see `reaction`), nor IPC.

use std::sync::Arc;
use std::time::Duration;

use rtd::engine::{Engine, EngineSettings};
use rtd::rig::{OilCase, PAPER_MOVE_RAD, wrist_settings, wrist_sim};
use rtd::rt::monotonic_now;
use rtd_ipc_types::{Command, JointState, MoveTarget};
use rtd_joint_sim::{SimBus, SimJoint};
use rtd_time::{Clock, ManualClock, Nanos};
use serde::Serialize;

use crate::hist::{Samples, Summary};
use crate::replay::{RecordBus, ReplayBus};

/// Joints per simulated bus (two boards each; node ids 1..=64).
pub const JOINTS_PER_BUS: usize = 32;

/// Cycles before the script's commands (the engine sees its first frames).
const SETTLE_CYCLES: usize = 5;

/// The result for one joint count.
#[derive(Clone, Debug, Serialize)]
pub struct CostPoint {
    /// Joints.
    pub joints: usize,
    /// Buses they are spread over.
    pub buses: usize,
    /// Cycles timed.
    pub cycles: usize,
    /// `Engine::cycle` on the replay bus: rtd's work only, ns.
    pub engine: Summary,
    /// `Engine::cycle` on the simulated bus (engine + simulation), ns.
    pub engine_with_sim: Summary,
    /// Engine p50 / period.
    pub p50_fraction_of_period: f64,
    /// Engine p99 / period.
    pub p99_fraction_of_period: f64,
    /// Engine max / period.
    pub max_fraction_of_period: f64,
    /// Engine p50 / joints, ns.
    pub p50_per_joint_ns: f64,
    /// Replay calls or sends that differed from the recording (0 expected).
    pub replay_mismatches: u64,
    /// Joints with a latched fault at the end (0 expected: the move ran on every joint).
    pub faulted_joints: usize,
}

/// Least-squares line `p50 = intercept + slope · joints` over the points, and its R².
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Growth {
    /// ns per additional joint.
    pub slope_ns_per_joint: f64,
    /// ns at zero joints (the fixed part of a cycle).
    pub intercept_ns: f64,
    /// Coefficient of determination (1 = exactly linear).
    pub r_squared: f64,
}

/// The whole measurement.
#[derive(Clone, Debug, Serialize)]
pub struct CostReport {
    /// The period the engine was built for, ns.
    pub period_ns: u64,
    /// One point per joint count.
    pub points: Vec<CostPoint>,
    /// Linear fit of the engine p50 against joints.
    pub growth: Growth,
}

/// Joint counts measured: 1, 2, 4, …, 64.
pub const JOINT_COUNTS: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];

/// Settings of `n` paper wrist joints, `JOINTS_PER_BUS` per bus, and their simulated counterparts.
///
/// # Errors
/// A joint the engine or the simulator refuses (cannot happen for the paper's defaults).
pub fn build(n: usize, period: Duration) -> anyhow::Result<(EngineSettings, Vec<Vec<SimJoint>>)> {
    let buses = n.div_ceil(JOINTS_PER_BUS);
    let mut joints = Vec::with_capacity(n);
    let mut sims: Vec<Vec<SimJoint>> = (0..buses).map(|_| Vec::new()).collect();
    for j in 0..n {
        let bus = j / JOINTS_PER_BUS;
        let k = u8::try_from(j % JOINTS_PER_BUS)?;
        let mut s = wrist_settings(OilCase::Dry);
        s.name = format!("j{j}");
        s.bus = bus;
        s.resolver_node = 2 * k + 1;
        s.motor_node = 2 * k + 2;
        joints.push(s);
        let mut sim = wrist_sim(OilCase::Dry, Some(j as u64));
        sim.resolver_node = 2 * k + 1;
        sim.motor_node = 2 * k + 2;
        if let Some(v) = sims.get_mut(bus) {
            v.push(SimJoint::new(sim)?);
        }
    }
    let settings = EngineSettings {
        period,
        rx_window: period / 2,
        joints,
        overrun_budget: rtd::engine::OverrunBudget::DEFAULT,
    };
    Ok((settings, sims))
}

/// The experiment's commands due before cycle `cycle` (same for the recorded and the replayed run).
fn script(engine: &mut Engine, now: Nanos, cycle: usize, n: usize) {
    let cmds: &[Command] = if cycle == SETTLE_CYCLES {
        &[Command::Enable, Command::SetZero { position_rad: 0.0 }]
    } else if cycle == 2 * SETTLE_CYCLES {
        &[Command::MoveTo {
            target: MoveTarget::Absolute(PAPER_MOVE_RAD),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        }]
    } else {
        &[]
    };
    for c in cmds {
        for j in 0..n {
            // A rejection would show as faulted joints or a different cost; the script is the paper's.
            let _ = engine.handle_command(now, j, c);
        }
    }
}

/// After this much back-to-back cycle work the loop rests as long (untimed), so a `SCHED_FIFO` cost run
/// keeps at most half of its CPU instead of holding it until the kernel's RT throttling steps in.
const BUSY_BEFORE_REST_NS: u64 = 5_000_000;

/// Runs `cycles` cycles of the experiment on `buses`, timing each `Engine::cycle` call.
fn run<B: rtd_can::bus::CanBus>(
    settings: &EngineSettings,
    clock: &Arc<ManualClock>,
    buses: &mut [B],
    cycles: usize,
) -> anyhow::Result<(Samples, usize)> {
    let mut engine = Engine::new(&settings.validate()?);
    let n = settings.joints.len();
    let mut states = vec![JointState::ZERO; n];
    let mut samples = Samples::with_capacity(cycles);
    let mut busy_since = monotonic_now();
    for c in 0..cycles {
        let now = clock.now();
        script(&mut engine, now, c, n);
        let t0 = monotonic_now();
        engine.cycle(now, buses, &mut states);
        let t1 = monotonic_now();
        samples.push(t1.saturating_sub(t0));
        clock.advance_by(settings.period);
        let busy = t1.saturating_sub(busy_since);
        if busy > BUSY_BEFORE_REST_NS {
            std::thread::sleep(Duration::from_nanos(busy));
            busy_since = monotonic_now();
        }
    }
    let faulted = states.iter().filter(|s| !s.faults.is_empty()).count();
    Ok((samples, faulted))
}

/// Measures one joint count over `cycles` cycles.
///
/// # Errors
/// The engine or the simulator refused the settings.
pub fn measure_point(n: usize, period: Duration, cycles: usize) -> anyhow::Result<CostPoint> {
    let cycles = cycles.max(2 * SETTLE_CYCLES + 1);
    let (settings, sims) = build(n, period)?;
    let start = Nanos::from_secs(1);
    let clock = Arc::new(ManualClock::new(start));
    let dyn_clock: Arc<dyn Clock> = clock.clone();
    let mut rec: Vec<RecordBus<SimBus>> = sims
        .into_iter()
        .enumerate()
        .map(|(b, joints)| RecordBus::new(SimBus::with_name(&format!("sim{b}"), dyn_clock.clone(), joints)))
        .collect();
    let (with_sim, _) = run(&settings, &clock, &mut rec, cycles)?;
    let mut replay: Vec<ReplayBus> = rec.iter().map(RecordBus::replay).collect();
    drop(rec);
    clock.set(start);
    let (engine, faulted_joints) = run(&settings, &clock, &mut replay, cycles)?;
    let engine = Summary::from_samples(engine.as_slice());
    let period_ns = period.as_nanos() as f64;
    Ok(CostPoint {
        joints: n,
        buses: replay.len(),
        cycles,
        p50_fraction_of_period: engine.p50_ns as f64 / period_ns,
        p99_fraction_of_period: engine.p99_ns as f64 / period_ns,
        max_fraction_of_period: engine.max_ns as f64 / period_ns,
        p50_per_joint_ns: engine.p50_ns as f64 / n as f64,
        engine,
        engine_with_sim: Summary::from_samples(with_sim.as_slice()),
        replay_mismatches: replay.iter().map(ReplayBus::mismatches).sum(),
        faulted_joints,
    })
}

/// The experiment for `n` joints recorded once on simulated buses, replayable to fresh engines any
/// number of times (the criterion benchmark of `Engine::cycle` uses it).
#[derive(Debug)]
pub struct Recording {
    settings: EngineSettings,
    replay: Vec<ReplayBus>,
    start: Nanos,
    cycles: usize,
}

impl Recording {
    /// Records `cycles` cycles (at least enough for the script's commands) of `n` joints at `period`.
    ///
    /// # Errors
    /// The engine or the simulator refused the settings.
    pub fn new(n: usize, period: Duration, cycles: usize) -> anyhow::Result<Self> {
        let cycles = cycles.max(2 * SETTLE_CYCLES + 1);
        let (settings, sims) = build(n, period)?;
        let start = Nanos::from_secs(1);
        let clock = Arc::new(ManualClock::new(start));
        let dyn_clock: Arc<dyn Clock> = clock.clone();
        let mut rec: Vec<RecordBus<SimBus>> = sims
            .into_iter()
            .enumerate()
            .map(|(b, joints)| {
                RecordBus::new(SimBus::with_name(&format!("sim{b}"), dyn_clock.clone(), joints))
            })
            .collect();
        run(&settings, &clock, &mut rec, cycles)?;
        Ok(Self {
            replay: rec.iter().map(RecordBus::replay).collect(),
            settings,
            start,
            cycles,
        })
    }

    /// Cycles recorded.
    #[must_use]
    pub fn cycles(&self) -> usize {
        self.cycles
    }

    /// Replays the first `cycles` recorded cycles (at most [`Self::cycles`]) to a fresh engine, which is
    /// built before the clock starts. Returns the wall time of the cycle loop and the replay mismatches
    /// (0 expected).
    ///
    /// # Errors
    /// The engine refused the settings.
    pub fn replay(&self, cycles: usize) -> anyhow::Result<(Duration, u64)> {
        let clock = ManualClock::new(self.start);
        let mut engine = Engine::new(&self.settings.validate()?);
        let mut buses = self.replay.clone();
        let n = self.settings.joints.len();
        let mut states = vec![JointState::ZERO; n];
        let t0 = std::time::Instant::now();
        for c in 0..cycles.min(self.cycles) {
            let now = clock.now();
            script(&mut engine, now, c, n);
            engine.cycle(now, &mut buses, &mut states);
            clock.advance_by(self.settings.period);
        }
        let elapsed = t0.elapsed();
        Ok((elapsed, buses.iter().map(ReplayBus::mismatches).sum()))
    }
}

/// Least-squares fit of `(x, y)`.
#[must_use]
pub fn fit(points: &[(f64, f64)]) -> Growth {
    let n = points.len() as f64;
    let (sx, sy) = points.iter().fold((0.0, 0.0), |(a, b), &(x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = points.iter().map(|&(x, _)| (x - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|&(x, y)| (x - mx) * (y - my)).sum();
    let syy: f64 = points.iter().map(|&(_, y)| (y - my).powi(2)).sum();
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let r_squared = if sxx > 0.0 && syy > 0.0 {
        (sxy * sxy) / (sxx * syy)
    } else {
        1.0
    };
    Growth {
        slope_ns_per_joint: slope,
        intercept_ns: my - slope * mx,
        r_squared,
    }
}

/// Measures every joint count in [`JOINT_COUNTS`], each over `duration / period` cycles (at least 50), run
/// back to back: `duration` is simulated time, the wall time is far shorter.
///
/// # Errors
/// As [`measure_point`].
pub fn measure(period: Duration, duration: Duration) -> anyhow::Result<CostReport> {
    let total = (duration.as_secs_f64() / period.as_secs_f64()).round() as usize;
    let per_point = total.max(50);
    let points = JOINT_COUNTS
        .iter()
        .map(|&n| measure_point(n, period, per_point))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.joints as f64, p.engine.p50_ns as f64))
        .collect();
    Ok(CostReport {
        period_ns: period.as_nanos() as u64,
        growth: fit(&xy),
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_of_a_line_is_exact() {
        let g = fit(&[(1.0, 12.0), (2.0, 14.0), (4.0, 18.0)]);
        assert!((g.slope_ns_per_joint - 2.0).abs() < 1e-12);
        assert!((g.intercept_ns - 10.0).abs() < 1e-12);
        assert!((g.r_squared - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_replay_runs_the_recorded_paths_and_the_move_does_not_fault() {
        let p = measure_point(3, Duration::from_millis(1), 400).unwrap();
        assert_eq!(p.replay_mismatches, 0);
        assert_eq!(p.faulted_joints, 0);
        assert_eq!((p.engine.count, p.engine_with_sim.count), (400, 400));
    }

    #[test]
    fn a_recording_replays_without_mismatches_and_stops_at_its_end() {
        let r = Recording::new(2, Duration::from_millis(1), 100).unwrap();
        assert_eq!(r.cycles(), 100);
        let (_, mismatches) = r.replay(100).unwrap();
        assert_eq!(mismatches, 0);
        // Asking for more than was recorded replays the recording once, not past its end.
        assert_eq!(r.replay(1000).unwrap().1, 0);
    }

    #[test]
    fn sixty_four_joints_use_two_buses() {
        let (s, sims) = build(64, Duration::from_millis(1)).unwrap();
        assert_eq!(sims.len(), 2);
        assert_eq!(s.joints.last().map(|j| (j.bus, j.motor_node)), Some((1, 64)));
    }
}
