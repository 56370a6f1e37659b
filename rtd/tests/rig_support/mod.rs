//! The set-ups the `engine_*` tests share on the deterministic rig (`rtd::rig::Rig`): a joint on the default
//! simulated joint at 1 kHz with its first frames in, then enabled, and homed where a test asks. Each test file
//! keeps what is its own (its settings, its commands).
#![allow(dead_code)] // each test binary uses a different subset

use core::time::Duration;

use rtd::engine::JointSettings;
use rtd::rig::Rig;
use rtd_ipc_types::Command;
use rtd_joint_sim::SimJointConfig;

/// `settings` on the default simulated joint, 1 ms period, after 3 cycles (the first frames are in).
pub fn rig_with(settings: JointSettings) -> Rig {
    let mut rig = Rig::single(settings, SimJointConfig::default(), Duration::from_millis(1)).unwrap();
    rig.run(3);
    rig
}

/// The paper's wrist ([`JointSettings::paper_wrist`]), after 3 cycles.
pub fn wrist() -> Rig {
    rig_with(JointSettings::paper_wrist("j"))
}

/// `settings`, enabled, unhomed, 3 cycles on.
pub fn enabled_unhomed_with(settings: JointSettings) -> Rig {
    let mut rig = rig_with(settings);
    rig.command(0, Command::Enable).unwrap();
    rig.run(3);
    rig
}

/// `settings`, enabled and homed so that it reads `position_rad` where it stands, 3 cycles on.
pub fn enabled_homed_with(settings: JointSettings, position_rad: f64) -> Rig {
    let mut rig = rig_with(settings);
    rig.command(0, Command::Enable).unwrap();
    rig.command(0, Command::SetZero { position_rad }).unwrap();
    rig.run(3);
    rig
}

/// The paper's wrist, enabled and homed at 0.
pub fn enabled_homed() -> Rig {
    enabled_homed_with(JointSettings::paper_wrist("j"), 0.0)
}
