//! The ROS 2 messages rtd speaks, in CDR: what each field is, how it is written or read, and each type's
//! names and RIHS01 hash, once ([`RosType`]).
//!
//! - [`JointState`] (`sensor_msgs/msg/JointState`, written): the joints' positions, velocities and efforts.
//! - [`JointTrajectory`] (`trajectory_msgs/msg/JointTrajectory`, read): a planner's waypoints.
//! - [`DiagnosticArray`] (`diagnostic_msgs/msg/DiagnosticArray`, written): each joint's mode and faults, and the
//!   bridge's verdict on the last trajectory.
//!
//! The hashes are REP-2016's RIHS01 (SHA-256 of the type description, referenced types included) for ROS 2
//! Jazzy's definitions, embedded rather than computed: `tests/rosbags.rs` checks each against rosbags'
//! `typestore.hash_rihs01`, so a wrong one fails the build's tests. Not here: other message types, bounded or
//! big-endian encodings.

mod diagnostic;
mod joint_state;
mod time;
mod trajectory;

pub use diagnostic::{DiagnosticArray, DiagnosticStatus, KeyValue, Level};
pub use joint_state::JointState;
pub use time::{Duration, Header, Time};
pub use trajectory::{JointTrajectory, JointTrajectoryPoint};

/// A ROS 2 message type as rmw_zenoh names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RosType {
    /// The ROS name, `package/msg/Type` (what `ros2 topic info` prints).
    pub name: &'static str,
    /// The DDS name CDR types go by, `package::msg::dds_::Type_` (in key expressions and tokens).
    pub dds_name: &'static str,
    /// The RIHS01 type hash, `RIHS01_<64 hex digits>`.
    pub hash: &'static str,
}

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: RosType = RosType {
    name: "sensor_msgs/msg/JointState",
    dds_name: "sensor_msgs::msg::dds_::JointState_",
    hash: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
};

/// `trajectory_msgs/msg/JointTrajectory`.
pub const JOINT_TRAJECTORY: RosType = RosType {
    name: "trajectory_msgs/msg/JointTrajectory",
    dds_name: "trajectory_msgs::msg::dds_::JointTrajectory_",
    hash: "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
};

/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY: RosType = RosType {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    dds_name: "diagnostic_msgs::msg::dds_::DiagnosticArray_",
    hash: "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
};

/// Every type this crate speaks (for the hash test and the docs).
pub const ALL: [RosType; 3] = [JOINT_STATE, JOINT_TRAJECTORY, DIAGNOSTIC_ARRAY];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_the_ros_names() {
        for t in ALL {
            let mut parts = t.name.split('/');
            let (pkg, kind, ty) = (
                parts.next().unwrap(),
                parts.next().unwrap(),
                parts.next().unwrap(),
            );
            assert_eq!(t.dds_name, format!("{pkg}::{kind}::dds_::{ty}_"));
            assert!(
                t.hash.starts_with("RIHS01_") && t.hash.len() == 7 + 64,
                "{}",
                t.hash
            );
        }
    }
}
