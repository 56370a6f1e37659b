//! Daemon and joint metadata for tools ([`crate::service::INFO`], published once with history 1).
//!
//! Names and limits travel here, once, so the per-cycle [`crate::StateSample`] holds numbers only.

use iceoryx2::prelude::ZeroCopySend;

use crate::{FixedStr, MAX_BUSES, MAX_JOINTS, SCHEMA_VERSION};

/// Capacity of a joint name, bytes of UTF-8.
pub const JOINT_NAME_LEN: usize = 32;

/// Capacity of a bus name, bytes of UTF-8 (Linux IFNAMSIZ).
pub const BUS_NAME_LEN: usize = 16;

/// One configured joint, as tools need it. Joint-side units.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.JointInfo.v2")]
#[repr(C)]
pub struct JointInfo {
    /// Joint name from the configuration (unique within the daemon).
    pub name: FixedStr<JOINT_NAME_LEN>,
    /// Index into [`DaemonInfo::bus_names`].
    pub bus: u8,
    /// CAN node id of the resolver board, 1..=127.
    pub resolver_node: u8,
    /// CAN node id of the motor board, 1..=127.
    pub motor_node: u8,
    /// Must be zero.
    pub reserved: [u8; 5],
    /// Gear ratio, motor turns per joint turn (> 0).
    pub gear_ratio: f64,
    /// Lower soft position limit, rad.
    pub position_min_rad: f64,
    /// Upper soft position limit, rad.
    pub position_max_rad: f64,
    /// Velocity limit, rad/s (> 0).
    pub velocity_max_rad_s: f64,
    /// Acceleration limit, rad/s² (> 0).
    pub acceleration_max_rad_s2: f64,
    /// Current limit, A (> 0).
    pub current_max_a: f64,
    /// Following-error threshold floor (at rest), rad.
    pub following_error_min_rad: f64,
    /// Motor torque constant k_t, N·m/A (motor side): the joint's output torque is k_t · i_q · `gear_ratio`.
    pub torque_constant_nm_per_a: f64,
}

const _: () = assert!(core::mem::size_of::<JointInfo>() == 104);

impl JointInfo {
    /// Unnamed, all zero.
    pub const ZERO: Self = Self {
        name: FixedStr::EMPTY,
        bus: 0,
        resolver_node: 0,
        motor_node: 0,
        reserved: [0; 5],
        gear_ratio: 0.0,
        position_min_rad: 0.0,
        position_max_rad: 0.0,
        velocity_max_rad_s: 0.0,
        acceleration_max_rad_s2: 0.0,
        current_max_a: 0.0,
        following_error_min_rad: 0.0,
        torque_constant_nm_per_a: 0.0,
    };
}

impl Default for JointInfo {
    fn default() -> Self {
        Self::ZERO
    }
}

/// What a running daemon is: schema, period, buses and joints.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.DaemonInfo.v2")]
#[repr(C)]
pub struct DaemonInfo {
    /// The daemon's [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Process id of the daemon.
    pub pid: u32,
    /// Control period, ns.
    pub period_ns: u64,
    /// Start time, ns on CLOCK_MONOTONIC.
    pub start_t_ns: u64,
    /// Valid entries of `joints`, `0..=MAX_JOINTS`.
    pub joint_count: u16,
    /// Valid entries of `bus_names`, `0..=MAX_BUSES`.
    pub bus_count: u16,
    /// Must be zero.
    pub reserved: [u8; 4],
    /// Bus (interface) names; `bus_names[..bus_count]` are meaningful.
    pub bus_names: [FixedStr<BUS_NAME_LEN>; MAX_BUSES],
    /// Joints in index order; `joints[..joint_count]` are meaningful.
    pub joints: [JointInfo; MAX_JOINTS],
}

const _: () = assert!(core::mem::size_of::<DaemonInfo>() == 32 + BUS_NAME_LEN * MAX_BUSES + 104 * MAX_JOINTS);

impl DaemonInfo {
    /// This schema, no buses, no joints.
    pub const EMPTY: Self = Self {
        schema_version: SCHEMA_VERSION,
        pid: 0,
        period_ns: 0,
        start_t_ns: 0,
        joint_count: 0,
        bus_count: 0,
        reserved: [0; 4],
        bus_names: [FixedStr::EMPTY; MAX_BUSES],
        joints: [JointInfo::ZERO; MAX_JOINTS],
    };

    /// The valid joints (count clamped to capacity).
    pub fn joints(&self) -> &[JointInfo] {
        let n = usize::from(self.joint_count).min(MAX_JOINTS);
        self.joints.get(..n).unwrap_or(&[])
    }

    /// The valid bus names (count clamped to capacity).
    pub fn bus_names(&self) -> &[FixedStr<BUS_NAME_LEN>] {
        let n = usize::from(self.bus_count).min(MAX_BUSES);
        self.bus_names.get(..n).unwrap_or(&[])
    }

    /// Index of the joint called `name`, if any (for tools that take names on their command line).
    pub fn joint_index(&self, name: &str) -> Option<u16> {
        self.joints()
            .iter()
            .position(|j| j.name.as_str() == Ok(name))
            .and_then(|i| u16::try_from(i).ok())
    }
}

impl Default for DaemonInfo {
    fn default() -> Self {
        Self::EMPTY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_lookup_by_name() {
        let mut info = DaemonInfo::EMPTY;
        info.joint_count = 2;
        info.joints[0].name = FixedStr::new("shoulder").unwrap();
        info.joints[1].name = FixedStr::new("wrist").unwrap();
        info.joints[2].name = FixedStr::new("ghost").unwrap(); // past joint_count
        assert_eq!(info.joint_index("wrist"), Some(1));
        assert_eq!(info.joint_index("ghost"), None);
        assert_eq!(info.joints().len(), 2);
    }
}
