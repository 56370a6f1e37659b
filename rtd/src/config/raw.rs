//! The TOML file as written: serde types with `deny_unknown_fields` and units in the key names.
//!
//! Nothing here is checked beyond TOML types; `validate` turns a [`RawConfig`] into a `Config` and reports
//! every violation. Optional keys are `Option`s here and get their defaults during validation, so the
//! defaults live in one place (`validate`) and `--print-default-config` shows a file that spells them out.
//!
//! Arrays are bounded while they are read ([`bounded`]): a list longer than any valid configuration can
//! hold (controller coefficients beyond rtd-control's `MAX_ORDER`, more CPUs than a CPU set holds) is
//! refused before anything iterates over it. The file's size is bounded before parsing (`super::MAX_FILE_BYTES`).

use core::fmt;
use core::marker::PhantomData;

use serde::Deserialize;
use serde::de::{Deserializer, SeqAccess, Visitor};

/// Most coefficients of a controller polynomial: rtd-control's `MAX_ORDER` + 1.
pub const MAX_TF_COEFFICIENTS: usize = rtd_control::MAX_ORDER + 1;
/// Most entries of `rt.cpu_affinity`: the size of the kernel's CPU set (`CPU_SETSIZE`).
pub const MAX_CPU_AFFINITY: usize = 1024;

/// The whole file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// Control period, µs. Default 1000.
    pub period_us: Option<u64>,
    /// Receive window after SYNC, µs. Default: half the period.
    pub rx_window_us: Option<u64>,
    /// Homing state file, an absolute path (`config::check_state_file`). Default: one file per instance in
    /// the user's or the service's state directory (`persist::file::default_path`).
    pub state_file: Option<String>,
    /// Real-time settings.
    #[serde(default)]
    pub rt: RawRt,
    /// The CAN buses.
    #[serde(default, rename = "bus")]
    pub buses: Vec<RawBus>,
    /// The joints.
    #[serde(default, rename = "joint")]
    pub joints: Vec<RawJoint>,
    /// rtd as the CANopen master of the buses with CiA 402 drives.
    pub canopen: Option<RawCanopen>,
}

/// `[canopen]`: rtd's node id and heartbeat on buses with CiA 402 drives, and the drives' consumer time for it.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCanopen {
    /// rtd's node id, 1..=127. Default 127.
    pub master_node: Option<i64>,
    /// rtd's heartbeat producer time, ms. Default 10.
    pub heartbeat_ms: Option<i64>,
    /// Each drive's consumer time for rtd's heartbeat (0x1016), ms. Default 5 × heartbeat_ms.
    pub drive_timeout_ms: Option<i64>,
}

/// `[rt]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRt {
    /// SCHED_FIFO priority 1..=99. Default 80.
    pub priority: Option<i64>,
    /// CPUs the RT thread is pinned to (at most [`MAX_CPU_AFFINITY`]). Default: none (no pinning).
    #[serde(default, deserialize_with = "bounded_option::<_, MAX_CPU_AFFINITY, _>")]
    pub cpu_affinity: Option<Vec<i64>>,
    /// `fail` or `warn` when SCHED_FIFO or mlockall is refused. Default `fail`, `warn` under `--sim`.
    pub strictness: Option<RawStrictness>,
    /// Lock all memory. Default true.
    pub lock_memory: Option<bool>,
    /// Overruns of the loop tolerated within `overrun_window_ms`; one more faults every joint. Default 6.
    pub overrun_budget: Option<i64>,
    /// The sliding window of `overrun_budget` and `overrun_stall_ms`, ms. Default 50.
    pub overrun_window_ms: Option<f64>,
    /// Stalled time tolerated within `overrun_window_ms` (the overruns' lateness summed), ms; more faults every
    /// joint. Default half the window (25).
    pub overrun_stall_ms: Option<f64>,
}

/// `rt.strictness`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RawStrictness {
    /// Exit when an RT setting is refused.
    Fail,
    /// Continue, labelled degraded.
    Warn,
}

/// `[[bus]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBus {
    /// Unique bus name, referenced by `joint.bus`.
    pub name: String,
    /// Nominal bit rate, bit/s. Default 1 000 000 (the joint boards' rate).
    pub bitrate_bit_s: Option<u64>,
    /// How frames reach the bus.
    pub transport: RawTransport,
}

/// `bus.transport`: `{ kind = "socketcan", interface = "can0" }`, `{ kind = "udp", bind = "...", remote =
/// "..." }` (CAN over UDP in cannelloni's format), `{ kind = "tcp", listen | connect = "..." }` (cannelloni's TCP
/// mode) or `{ kind = "sim", ... }`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RawTransport {
    /// A Linux SocketCAN interface.
    Socketcan {
        /// Interface name, e.g. `can0` (at most 15 bytes).
        interface: String,
    },
    /// CAN frames in UDP datagrams, cannelloni's format (a gateway, cannelloni, or `joint-sim --udp-*`).
    Udp {
        /// Local address to bind, `IP:PORT` (e.g. `0.0.0.0:20000`).
        bind: String,
        /// The peer's address, `IP:PORT`: datagrams go there, and only the peer's are received.
        remote: String,
        /// `"per-frame"` (default: one datagram per frame) or `"until-flush"` (one datagram per cycle).
        batching: Option<String>,
        /// Largest datagram sent, bytes (18..=65507). Default 1472 (an Ethernet MTU, like cannelloni).
        max_datagram: Option<i64>,
    },
    /// CAN over one TCP connection in cannelloni's TCP mode (python-can's `can-cannelloni`, cannelloni `-C`):
    /// rtd listens and accepts one peer, or connects to one.
    Tcp {
        /// Local address to listen on for the one peer, `IP:PORT` (rtd as cannelloni's TCP server).
        listen: Option<String>,
        /// The peer's address, `IP:PORT` (rtd as the client).
        connect: Option<String>,
        /// How long startup waits for the peer and its banner, ms (1..=600000). Default 10000.
        timeout_ms: Option<i64>,
    },
    /// Simulated joints in-process (rtd-joint-sim's SimBus); the plants come from each joint's `[joint.sim]`.
    Sim {
        /// Seed of the simulated boards' noise. Default 1.
        seed: Option<u64>,
        /// Resolver motor-angle noise, standard deviation in rad (rtd-model's resolver noise). Default 0.
        resolver_noise_rad: Option<f64>,
    },
}

/// `[[joint]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawJoint {
    /// Unique joint name (1..=31 bytes).
    pub name: String,
    /// Name of the joint's bus.
    pub bus: String,
    /// Resolver board node id, 1..=127 (the paper's boards; not with a `cia402` drive).
    pub resolver_node: Option<i64>,
    /// Motor board node id, 1..=127 (the paper's boards; not with a `cia402` drive).
    pub motor_node: Option<i64>,
    /// What drives the joint: `{ kind = "boards" }` (the default: `resolver_node`, `motor_node`) or
    /// `{ kind = "cia402", node = 5, ... }`.
    pub drive: Option<RawDrive>,
    /// Gear ratio I (motor turns per joint turn).
    pub gear_ratio: f64,
    /// Resolver mounting offset on the motor shaft, rad. Default 0.
    pub resolver_offset_rad: Option<f64>,
    /// Motor board command watchdog, ms. Default 20.
    pub watchdog_ms: Option<i64>,
    /// Lowest DC bus voltage the motor board may report without a warning, V. Default 40.
    pub bus_voltage_min_v: Option<f64>,
    /// Highest DC bus voltage the motor board may report without a warning, V. Default 56.
    pub bus_voltage_max_v: Option<f64>,
    /// Feedback (resolver/motor status) timeout, ms. Default 10.
    pub feedback_timeout_ms: Option<f64>,
    /// Jog deadman / setpoint-stream timeout, ms. Default 100.
    pub command_timeout_ms: Option<f64>,
    /// Current saturated continuously for longer than this is a fault, ms. Default 500.
    pub saturation_timeout_ms: Option<f64>,
    /// Limits (all required).
    pub limits: RawLimits,
    /// Following-error threshold. Default floor 0.05 rad, 0.02 s per rad/s.
    pub following_error: Option<RawFollowingError>,
    /// Feedback controller. Default the paper's K_r.
    pub controller: Option<RawController>,
    /// Current feedforward from the nominal model. Default on, the paper's nominal values, K_d = 0.
    pub feedforward: Option<RawFeedforward>,
    /// Motion profile. Default trapezoid.
    pub profile: Option<RawProfile>,
    /// Lumped-disturbance observer. Left out: off. A section: on unless `enabled = false`, 800 rad/s (at most
    /// 1/period).
    pub observer: Option<RawObserver>,
    /// The simulated plant, for joints on a `sim` bus only.
    pub sim: Option<RawSimJoint>,
}

/// `joint.drive`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RawDrive {
    /// The paper's resolver board and motor board (`resolver_node`, `motor_node`).
    Boards,
    /// A CANopen CiA 402 servo drive.
    Cia402 {
        /// CANopen node id, 1..=127.
        node: i64,
        /// `"cst"` (default: rtd's loop sends target torque) or `"csp"` (the drive closes the loop).
        mode: Option<String>,
        /// The drive's EDS file: the mapped objects must exist there and be mappable.
        eds: Option<String>,
        /// Position actual value counts per motor turn.
        counts_per_turn: i64,
        /// Motor rated torque (0x6076), N·m: torques are per mille of it.
        rated_torque_nm: f64,
        /// Heartbeat producer time written to the drive, ms. Default 10.
        heartbeat_ms: Option<i64>,
        /// No heartbeat for this long latches `drive-heartbeat-lost`, ms. Default 5 × heartbeat_ms.
        heartbeat_timeout_ms: Option<f64>,
        /// Consecutive cycles a TPDO may miss before `pdo-missing` latches. Default 1.
        pdo_miss_cycles: Option<i64>,
        /// From enable to "operation enabled" at most, ms (else `drive-state`). Default 100, at least 8 periods.
        enable_timeout_ms: Option<f64>,
    },
}

/// `[joint.limits]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLimits {
    /// Soft lower position limit, rad (joint side).
    pub position_min_rad: f64,
    /// Soft upper position limit, rad (joint side).
    pub position_max_rad: f64,
    /// Velocity bound, rad/s.
    pub max_velocity_rad_s: f64,
    /// Acceleration bound, rad/s².
    pub max_acceleration_rad_s2: f64,
    /// |i_q| bound, A.
    pub max_current_a: f64,
    /// How far an unhomed joint may move either way from where it started, rad. Default π, at most the width of
    /// the soft limits.
    pub unhomed_travel_rad: Option<f64>,
}

/// `[joint.following_error]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFollowingError {
    /// Threshold at rest, rad.
    pub floor_rad: f64,
    /// Extra threshold per rad/s of reference speed, s.
    pub per_speed_s: f64,
}

/// `[joint.controller]`: continuous transfer function from position error (rad) to i_q (A).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    /// Numerator coefficients, descending powers of s (at most [`MAX_TF_COEFFICIENTS`]).
    #[serde(deserialize_with = "bounded::<_, MAX_TF_COEFFICIENTS, _>")]
    pub numerator: Vec<f64>,
    /// Denominator coefficients, descending powers of s (at most [`MAX_TF_COEFFICIENTS`]).
    #[serde(deserialize_with = "bounded::<_, MAX_TF_COEFFICIENTS, _>")]
    pub denominator: Vec<f64>,
}

/// `[joint.feedforward]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFeedforward {
    /// Add the model's current feedforward. Default true.
    pub enabled: Option<bool>,
    /// J, kg·m². Default 9.6e-6.
    pub inertia_kgm2: Option<f64>,
    /// k_t, N·m/A. Default 0.132.
    pub torque_constant_nm_per_a: Option<f64>,
    /// k_b, N·m·s/rad. Default 2e-5.
    pub viscous_damping_nms_per_rad: Option<f64>,
    /// K_d, N·m·s/rad. Default 0.
    pub oil_damping_nms_per_rad: Option<f64>,
}

/// `[joint.profile]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RawProfile {
    /// Trapezoidal velocity profile.
    Trapezoid,
    /// Jerk-limited (S-curve) profile.
    JerkLimited {
        /// Jerk bound, rad/s³.
        jerk_rad_s3: f64,
    },
}

/// `[joint.observer]`: the lumped-disturbance observer on the feedforward's nominal model.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObserver {
    /// Add the observer's compensation to the current command. Default true (the section is written to use it).
    pub enabled: Option<bool>,
    /// Observer bandwidth, rad/s (all three error poles there), at most 1/period. Default 800, capped at 1/period.
    pub bandwidth_rad_s: Option<f64>,
}

/// `[joint.sim]`: the simulated joint's plant.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSimJoint {
    /// Oil-stirring loss: `none` (K_d = 0) or `rated-depth` (the model's K_d at 1000 m, 2 °C). Default `none`.
    pub oil_loss: Option<RawOilLoss>,
    /// Seed for drawing J, k_t, k_b within ±`uncertainty_rel`; absent = the paper's nominal plant.
    pub uncertainty_seed: Option<u64>,
    /// Index of the drawn plant for that seed. Default 0.
    pub uncertainty_index: Option<u32>,
    /// Relative uncertainty of J, k_t, k_b. Default 0.2 (the paper's ±20 %).
    pub uncertainty_rel: Option<f64>,
    /// Joint position at start, rad. Default 0.
    pub initial_position_rad: Option<f64>,
}

/// `joint.sim.oil_loss`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RawOilLoss {
    /// K_d = 0.
    None,
    /// The model's oil-stirring loss at the rated depth.
    RatedDepth,
}

/// A list of at most `MAX` elements: refused with its length and the bound as soon as element `MAX + 1`
/// is seen, so no later code iterates over an oversized list.
///
/// # Errors
/// The deserializer's, or `more than MAX elements, at most MAX are allowed here: shorten the list` (the
/// config's parse error adds the key's line).
pub fn bounded<'de, T, const MAX: usize, D>(deserializer: D) -> Result<Vec<T>, D::Error>
where
    T: Deserialize<'de>,
    D: Deserializer<'de>,
{
    deserializer.deserialize_seq(BoundedVisitor::<T, MAX>(PhantomData))
}

/// [`bounded`] for an optional key (with `#[serde(default)]`).
///
/// # Errors
/// As [`bounded`].
pub fn bounded_option<'de, T, const MAX: usize, D>(deserializer: D) -> Result<Option<Vec<T>>, D::Error>
where
    T: Deserialize<'de>,
    D: Deserializer<'de>,
{
    bounded::<T, MAX, D>(deserializer).map(Some)
}

struct BoundedVisitor<T, const MAX: usize>(PhantomData<T>);

impl<'de, T: Deserialize<'de>, const MAX: usize> Visitor<'de> for BoundedVisitor<T, MAX> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at most {MAX} elements (shorten the list)")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(MAX));
        while let Some(value) = seq.next_element()? {
            if out.len() == MAX {
                // The whole length when the format knows it (toml does not say), else "more than MAX".
                let len = seq
                    .size_hint()
                    .map_or_else(|| format!("more than {MAX}"), |rest| (MAX + 1 + rest).to_string());
                return Err(serde::de::Error::custom(format_args!(
                    "{len} elements, at most {MAX} are allowed here: shorten the list"
                )));
            }
            out.push(value);
        }
        Ok(out)
    }
}
