//! The info message: the daemon's [`DaemonInfo`] (names, limits, period) with its live buses and joints.
//!
//! Layout after the header: `schema_version, pid` (u32), `period_ns, start_t_ns` (u64), the bus names (a
//! list of strings), the joints (a list of: `name` string, `bus, resolver_node, motor_node` u8, then
//! `gear_ratio, position_min_rad, position_max_rad, velocity_max_rad_s, acceleration_max_rad_s2,
//! current_max_a, following_error_min_rad` f64).

use rtd_ipc_types::{DaemonInfo, FixedStr, JointInfo, MAX_BUSES, MAX_JOINTS};

use super::codec::{Reader, Writer};
use super::{Kind, WireError};

/// Encode `info` into `buf`.
pub fn encode_info(info: &DaemonInfo, buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf, Kind::Info);
    w.u32(info.schema_version);
    w.u32(info.pid);
    w.u64(info.period_ns);
    w.u64(info.start_t_ns);
    w.len(info.bus_names().len());
    for b in info.bus_names() {
        w.str(b.as_str().unwrap_or("?"));
    }
    w.len(info.joints().len());
    for j in info.joints() {
        w.str(j.name.as_str().unwrap_or("?"));
        w.u8(j.bus);
        w.u8(j.resolver_node);
        w.u8(j.motor_node);
        for v in [
            j.gear_ratio,
            j.position_min_rad,
            j.position_max_rad,
            j.velocity_max_rad_s,
            j.acceleration_max_rad_s2,
            j.current_max_a,
            j.following_error_min_rad,
        ] {
            w.f64(v);
        }
    }
}

fn name<const N: usize>(s: &str, field: &'static str) -> Result<FixedStr<N>, WireError> {
    FixedStr::new(s).map_err(|_| WireError::Value {
        field,
        value: s.len() as u64,
    })
}

/// Decode an info message.
///
/// # Errors
/// [`WireError`] for anything but a complete info message whose names fit their fields.
pub fn decode_info(data: &[u8]) -> Result<DaemonInfo, WireError> {
    let mut r = Reader::new(data, Kind::Info)?;
    let mut info = DaemonInfo::EMPTY;
    info.schema_version = r.u32()?;
    info.pid = r.u32()?;
    info.period_ns = r.u64()?;
    info.start_t_ns = r.u64()?;
    let buses = r.len(MAX_BUSES, "bus_count")?;
    info.bus_count = buses as u16;
    for slot in info.bus_names.iter_mut().take(buses) {
        *slot = name(r.str("bus name")?, "bus name")?;
    }
    let joints = r.len(MAX_JOINTS, "joint_count")?;
    info.joint_count = joints as u16;
    for j in info.joints.iter_mut().take(joints) {
        *j = JointInfo::ZERO;
        j.name = name(r.str("joint name")?, "joint name")?;
        j.bus = r.u8()?;
        j.resolver_node = r.u8()?;
        j.motor_node = r.u8()?;
        j.gear_ratio = r.f64()?;
        j.position_min_rad = r.f64()?;
        j.position_max_rad = r.f64()?;
        j.velocity_max_rad_s = r.f64()?;
        j.acceleration_max_rad_s2 = r.f64()?;
        j.current_max_a = r.f64()?;
        j.following_error_min_rad = r.f64()?;
    }
    r.finish()?;
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn info_round_trips_and_a_too_long_name_is_refused() {
        let mut info = DaemonInfo::EMPTY;
        info.pid = 77;
        info.period_ns = 1_000_000;
        info.bus_count = 1;
        info.bus_names[0] = FixedStr::new("can0").unwrap();
        info.joint_count = 2;
        for (i, j) in info.joints.iter_mut().take(2).enumerate() {
            j.name = FixedStr::new(["wrist", "elbow"][i]).unwrap();
            j.gear_ratio = 100.0;
            j.position_min_rad = -1.0;
            j.position_max_rad = 7.0;
            j.following_error_min_rad = 0.05;
        }
        let mut buf = Vec::new();
        encode_info(&info, &mut buf);
        assert_eq!(decode_info(&buf), Ok(info));
        // A 40-byte joint name (the field holds 32).
        let mut w = Writer::new(&mut buf, Kind::Info);
        w.u32(3);
        w.u32(1);
        w.u64(1);
        w.u64(1);
        w.len(0);
        w.len(1);
        w.str(&"x".repeat(40));
        assert!(matches!(
            decode_info(&buf),
            Err(WireError::Value {
                field: "joint name",
                ..
            })
        ));
    }
}
