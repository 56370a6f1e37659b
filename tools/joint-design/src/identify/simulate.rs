//! The validation's experiment, in process: rtd-model's joint (plant, current loop, resolver with its
//! quantization and noise) in a position loop at 1 kHz, driven by the same [`ExcitationPlan`] that `jog excite`
//! streams through the daemon, recorded as a [`Series`] the way rtd-log records the daemon's state.
//!
//! The loop is a PD on the joint position with the nominal model's feedforward (the daemon runs K_r; any
//! stabilizing loop serves: the fit uses the measured signals, not the controller). Each cycle: the resolver
//! and the motor board are sampled at the cycle's start, the command is computed and reaches the board
//! `command_latency_s` later (quantized to 1 mA, as on the bus). Used by the tests and by
//! `examples/identify_sweep.rs` (the table in `docs/design.md`). What it does not do: run the daemon's engine
//! (an end-to-end run through `rtd --sim`, `rtd-log` and `jog excite` is not written yet).

use rtd_control::excitation::ExcitationPlan;
use rtd_model::current_loop::CurrentLoopConfig;
use rtd_model::resolver::{COUNTS_PER_TURN, RAD_PER_COUNT, Resolver, ResolverConfig};
use rtd_model::{JointModel, JointParams, PlantState};

use super::data::{Run, Series};

/// The experiment's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Experiment {
    /// The true joint.
    pub plant: JointParams,
    /// The true current loop.
    pub current_loop: CurrentLoopConfig,
    /// The resolver (quantization and noise).
    pub resolver: ResolverConfig,
    /// Seed of the resolver's noise.
    pub seed: u64,
    /// From the cycle's start to the command's arrival at the motor board, s.
    pub command_latency_s: f64,
    /// The control period, s.
    pub period_s: f64,
}

impl Experiment {
    /// The paper's joint, its 1.25 ms current lag, 2 LSB of resolver noise, 0.3 ms command latency, 1 kHz.
    #[must_use]
    pub fn paper(plant: JointParams, seed: u64) -> Self {
        Self {
            plant,
            current_loop: CurrentLoopConfig::default(),
            resolver: ResolverConfig {
                angle_noise_rad: 2.0 * RAD_PER_COUNT,
                ..ResolverConfig::default()
            },
            seed,
            command_latency_s: 3e-4,
            period_s: 1e-3,
        }
    }
}

/// Runs `plan` on the experiment's joint and records it.
///
/// # Errors
/// The model refuses the parameters.
pub fn run(e: &Experiment, plan: &ExcitationPlan) -> anyhow::Result<Series> {
    let mut joint = JointModel::new(e.plant, e.current_loop, PlantState::default())?;
    let mut resolver = Resolver::new(e.resolver, e.seed);
    let nominal = JointParams::paper_nominal();
    let ji = nominal.inertia_kgm2 * nominal.gear_ratio;
    let b = nominal.torque_constant_nm_per_a / ji;
    // PD at ω_n = 40 rad/s, ζ = 0.8 on the nominal plant.
    let (wn, zeta) = (40.0, 0.8);
    let (kp, kd) = (wn * wn / b, 2.0 * zeta * wn / b);
    let gear = e.plant.gear_ratio;
    let t = e.period_s;
    let steps = (plan.duration_s() / t).ceil() as usize + 200;
    let mut run = Run::default();
    let (mut last_raw, mut turns, mut last_pos) = (None::<u16>, 0i64, 0.0);
    for k in 0..steps {
        let tk = k as f64 * t;
        let s = joint.state();
        let reading = resolver.read(joint.motor_angle_rad(), joint.motor_velocity_rad_s());
        if let Some(prev) = last_raw {
            let d = i64::from(reading.angle_raw) - i64::from(prev);
            let counts = i64::from(COUNTS_PER_TURN);
            if d > counts / 2 {
                turns -= 1;
            } else if d < -counts / 2 {
                turns += 1;
            }
        }
        last_raw = Some(reading.angle_raw);
        let motor = (turns as f64) * core::f64::consts::TAU + f64::from(reading.angle_raw) * RAD_PER_COUNT;
        let pos = motor / gear;
        let vel_est = if k == 0 { 0.0 } else { (pos - last_pos) / t };
        last_pos = pos;
        let r = plan.at(tk);
        let ff = (ji * r.acc + nominal.viscous_damping_nms_per_rad * nominal.gear_ratio * r.vel)
            / nominal.torque_constant_nm_per_a;
        let cmd = ((ff + kp * (r.pos - pos) + kd * (r.vel - vel_est)) * 1000.0).round() / 1000.0;
        let measured = (joint.current_loop().output_a() * 1000.0).round() / 1000.0;
        let _ = s;
        run.push(tk, pos, cmd, measured);
        joint.advance(e.command_latency_s, 0.0);
        joint.set_current_command(cmd);
        joint.advance(t - e.command_latency_s, 0.0);
    }
    Ok(Series {
        joint: "sim".into(),
        period_s: t,
        gear_ratio: gear,
        runs: vec![run],
    })
}
