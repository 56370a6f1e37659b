//! `trajectory_msgs/msg/JointTrajectory`, read from a planner: joint names and timed waypoints.
//!
//! Only decoding: what each field means for rtd (which are required, how the times count) is the planner's
//! (`crate::plan`) to judge.

use super::time::{Duration, Header};
use crate::cdr::{CdrError, CdrReader};

/// One waypoint. Each non-empty vector has one entry per joint name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointTrajectoryPoint {
    /// Positions, rad.
    pub positions: Vec<f64>,
    /// Velocities, rad/s (empty: not given).
    pub velocities: Vec<f64>,
    /// Accelerations, rad/s² (empty: not given).
    pub accelerations: Vec<f64>,
    /// Efforts, N·m (empty: not given; rtd does not use them).
    pub effort: Vec<f64>,
    /// When this point is to be reached, from the trajectory's start.
    pub time_from_start: Duration,
}

/// A joint trajectory message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointTrajectory {
    /// Stamp (zero: start now) and frame.
    pub header: Header,
    /// The joints the points are for, by name.
    pub joint_names: Vec<String>,
    /// The waypoints, in time order.
    pub points: Vec<JointTrajectoryPoint>,
}

impl JointTrajectory {
    /// Decodes a CDR payload.
    ///
    /// # Errors
    /// [`CdrError`] naming the field that does not fit.
    pub fn from_cdr(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let header = Header::read(&mut r)?;
        let joint_names = r.string_seq("joint_names")?;
        // A point is at least 4 counts and a duration: 24 bytes.
        let n = r.count("points", 24)?;
        let mut points = Vec::with_capacity(n);
        for _ in 0..n {
            points.push(JointTrajectoryPoint {
                positions: r.f64_seq("points.positions")?,
                velocities: r.f64_seq("points.velocities")?,
                accelerations: r.f64_seq("points.accelerations")?,
                effort: r.f64_seq("points.effort")?,
                time_from_start: Duration::read(&mut r, "points.time_from_start")?,
            });
        }
        Ok(Self {
            header,
            joint_names,
            points,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_payload_is_an_error_naming_the_field() {
        // Header (stamp, empty frame id), one joint name, then the payload ends inside the points' count.
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend_from_slice(&[0; 8]); // stamp
        bytes.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0, 0]); // frame_id "" (length 1, NUL, pad)
        bytes.extend_from_slice(&[1, 0, 0, 0, 2, 0, 0, 0, b'j', 0]); // ["j"]
        let err = JointTrajectory::from_cdr(&bytes).unwrap_err();
        assert!(
            matches!(err, CdrError::Truncated { field: "points", .. }),
            "{err}"
        );
    }
}
