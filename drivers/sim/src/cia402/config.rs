//! Configuration of one simulated CiA 402 drive: its node, the physics (the same `rtd-model` joint as
//! the paper's boards drive), its scaling objects, and the fault knobs.

use crate::config::DisturbanceConfig;
use rtd_model::JointParams;
use rtd_model::current_loop::CurrentLoopConfig;
use serde::{Deserialize, Serialize};

/// Everything that defines one simulated drive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimDriveConfig {
    /// CANopen node id, 1..=127 (default 5).
    pub node: u8,
    /// Physical parameters of the joint (default: the paper's nominal joint).
    pub params: JointParams,
    /// The drive's current loop (default: the paper board's 5 ms-settling lag, 10 A limit).
    pub current_loop: CurrentLoopConfig,
    /// Joint position at start, rad.
    pub initial_position_rad: f64,
    /// Constant disturbance torques, N·m.
    pub disturbance: DisturbanceConfig,
    /// Encoder increments per motor revolution (0x608F:01; default 65536, the paper's 16-bit resolver).
    pub increments_per_motor_rev: u32,
    /// The motor's rated torque, mN·m (0x6076; default 132 = k_t × 1 A, so 1 ‰ is 1 mA of i_q).
    pub rated_torque_mnm: u32,
    /// Delay from the SYNC to the TPDOs, ns (default 0).
    pub reply_latency_ns: u64,
    /// Apply an RPDO as it arrives instead of at the next SYNC (CiA 301's synchronous RPDO, the
    /// default `false`, adds one period between the master's command and its action).
    pub rpdo_on_receipt: bool,
    /// CSP: the drive's own position loop, proportional gain, A per joint rad (default 40).
    pub csp_kp_a_per_rad: f64,
    /// CSP/CSV: its velocity gain, A per joint rad/s (default 1.5).
    pub kv_a_per_rad_s: f64,
    /// Fault knobs (default: all off).
    pub faults: DriveFaultKnobs,
}

impl Default for SimDriveConfig {
    fn default() -> Self {
        SimDriveConfig {
            node: 5,
            params: JointParams::paper_nominal(),
            current_loop: CurrentLoopConfig::default(),
            initial_position_rad: 0.0,
            disturbance: DisturbanceConfig::default(),
            increments_per_motor_rev: 65536,
            rated_torque_mnm: 132,
            reply_latency_ns: 0,
            rpdo_on_receipt: false,
            csp_kp_a_per_rad: 40.0,
            kv_a_per_rad_s: 1.5,
            faults: DriveFaultKnobs::default(),
        }
    }
}

/// Test levers of a drive. Each is off by default; they may change at run time
/// ([`super::SimDrive::faults_mut`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriveFaultKnobs {
    /// Abort every SDO write to this object (index, sub-index) with `sdo_abort_code`.
    pub sdo_abort_object: Option<(u16, u8)>,
    /// The abort code of `sdo_abort_object` (default 0 means 0x06090030, invalid value).
    pub sdo_abort_code: u32,
    /// The heartbeat producer stops (the drive keeps running otherwise).
    pub heartbeat_stopped: bool,
    /// Raise this EMCY error code once (the drive goes to "fault", sends the EMCY, cuts the torque);
    /// the knob clears itself once raised. 0 = off.
    pub emcy_error_code: u16,
    /// A fault that stays while set: the drive goes to "fault" with this error code and a fault reset
    /// is refused until it is cleared. 0 = off.
    pub persistent_error_code: u16,
    /// Drop out of "operation enabled" to "switch on disabled" once (no EMCY: a drive that disables
    /// itself); clears itself.
    pub drop_out_of_operation: bool,
    /// Leave out TPDO1 in every n-th SYNC (0 = off).
    pub skip_tpdo_every_nth: u32,
}
