//! The `DaemonInfo` message tools read once: schema, period, bus names and the joints' ids and limits.

use rtd_ipc_types::{DaemonInfo, FixedStr, JointInfo, MAX_BUSES, MAX_JOINTS};

use crate::config::Config;

/// Builds the info message of a validated config (names were checked to fit by the config).
#[must_use]
pub fn daemon_info(cfg: &Config, start_ns: u64) -> Box<DaemonInfo> {
    let mut info = Box::new(DaemonInfo::EMPTY);
    info.pid = std::process::id();
    info.period_ns = u64::try_from(cfg.period().as_nanos()).unwrap_or(u64::MAX);
    info.start_t_ns = start_ns;
    info.bus_count = u16::try_from(cfg.buses().len().min(MAX_BUSES)).unwrap_or(0);
    info.joint_count = u16::try_from(cfg.joints().len().min(MAX_JOINTS)).unwrap_or(0);
    for (slot, bus) in info.bus_names.iter_mut().zip(cfg.buses()) {
        *slot = FixedStr::new(&bus.name).unwrap_or_default();
    }
    for (slot, j) in info.joints.iter_mut().zip(cfg.joints()) {
        let s = &j.settings;
        *slot = JointInfo {
            name: FixedStr::new(&s.name).unwrap_or_default(),
            bus: u8::try_from(s.bus).unwrap_or(u8::MAX),
            resolver_node: s.resolver_node,
            motor_node: s.motor_node,
            gear_ratio: s.model.gear_ratio,
            position_min_rad: s.limits.position_min_rad,
            position_max_rad: s.limits.position_max_rad,
            velocity_max_rad_s: s.limits.velocity_rad_s,
            acceleration_max_rad_s2: s.limits.acceleration_rad_s2,
            current_max_a: s.limits.current_a,
            following_error_min_rad: s.following_error.floor_rad,
            torque_constant_nm_per_a: s.model.torque_constant_nm_per_a,
            ..JointInfo::ZERO
        };
    }
    info
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sim_default_is_described() {
        let cfg = Config::sim_default().unwrap();
        let info = daemon_info(&cfg, 42);
        assert_eq!(
            (info.period_ns, info.start_t_ns, info.joint_count, info.bus_count),
            (1_000_000, 42, 1, 1)
        );
        assert_eq!(info.joint_index("wrist"), Some(0));
        let j = &info.joints()[0];
        assert_eq!(
            (
                j.resolver_node,
                j.motor_node,
                j.gear_ratio,
                j.current_max_a,
                j.torque_constant_nm_per_a
            ),
            (1, 2, 80.0, 10.0, 0.132)
        );
        assert_eq!(info.bus_names()[0].to_string(), "sim0");
    }
}
