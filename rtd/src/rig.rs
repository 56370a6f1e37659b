//! A deterministic closed-loop rig: the engine driving simulated joints over [`SimBus`] on a [`ManualClock`],
//! and the paper's experiment (a 3π/2 rad move) measured on it.
//!
//! This is not part of the daemon's cycle, and it sits outside `engine` so that the production engine never
//! imports the simulator: it exists so the engine tests, the `plant_sweep` example and the figures in
//! `docs/robustness.md` all run the very same experiment. It is a module of `rtd` rather than a crate because
//! `rtd` already depends on `rtd-joint-sim` (for `--sim`), while a rig crate would depend on `rtd` and be a
//! dev-dependency of `rtd` itself (a cycle cargo allows for integration tests only).
//!
//! Building a rig allocates; a step runs the engine's four cycle steps as the daemon's RT loop does, but instead
//! of waiting it jumps the clock: while the engine awaits frames before its deadline and a simulated frame is in
//! flight, to that frame's release ([`SimBus::next_event_at`]); otherwise the wait is over at once (the engine's
//! deadline would pass with nothing due). Nothing sleeps, so a second of control runs in milliseconds.

use core::time::Duration;
use std::sync::Arc;

use rtd_can::CanFrame;
use rtd_can::bus::{BusError, BusEvent, CanBus};
use rtd_can::protocol::{self, Message, MotorCommand};
use rtd_ipc_types::{Command, FaultBits, JointState, MoveTarget, RejectReason};
use rtd_joint_sim::{SimBus, SimConfigError, SimJoint, SimJointConfig};
use rtd_model::JointParams;
use rtd_time::{Clock, ManualClock, Nanos};

use crate::engine::settings::{EngineSettings, JointSettings, OverrunBudget};
use crate::engine::{CycleReport, Engine, SettingsError};

/// The paper's experiment: a reference of 3π/2 rad.
pub const PAPER_MOVE_RAD: f64 = 3.0 * core::f64::consts::FRAC_PI_2;

/// The settling band of the experiment: ±0.5 % of the move.
pub const SETTLING_BAND: f64 = 0.005;

/// Start of the hold window of [`MoveMetrics::hold_iq_rms_a`], s after the move command (the trapezoid of
/// the paper's move ends at 0.63 s, so from 1 s on the joint is holding).
pub const HOLD_FROM_S: f64 = 1.0;

/// Why a rig cannot be built or driven.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The engine's settings break a rule.
    #[error("engine: {0}")]
    Engine(#[from] SettingsError),
    /// The simulator refused a joint.
    #[error("simulated joint: {0}")]
    Sim(#[from] SimConfigError),
    /// A command of the experiment's script was rejected.
    #[error("command rejected: {0}")]
    Rejected(RejectReason),
}

/// A [`SimBus`] with a tap: it remembers the last motor command sent to each node, and can refuse sends
/// (transmit queue full) on demand. No allocation per frame.
#[derive(Debug)]
pub struct TapBus {
    /// The simulated bus.
    pub sim: SimBus,
    /// While true, every send fails with [`BusError::TxFull`].
    pub refuse_tx: bool,
    /// Frames delivered before the simulator's, as if another node (another master) had sent them.
    pub inject_rx: std::collections::VecDeque<CanFrame>,
    last_command: [Option<MotorCommand>; 128],
}

impl TapBus {
    /// Tap `sim`.
    #[must_use]
    pub fn new(sim: SimBus) -> Self {
        Self {
            sim,
            refuse_tx: false,
            inject_rx: std::collections::VecDeque::new(),
            last_command: [None; 128],
        }
    }

    /// The last motor command sent to motor board `node` (1..=127).
    #[must_use]
    pub fn last_command(&self, node: u8) -> Option<MotorCommand> {
        self.last_command.get(usize::from(node)).copied().flatten()
    }
}

impl CanBus for TapBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        if self.refuse_tx {
            return Err(BusError::TxFull);
        }
        self.sim.send(frame)?;
        if let Ok(Message::MotorCommand(node, cmd)) = protocol::decode(frame)
            && let Some(slot) = self.last_command.get_mut(usize::from(node.get()))
        {
            *slot = Some(cmd);
        }
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        if let Some(frame) = self.inject_rx.pop_front() {
            return Ok(Some(BusEvent::Frame(frame)));
        }
        self.sim.try_recv()
    }

    fn wait_rx(&mut self, timeout: Duration) -> Result<bool, BusError> {
        Ok(!self.inject_rx.is_empty() || self.sim.wait_rx(timeout)?)
    }

    fn poll_fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        None
    }

    fn name(&self) -> &str {
        self.sim.name()
    }
}

/// Engine + simulated buses + manual clock.
#[derive(Debug)]
pub struct Rig {
    /// The engine under test.
    pub engine: Engine,
    /// One simulated bus per engine bus.
    pub buses: Vec<TapBus>,
    /// The clock the simulated buses read (the engine reads none: the rig hands it every time).
    pub clock: Arc<ManualClock>,
    /// The states of the last cycle.
    pub states: Vec<JointState>,
    period: Duration,
}

impl Rig {
    /// A rig for `settings`; `sims[b]` are the simulated joints on bus `b` (their node ids must match the
    /// settings). The clock starts at 1 s.
    ///
    /// # Errors
    /// [`RigError`] if the engine or a simulated joint refuses its configuration.
    pub fn new(settings: &EngineSettings, sims: Vec<Vec<SimJointConfig>>) -> Result<Self, RigError> {
        let clock = Arc::new(ManualClock::new(Nanos::from_secs(1)));
        let dyn_clock: Arc<dyn Clock> = clock.clone();
        let engine = Engine::new(&settings.validate()?);
        let mut buses = Vec::with_capacity(sims.len());
        for (b, joints) in sims.into_iter().enumerate() {
            let joints = joints
                .into_iter()
                .map(SimJoint::new)
                .collect::<Result<Vec<_>, _>>()?;
            buses.push(TapBus::new(SimBus::with_name(
                &format!("sim{b}"),
                dyn_clock.clone(),
                joints,
            )));
        }
        let states = vec![JointState::ZERO; settings.joints.len()];
        Ok(Self {
            engine,
            buses,
            clock,
            states,
            period: settings.period,
        })
    }

    /// One joint on one bus.
    ///
    /// # Errors
    /// As [`Rig::new`].
    pub fn single(joint: JointSettings, sim: SimJointConfig, period: Duration) -> Result<Self, RigError> {
        let rx_window = period / 2;
        let settings = EngineSettings {
            period,
            rx_window,
            joints: vec![joint],
            overrun_budget: OverrunBudget::DEFAULT,
        };
        Self::new(&settings, vec![vec![sim]])
    }

    /// The time of the next cycle.
    #[must_use]
    pub fn now(&self) -> Nanos {
        self.clock.now()
    }

    /// Run one cycle at the current time, then move the clock to the next period.
    pub fn step(&mut self) -> CycleReport {
        let now = self.clock.now();
        let report = self.cycle(now);
        self.clock.set(now.saturating_add_duration(self.period));
        report
    }

    /// One cycle at `now`, as the daemon's RT loop runs it, with the wait replaced by clock jumps (see the
    /// module docs); the clock ends where the cycle's receive ended.
    fn cycle(&mut self, now: Nanos) -> CycleReport {
        self.engine.begin(now, &mut self.buses);
        let mut at = now;
        // Bounded like the RT loop: a bus that keeps delivering cannot hold the cycle.
        for _ in 0..self.engine.expected_frames() + 8 {
            let mut got = 0;
            for (b, bus) in self.buses.iter_mut().enumerate() {
                got += self.engine.read_bus(at, b, bus);
            }
            let Some(deadline) = self.engine.poll_deadline() else {
                break;
            };
            let next = self.buses.iter().filter_map(|b| b.sim.next_event_at()).min();
            match next {
                Some(t) if t > at && t <= deadline => {
                    self.clock.set(t);
                    at = t;
                }
                // Nothing due later in the window: the wait would run to the deadline. More pending now
                // (beyond one drain's bound): drain again.
                _ if got > 0 => {}
                _ => {
                    at = deadline;
                    break;
                }
            }
        }
        self.engine.finish(at, &mut self.buses, &mut self.states)
    }

    /// A late wake-up, as the daemon's cycle timer reports it: the thread wakes `periods` periods after the
    /// current cycle's due time, runs that cycle, finds its next due times passed and reports the overrun; the
    /// `periods` cycles in between never run (the clock ends on the next due time after the stall).
    pub fn stall(&mut self, periods: u32) -> CycleReport {
        let late = self.period * periods;
        self.clock.advance_by(late);
        let woke = self.clock.now();
        let report = self.cycle(woke);
        let late_ns = u64::try_from(late.as_nanos()).unwrap_or(u64::MAX);
        self.engine.record_overrun(woke, late_ns, u64::from(periods));
        self.clock.set(woke.saturating_add_duration(self.period));
        report
    }

    /// Run `n` cycles.
    pub fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }

    /// Apply `command` to joint `joint` now (between cycles, as the daemon's command ring does).
    ///
    /// # Errors
    /// The engine's rejection.
    pub fn command(&mut self, joint: usize, command: Command) -> Result<(), RejectReason> {
        let now = self.clock.now();
        self.engine.handle_command(now, joint, &command)
    }

    /// The last state of joint `joint`.
    #[must_use]
    pub fn state(&self, joint: usize) -> JointState {
        self.states.get(joint).copied().unwrap_or(JointState::ZERO)
    }

    /// The simulated bus `b`.
    pub fn sim(&mut self, b: usize) -> Option<&mut SimBus> {
        self.buses.get_mut(b).map(|t| &mut t.sim)
    }

    /// Cycles per second.
    #[must_use]
    pub fn rate_hz(&self) -> f64 {
        1.0 / self.period.as_secs_f64()
    }
}

/// What one move did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveMetrics {
    /// Largest excursion past the target, % of the move (0 if none).
    pub overshoot_pct: f64,
    /// Time from the move command until the position stays within ±[`SETTLING_BAND`] of the move around the
    /// target, s; `None` if it had not settled by the end of the run.
    pub settling_time_s: Option<f64>,
    /// Largest |i_q| commanded, A.
    pub max_abs_iq_a: f64,
    /// Largest |following error| (setpoint − position), rad.
    pub max_following_error_rad: f64,
    /// Position error (target − position) half-way through the run, rad.
    pub mid_error_rad: f64,
    /// Position error at the end of the run, rad.
    pub final_error_rad: f64,
    /// The current noise at hold: rms of i_q about its mean from [`HOLD_FROM_S`] after the command to the end
    /// of the run, A (what sensor noise through K_r and the observer turns into current; NaN for a run
    /// shorter than that).
    pub hold_iq_rms_a: f64,
    /// Faults latched at any time during the run.
    pub faults: FaultBits,
}

/// Overshoot and settling of a recorded move (`t` in s since the command, positions in rad) from `start` to
/// `target`.
#[must_use]
pub fn analyse(samples: &[(f64, f64)], start: f64, target: f64) -> (f64, Option<f64>) {
    let span = target - start;
    let dir = span.signum();
    let band = SETTLING_BAND * span.abs();
    let overshoot = samples
        .iter()
        .map(|&(_, p)| dir * (p - target))
        .fold(0.0_f64, f64::max);
    let last_out = samples.iter().rposition(|&(_, p)| (p - target).abs() > band);
    let settling = match last_out {
        None => samples.first().map(|&(t, _)| t),
        Some(i) if i + 1 < samples.len() => samples.get(i + 1).map(|&(t, _)| t),
        Some(_) => None,
    };
    (100.0 * overshoot / span.abs(), settling)
}

/// The paper's experiment on one joint: enable, home at 0, move to 3π/2 rad, record `run` of motion.
///
/// # Errors
/// [`RigError`] if the rig cannot be built or the script is rejected.
pub fn paper_move(
    joint: JointSettings,
    sim: SimJointConfig,
    period: Duration,
    run: Duration,
) -> Result<MoveMetrics, RigError> {
    let mut rig = Rig::single(joint, sim, period)?;
    rig.run(5);
    rig.command(0, Command::Enable).map_err(RigError::Rejected)?;
    rig.command(0, Command::SetZero { position_rad: 0.0 })
        .map_err(RigError::Rejected)?;
    rig.run(5);
    let start = rig.state(0).position_rad;
    rig.command(
        0,
        Command::MoveTo {
            target: MoveTarget::Absolute(PAPER_MOVE_RAD),
            max_velocity_rad_s: None,
            max_acceleration_rad_s2: None,
        },
    )
    .map_err(RigError::Rejected)?;
    let t0 = rig.now();
    let cycles = (run.as_secs_f64() * rig.rate_hz()).round() as usize;
    let mut samples = Vec::with_capacity(cycles);
    let mut hold_iq = Vec::with_capacity(cycles);
    let mut max_iq = 0.0_f64;
    let mut max_fe = 0.0_f64;
    let mut faults = FaultBits::empty();
    for _ in 0..cycles {
        let t = rig.now().saturating_sub(t0).as_secs_f64();
        rig.step();
        let s = rig.state(0);
        samples.push((t, s.position_rad));
        if t >= HOLD_FROM_S {
            hold_iq.push(s.iq_command_a);
        }
        max_iq = max_iq.max(s.iq_command_a.abs());
        max_fe = max_fe.max(s.following_error_rad.abs());
        faults.insert(s.faults);
    }
    let (overshoot_pct, settling_time_s) = analyse(&samples, start, PAPER_MOVE_RAD);
    let final_error_rad = samples.last().map_or(f64::NAN, |&(_, p)| PAPER_MOVE_RAD - p);
    let mid_error_rad = samples
        .get(samples.len() / 2)
        .map_or(f64::NAN, |&(_, p)| PAPER_MOVE_RAD - p);
    Ok(MoveMetrics {
        hold_iq_rms_a: rms_about_mean(&hold_iq),
        overshoot_pct,
        settling_time_s,
        max_abs_iq_a: max_iq,
        max_following_error_rad: max_fe,
        mid_error_rad,
        final_error_rad,
        faults,
    })
}

/// Root mean square of `x` about its mean (NaN for an empty slice).
#[must_use]
pub fn rms_about_mean(x: &[f64]) -> f64 {
    #[allow(clippy::cast_precision_loss)]
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// The two oil cases of the experiment (rtd-model's, shared with the configuration's `[joint.sim] oil_loss`).
pub use rtd_model::oil::OilCase;

/// The `--sim` wrist joint with the nominal feedforward for `oil` (K_d known to the feedforward).
#[must_use]
pub fn wrist_settings(oil: OilCase) -> JointSettings {
    let mut s = JointSettings::paper_wrist("wrist");
    s.model.oil_damping_nms_per_rad = oil.oil_damping(s.model.gear_ratio);
    s
}

/// The simulated joint for `oil`: nominal if `plant` is `None`, else plant number `plant` of the seeded
/// ±20 % ensemble (J, k_t, k_b drawn with seed `plant`, as `JointParams::sample`).
#[must_use]
pub fn wrist_sim(oil: OilCase, plant: Option<u64>) -> SimJointConfig {
    let base = JointParams::paper_nominal();
    let base = base.with_oil_damping(oil.oil_damping(base.gear_ratio));
    SimJointConfig {
        params: base,
        uncertainty_rel: if plant.is_some() { 0.2 } else { 0.0 },
        seed: plant.unwrap_or(0),
        ..SimJointConfig::default()
    }
}
