//! `sensor_msgs/msg/JointState`, written from rtd's state: one message for every joint of one cycle.
//!
//! Positions (rad) and velocities (rad/s) are the joint side's measured values; the effort is the joint's
//! output torque, N·m: k_t · i_q (measured) · gear ratio, with k_t and the ratio from the daemon's info (the
//! joint's configuration), never a constant of this crate. No gear efficiency or friction is taken off.

use rtd_ipc_types::{DaemonInfo, StateSample};

use super::time::{Header, Time};
use crate::cdr::CdrWriter;

/// A joint state message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Stamp and frame (empty).
    pub header: Header,
    /// Joint names, in the daemon's joint order.
    pub name: Vec<String>,
    /// Positions, rad.
    pub position: Vec<f64>,
    /// Velocities, rad/s.
    pub velocity: Vec<f64>,
    /// Output torques, N·m.
    pub effort: Vec<f64>,
}

impl JointState {
    /// The message of one state sample, stamped `stamp`. Joints past the info's joint count are left out.
    pub fn from_state(info: &DaemonInfo, state: &StateSample, stamp: Time) -> Self {
        let joints = info.joints().iter().zip(state.joints());
        let n = joints.len();
        let mut msg = Self {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            name: Vec::with_capacity(n),
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            effort: Vec::with_capacity(n),
        };
        for (j, s) in joints {
            msg.name.push(j.name.as_str().unwrap_or("?").to_owned());
            msg.position.push(s.position_rad);
            msg.velocity.push(s.velocity_rad_s);
            msg.effort
                .push(j.torque_constant_nm_per_a * s.iq_measured_a * j.gear_ratio);
        }
        msg
    }

    /// The CDR payload.
    pub fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(64 + self.name.len() * 64);
        self.header.write(&mut w);
        w.string_seq(&self.name);
        w.f64_seq(&self.position);
        w.f64_seq(&self.velocity);
        w.f64_seq(&self.effort);
        w.finish()
    }
}

#[cfg(test)]
mod tests {
    use rtd_ipc_types::FixedStr;

    use super::*;

    #[test]
    fn effort_is_kt_times_iq_times_the_ratio_of_each_joint() {
        let mut info = DaemonInfo::EMPTY;
        info.joint_count = 2;
        for (i, (name, kt, ratio)) in [("wrist", 0.132, 80.0), ("elbow", 0.2, 100.0)]
            .into_iter()
            .enumerate()
        {
            info.joints[i].name = FixedStr::new(name).unwrap();
            info.joints[i].torque_constant_nm_per_a = kt;
            info.joints[i].gear_ratio = ratio;
        }
        let mut state = StateSample::ZERO;
        state.joint_count = 2;
        state.joints[0].iq_measured_a = 2.0;
        state.joints[0].iq_command_a = 9.0; // the command is not the effort
        state.joints[1].iq_measured_a = -1.5;
        state.joints[1].position_rad = 0.5;
        let msg = JointState::from_state(&info, &state, Time::from_nanos(1_500_000_000));
        assert_eq!(msg.name, ["wrist", "elbow"]);
        assert_eq!(msg.position, [0.0, 0.5]);
        assert!((msg.effort[0] - 0.132 * 2.0 * 80.0).abs() < 1e-12);
        assert!((msg.effort[1] + 0.2 * 1.5 * 100.0).abs() < 1e-12);
        assert_eq!(
            msg.header.stamp,
            Time {
                sec: 1,
                nanosec: 500_000_000
            }
        );
    }
}
