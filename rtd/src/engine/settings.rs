//! Validated-at-startup settings the engine is built from.
//!
//! The shell converts the TOML configuration into these types (and the `--sim` default comes from
//! [`EngineSettings::paper_sim`]); [`EngineSettings::validate`] (in [`super::valid`]) checks every rule the
//! engine relies on and hands [`super::Engine::new`] the validated type.
//! The joint's model is rtd-model's [`JointParams`] and its controller rtd-control's [`TransferFunction`], held
//! as they are: the paper's numbers are written once, there. This module holds plain data only: no parsing,
//! no I/O, and no physics or control math.

use core::time::Duration;

use rtd_control::TransferFunction;
use rtd_model::JointParams;

pub use super::cia402::DriveSettings;
pub use super::timing::OverrunBudget;

/// The lumped-disturbance observer (issue 8): an extended-state observer on the joint's nominal model
/// ([`JointSettings::model`]: J, k_t, k_b, I, K_d) whose disturbance estimate is
/// cancelled through the current command, on top of the feedback controller and the feedforward.
///
/// Discretized (zero-order hold) at the loop period when the engine is built; all three error poles at
/// `e^{−bandwidth·T}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverSettings {
    /// Add the observer's compensation `d̂/b` to the current command.
    pub enabled: bool,
    /// Observer bandwidth ω_o in rad/s, in `(0, π/period)` (the configuration checks it even while disabled).
    pub bandwidth_rad_s: f64,
}

impl ObserverSettings {
    /// The default bandwidth, rad/s: the one that meets the paper's figure on all 42 runs of
    /// `docs/robustness.md` with a 5 ms board current lag and resolver noise too, keeping a delay margin of
    /// about 4 periods at 1 kHz (600 rad/s misses one run with the slow current loop).
    pub const DEFAULT_BANDWIDTH_RAD_S: f64 = rtd_control::observer::DEFAULT_BANDWIDTH_RAD_S;

    /// On, at [`Self::DEFAULT_BANDWIDTH_RAD_S`]: the simulated wrist's ([`JointSettings::paper_wrist`],
    /// `config/sim.toml`), whose board current loop is the known lag. A configuration without a
    /// `[joint.observer]` section gets [`Self::off`] (`docs/robustness.md`, "The default").
    #[must_use]
    pub const fn paper_default() -> Self {
        Self {
            enabled: true,
            bandwidth_rad_s: Self::DEFAULT_BANDWIDTH_RAD_S,
        }
    }

    /// Off (K_r and the feedforward alone), with the default bandwidth kept for when it is switched on.
    #[must_use]
    pub const fn off() -> Self {
        Self {
            enabled: false,
            bandwidth_rad_s: Self::DEFAULT_BANDWIDTH_RAD_S,
        }
    }
}

/// The motion profile moves are planned with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ProfileShape {
    /// Trapezoidal velocity: bounded velocity and acceleration.
    Trapezoid,
    /// Jerk-limited (S-curve): bounded velocity, acceleration and jerk.
    JerkLimited {
        /// Jerk bound in rad/s³ (> 0).
        jerk_rad_s3: f64,
    },
}

/// Per-joint limits, joint side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Soft lower position limit in rad (joint side, after homing); must be < `position_max_rad`.
    pub position_min_rad: f64,
    /// Soft upper position limit in rad (joint side, after homing).
    pub position_max_rad: f64,
    /// Velocity bound in rad/s (> 0) for moves, jog and streams.
    pub velocity_rad_s: f64,
    /// Acceleration bound in rad/s² (> 0) for moves, jog, streams and the stop ramp.
    pub acceleration_rad_s2: f64,
    /// Current bound |i_q| in A (> 0): the controller output saturates here.
    pub current_a: f64,
    /// How far an unhomed joint's reference may go either way from the position the joint started at, rad
    /// (> 0, at most `position_max_rad − position_min_rad`): the soft limits need homing, this bounds relative
    /// moves and jogs before it.
    pub unhomed_travel_rad: f64,
}

impl JointLimits {
    /// The default unhomed travel: half a joint turn, or the width of the soft limits if that is less. Enough
    /// to find a reference by hand or by a relative move; it keeps a joint whose position is unknown from
    /// winding its cables or driving through more than half a turn before it is homed.
    #[must_use]
    pub fn default_unhomed_travel_rad(position_min_rad: f64, position_max_rad: f64) -> f64 {
        core::f64::consts::PI.min(position_max_rad - position_min_rad)
    }
}

/// Following-error fault threshold: `floor_rad + per_speed_s · speed`, where `speed` is the peak |reference
/// velocity| decaying with `engine::safety::SPEED_ENVELOPE_DECAY_S` (so the threshold relaxes to the floor
/// over a few seconds after a move instead of at its end).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FollowingErrorSettings {
    /// Threshold at rest in rad (> 0).
    pub floor_rad: f64,
    /// Extra threshold per unit of reference speed, in rad per rad/s = s (≥ 0).
    pub per_speed_s: f64,
}

/// One joint: where its boards are and how it is controlled.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSettings {
    /// Human-readable joint name (unique; used in logs and the state file only, never in the cycle).
    pub name: String,
    /// Index of the joint's bus in the `buses` slice given to [`super::Engine::cycle`].
    pub bus: usize,
    /// CAN node id of the resolver decoder board (1..=127).
    pub resolver_node: u8,
    /// CAN node id of the motor control board (1..=127, different from the resolver's on the same bus).
    pub motor_node: u8,
    /// The joint's nominal model: the gear ratio I (motor turns per joint turn) the position is counted with,
    /// and the J, k_t, k_b and K_d the feedforward and the observer assume (`i_q_ff = (J I · acc + (k_b I +
    /// K_d) · vel) / k_t`, rtd-control). The paper's: [`JointParams::paper_nominal`] (K_d = 0, a dry joint).
    pub model: JointParams,
    /// Resolver mounting offset in rad on the motor shaft, subtracted from the decoded angle.
    pub resolver_offset_rad: f64,
    /// Position, velocity, acceleration and current limits.
    pub limits: JointLimits,
    /// Following-error fault threshold.
    pub following_error: FollowingErrorSettings,
    /// A resolver sample (or motor status) missing for longer than this latches a feedback fault.
    pub feedback_timeout: Duration,
    /// Jog deadman and setpoint-stream timeout: no refresh for longer than this and the joint ramps to rest.
    pub command_timeout: Duration,
    /// The current command saturated continuously for longer than this latches a fault.
    pub saturation_timeout: Duration,
    /// Feedback controller from position error (rad) to `i_q` (A), continuous; discretized (Tustin, f64) at the
    /// period when the settings are validated. The paper's: [`TransferFunction::paper_kr`].
    pub controller: TransferFunction,
    /// Add the nominal model's current feedforward ([`Self::model`]) to the feedback controller's output.
    pub feedforward: bool,
    /// Lumped-disturbance observer (on the nominal model).
    pub observer: ObserverSettings,
    /// Motion profile shape for moves.
    pub profile: ProfileShape,
    /// Watchdog the motor board applies to every command frame, in ms (> 0): no command for this long and the
    /// board disables itself (the second line of defence behind the engine's own fault reaction).
    pub watchdog_ms: u16,
    /// The motor board's nominal DC bus voltage range, V (`min < max`): a health frame outside it sets
    /// `WarningBits::BUS_VOLTAGE`. The board protects itself (under/over-voltage faults); this is the early sign.
    pub bus_voltage_range_v: (f64, f64),
    /// What drives the joint: the paper's boards (the default) or a CiA 402 drive.
    pub drive: DriveSettings,
}

impl JointSettings {
    /// The paper's wrist joint as simulated under `rtd --sim`: bus 0, resolver node 1, motor node 2, I = 80,
    /// K_r, nominal feedforward (K_d = 0), trapezoidal moves.
    ///
    /// Limits: 8 rad/s keeps the motor (640 rad/s) below the AD2S1210's 16-bit tracking rate (125 rev/s =
    /// 9.8 rad/s at the joint) with room for the velocity overshoot of plants that accelerate faster than the
    /// nominal one; 200 rad/s² (about 1.2 A of feedforward) makes the paper's 3π/2 move a 0.63 s trapezoid,
    /// which settles within ±0.5 % in 0.61 s on the nominal plant (`docs/robustness.md`); 10 A is
    /// `rtd-model`'s default board limit. Following error 0.05 rad + 0.1 s × speed (see
    /// [`FollowingErrorSettings`]) keeps the ±20 % ensemble fault-free.
    #[must_use]
    pub fn paper_wrist(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            bus: 0,
            resolver_node: 1,
            motor_node: 2,
            model: JointParams::paper_nominal(),
            resolver_offset_rad: 0.0,
            limits: JointLimits {
                position_min_rad: -10.0,
                position_max_rad: 10.0,
                velocity_rad_s: 8.0,
                acceleration_rad_s2: 200.0,
                current_a: 10.0,
                unhomed_travel_rad: JointLimits::default_unhomed_travel_rad(-10.0, 10.0),
            },
            following_error: FollowingErrorSettings {
                floor_rad: 0.05,
                per_speed_s: 0.1,
            },
            feedback_timeout: Duration::from_millis(10),
            command_timeout: Duration::from_millis(100),
            saturation_timeout: Duration::from_millis(500),
            controller: TransferFunction::paper_kr(),
            feedforward: true,
            observer: ObserverSettings::paper_default(),
            profile: ProfileShape::Trapezoid,
            watchdog_ms: 20,
            bus_voltage_range_v: (40.0, 56.0),
            drive: DriveSettings::Boards,
        }
    }
}

/// Everything the engine is built from; [`Self::validate`] turns it into what [`super::Engine::new`] takes.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineSettings {
    /// Control period (> 0). Default 1 ms.
    pub period: Duration,
    /// How long, from the start of a cycle, the engine waits for the boards' frames after sending SYNC
    /// (> 0, < `period`). Frames arriving later are counted as late and used in the next cycle.
    pub rx_window: Duration,
    /// The joints, at most `rtd_ipc_types::MAX_JOINTS`; their order is the order of the `JointState`s.
    pub joints: Vec<JointSettings>,
    /// Overruns of the loop tolerated within a window before every joint latches the `timing` fault.
    pub overrun_budget: OverrunBudget,
}

impl EngineSettings {
    /// The `rtd --sim` default: the paper's single wrist joint at 1 kHz, frames awaited for 0.5 ms.
    #[must_use]
    pub fn paper_sim() -> Self {
        Self {
            period: Duration::from_millis(1),
            rx_window: Duration::from_micros(500),
            joints: vec![JointSettings::paper_wrist("wrist")],
            overrun_budget: OverrunBudget::DEFAULT,
        }
    }
}
