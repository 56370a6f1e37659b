//! rtd-ros2: ROS 2 without linking ROS. A ROS 2 machine running `rmw_zenoh_cpp` sees rtd's joints on Zenoh:
//! `/joint_states` (`sensor_msgs/msg/JointState`), a status topic (`diagnostic_msgs/msg/DiagnosticArray`), and
//! a `trajectory_msgs/msg/JointTrajectory` subscription whose trajectories become rtd's setpoint stream.
//!
//! - [`rmw`]: rmw_zenoh's conventions as strings and bytes: topic key expressions, liveliness tokens, QoS,
//!   the sample attachment.
//! - [`cdr`]: CDR (XCDR1, little endian) writing and reading.
//! - [`msg`]: the three messages and their RIHS01 type hashes.
//! - [`plan`]: a trajectory checked against the joints' limits and interpolated at the daemon's period.
//! - [`status`]: the diagnostic statuses of the joints and of the last trajectory.
//! - [`node`]: a ROS 2 node, its publishers and subscriptions, on a Zenoh session.
//!
//! rtd-bridge (`--ros2`) wires these to the daemon's iceoryx2 services; see `docs/ros2.md`. Not here: the
//! daemon's services, claims and the per-cycle streaming loop (the bridge), services, actions, parameters.

pub mod cdr;
pub mod msg;
pub mod node;
pub mod plan;
pub mod rmw;
pub mod status;
