//! The payload of [`crate::service::SETPOINT`]: a planner's setpoints for one cycle, every joint it streams in one
//! sample.
//!
//! A planner holds a joint's stream first (the [`crate::CommandKind::StreamClaim`] command, answered with a typed
//! reason when another planner holds it), then publishes one [`SetpointSample`] per cycle, tagged with its
//! [`SetpointSample::client_id`] (the same id its command requests carry) and with the [`crate::StateSample::seq`] it
//! answers. The daemon's RT cycle takes the newest sample each cycle and applies, for every joint in
//! [`SetpointSample::joint_mask`] that this client holds, the joint's entry. A sample for a joint the client does not
//! hold is refused and counted (`JointCanCounters::setpoints_refused`), not applied. A stream that stops past its
//! timeout decelerates the joint to rest and holds it.
//!
//! What it does not do: carry discrete commands (enable, moves, homing: those are request-response), or say whether
//! a setpoint was applied (the daemon's counters and the state stream do).

use iceoryx2::prelude::ZeroCopySend;

use crate::{MAX_JOINTS, SCHEMA_VERSION};

/// One joint's setpoint of one cycle, joint side.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.JointSetpoint.v1")]
#[repr(C)]
pub struct JointSetpoint {
    /// Position setpoint, rad (finite).
    pub position_rad: f64,
    /// Velocity setpoint (feedforward), rad/s (finite).
    pub velocity_rad_s: f64,
    /// Acceleration setpoint (feedforward), rad/s²; NaN = none (0).
    pub acceleration_rad_s2: f64,
    /// Torque feedforward at the joint, N·m, added to the loop's output through the motor constant; NaN = none.
    pub torque_ff_nm: f64,
}

const _: () = assert!(core::mem::size_of::<JointSetpoint>() == 32);

impl JointSetpoint {
    /// All zero (acceleration and torque given as 0).
    pub const ZERO: Self = Self {
        position_rad: 0.0,
        velocity_rad_s: 0.0,
        acceleration_rad_s2: 0.0,
        torque_ff_nm: 0.0,
    };

    /// A position and velocity setpoint without acceleration or torque feedforward.
    pub const fn new(position_rad: f64, velocity_rad_s: f64) -> Self {
        Self {
            position_rad,
            velocity_rad_s,
            acceleration_rad_s2: f64::NAN,
            torque_ff_nm: f64::NAN,
        }
    }
}

/// A planner's setpoints of one cycle (2 088 bytes).
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("rtd.SetpointSample.v1")]
#[repr(C)]
pub struct SetpointSample {
    /// The planner's [`SCHEMA_VERSION`]; the daemon refuses (and counts) samples of another.
    pub schema_version: u32,
    /// Stream timeout, ms, `1..=`[`crate::MAX_STREAM_TIMEOUT_MS`]; 0 = each joint's configured timeout.
    pub timeout_ms: u32,
    /// The planner's id: the [`crate::CommandRequest::client_id`] that holds the joints' streams (non-zero).
    pub client_id: u64,
    /// The [`crate::StateSample::seq`] this sample answers: the daemon applies it in the cycle after that one, and
    /// counts it late if it lands later (`JointCanCounters::setpoints_late`).
    pub answers_seq: u64,
    /// The planner's own counter, +1 per sample (for the planner's and a recorder's bookkeeping).
    pub planner_seq: u64,
    /// Bit `j` set: `joints[j]` is a setpoint for joint index `j`; other entries are ignored.
    pub joint_mask: u64,
    /// Setpoints by joint index.
    pub joints: [JointSetpoint; MAX_JOINTS],
}

const _: () = assert!(core::mem::size_of::<SetpointSample>() == 40 + 32 * MAX_JOINTS);
const _: () = assert!(MAX_JOINTS <= 64, "joint_mask is a u64");

impl SetpointSample {
    /// No joints, from client 0 (which holds no stream: set [`SetpointSample::client_id`]).
    pub const ZERO: Self = Self {
        schema_version: SCHEMA_VERSION,
        timeout_ms: 0,
        client_id: 0,
        answers_seq: 0,
        planner_seq: 0,
        joint_mask: 0,
        joints: [JointSetpoint::ZERO; MAX_JOINTS],
    };

    /// An empty sample of `client_id` answering state `answers_seq`.
    pub const fn new(client_id: u64, answers_seq: u64) -> Self {
        Self {
            client_id,
            answers_seq,
            ..Self::ZERO
        }
    }

    /// Sets joint `joint`'s setpoint and its bit in the mask; `false` (nothing changed) past [`MAX_JOINTS`].
    pub fn set(&mut self, joint: usize, setpoint: JointSetpoint) -> bool {
        match self.joints.get_mut(joint) {
            Some(slot) => {
                *slot = setpoint;
                self.joint_mask |= 1 << joint;
                true
            }
            None => false,
        }
    }

    /// Joint `joint`'s setpoint if the mask has it.
    pub fn get(&self, joint: usize) -> Option<&JointSetpoint> {
        if joint < 64 && self.joint_mask & (1 << joint) != 0 {
            self.joints.get(joint)
        } else {
            None
        }
    }

    /// The joints of the mask with their setpoints, in index order.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &JointSetpoint)> + '_ {
        self.joints
            .iter()
            .enumerate()
            .filter(|(j, _)| self.joint_mask & (1 << j) != 0)
    }
}

impl Default for SetpointSample {
    fn default() -> Self {
        Self::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_get_and_iter_follow_the_mask() {
        let mut s = SetpointSample::new(7, 41);
        assert!(s.set(2, JointSetpoint::new(1.0, 0.5)));
        assert!(s.set(63, JointSetpoint::new(-1.0, 0.0)));
        assert!(!s.set(64, JointSetpoint::ZERO));
        assert_eq!(s.get(2).map(|j| j.position_rad), Some(1.0));
        assert!(s.get(1).is_none());
        assert!(s.get(64).is_none());
        assert_eq!(s.iter().map(|(j, _)| j).collect::<Vec<_>>(), vec![2, 63]);
        assert_eq!(s.joint_mask, (1 << 2) | (1 << 63));
    }
}
