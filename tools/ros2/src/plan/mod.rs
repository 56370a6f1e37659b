//! A `JointTrajectory` made into rtd's setpoint stream: checked as a whole, interpolated at the daemon's
//! period, within each joint's limits from the daemon's info.
//!
//! [`Plan::new`] checks the message (names known and unique, one entry per joint in each point's vectors,
//! finite values, increasing times, a zero stamp), puts a knot at t = 0 where each joint's setpoint is (unless
//! the first point is at 0, which must then be within the daemon's jump tolerance of it), and builds one
//! [`Segment`] per joint and interval: quintic when every point gives accelerations, cubic Hermite otherwise.
//! When no point gives velocities, each interior knot gets the mean of its two neighbouring chord slopes, or
//! 0 where they differ in sign (no overshoot past a turning point), and the last point is at rest. Then every
//! sample the daemon would get, one per period up to the end, is checked against the soft position limits
//! and the velocity and acceleration limits; the first sample outside one rejects the whole trajectory with
//! its [`Rejection`]. [`Plan::fill`] gives the setpoints of time t (what is played is what was checked).
//!
//! The interpolation itself is rtd-control's ([`rtd_control::spline`]). Not here: streaming (claims, one
//! sample per state: the bridge), efforts (not used), time scaling of a trajectory that is too fast.

mod reject;

use rtd_control::profile::Sample;
use rtd_control::spline::Segment;
use rtd_ipc_types::{DaemonInfo, JointInfo, JointSetpoint, SetpointSample, StateSample};

pub use reject::{Quantity, Rejection};

use crate::msg::JointTrajectory;

/// The longest trajectory played, s.
pub const MAX_DURATION_S: f64 = 3600.0;

/// Relative slack on the limit checks (rounding in the polynomial's evaluation).
const SLACK: f64 = 1e-9;

/// A checked trajectory, ready to be played.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Joint indices, in the message's order.
    joints: Vec<u16>,
    /// Knot times, s; `knots[0] == 0`.
    knots: Vec<f64>,
    /// `segments[joint][interval]`.
    segments: Vec<Vec<Segment>>,
}

fn point_field(values: &[f64], point: usize, field: &'static str, n: usize) -> Result<bool, Rejection> {
    if values.is_empty() && field != "positions" {
        return Ok(false);
    }
    if values.len() != n {
        return Err(Rejection::Length {
            point,
            field,
            len: values.len(),
            expected: n,
        });
    }
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Rejection::NonFinite {
            point,
            field,
            index,
            value,
        });
    }
    Ok(true)
}

fn resolve(traj: &JointTrajectory, info: &DaemonInfo) -> Result<Vec<u16>, Rejection> {
    if traj.joint_names.is_empty() {
        return Err(Rejection::Empty("joint names"));
    }
    let mut joints: Vec<u16> = Vec::with_capacity(traj.joint_names.len());
    for name in &traj.joint_names {
        let j = info
            .joint_index(name)
            .ok_or_else(|| Rejection::UnknownJoint(name.clone()))?;
        if joints.contains(&j) {
            return Err(Rejection::DuplicateJoint(name.clone()));
        }
        joints.push(j);
    }
    Ok(joints)
}

/// Each point's vectors, values and time; whether velocities and accelerations are given.
fn check_points(traj: &JointTrajectory, n: usize) -> Result<(bool, bool), Rejection> {
    let (mut with_vel, mut with_acc) = (None, None);
    let mut previous_s = 0.0;
    for (i, p) in traj.points.iter().enumerate() {
        point_field(&p.positions, i, "positions", n)?;
        let v = point_field(&p.velocities, i, "velocities", n)?;
        let a = point_field(&p.accelerations, i, "accelerations", n)?;
        if *with_vel.get_or_insert(v) != v {
            return Err(Rejection::Mixed {
                point: i,
                field: "velocities",
            });
        }
        if *with_acc.get_or_insert(a) != a || (a && !v) {
            return Err(Rejection::Mixed {
                point: i,
                field: "accelerations",
            });
        }
        let t_s = p.time_from_start.as_secs_f64();
        if !(t_s > previous_s || (i == 0 && t_s == 0.0)) {
            return Err(Rejection::Time {
                point: i,
                t_s,
                previous_s,
            });
        }
        previous_s = t_s;
    }
    if previous_s > MAX_DURATION_S {
        return Err(Rejection::TooLong(previous_s));
    }
    Ok((with_vel == Some(true), with_acc == Some(true)))
}

/// Knot velocities when the trajectory gives none: see the module's docs.
fn estimated_velocity(times: &[f64], pos: &[f64], k: usize, v_start: f64) -> f64 {
    if k == 0 {
        return v_start;
    }
    let (Some(&t), Some(&p)) = (times.get(k), pos.get(k)) else {
        return 0.0;
    };
    let (Some(&t_next), Some(&p_next)) = (times.get(k + 1), pos.get(k + 1)) else {
        return 0.0;
    };
    let (t_prev, p_prev) = (times[k - 1], pos[k - 1]);
    let (before, after) = ((p - p_prev) / (t - t_prev), (p_next - p) / (t_next - t));
    if before * after > 0.0 {
        0.5 * (before + after)
    } else {
        0.0
    }
}

impl Plan {
    /// Checks `traj` against the daemon's joints (`info`) and where they are (`state`), and builds the plan.
    ///
    /// # Errors
    /// The first [`Rejection`] found.
    pub fn new(traj: &JointTrajectory, info: &DaemonInfo, state: &StateSample) -> Result<Self, Rejection> {
        let stamp = traj.header.stamp;
        if !stamp.is_zero() {
            return Err(Rejection::StartTime {
                sec: stamp.sec,
                nanosec: stamp.nanosec,
            });
        }
        let joints = resolve(traj, info)?;
        if traj.points.is_empty() {
            return Err(Rejection::Empty("points"));
        }
        let n = joints.len();
        let (with_vel, with_acc) = check_points(traj, n)?;
        let starts_at_zero = traj.points[0].time_from_start.as_secs_f64() == 0.0;
        let mut knots = Vec::with_capacity(traj.points.len() + 1);
        if !starts_at_zero {
            knots.push(0.0);
        }
        knots.extend(traj.points.iter().map(|p| p.time_from_start.as_secs_f64()));
        if knots.len() < 2 {
            return Err(Rejection::Empty("point after the start"));
        }

        let mut segments = Vec::with_capacity(n);
        for (column, &j) in joints.iter().enumerate() {
            let ji = &info.joints()[usize::from(j)];
            let js = state.joint(usize::from(j)).copied().unwrap_or_default();
            let setpoint = Sample {
                pos: js.setpoint_position_rad,
                vel: js.setpoint_velocity_rad_s,
                acc: 0.0,
            };
            let name = || ji.name.as_str().unwrap_or("?").to_owned();
            let mut samples: Vec<Sample> = Vec::with_capacity(knots.len());
            if starts_at_zero {
                let first = traj.points[0].positions[column];
                if (first - setpoint.pos).abs() > ji.following_error_min_rad {
                    return Err(Rejection::Start {
                        joint: name(),
                        start_rad: first,
                        setpoint_rad: setpoint.pos,
                        tolerance_rad: ji.following_error_min_rad,
                    });
                }
            } else {
                samples.push(setpoint);
            }
            for p in &traj.points {
                samples.push(Sample {
                    pos: p.positions[column],
                    vel: if with_vel { p.velocities[column] } else { f64::NAN },
                    acc: if with_acc { p.accelerations[column] } else { 0.0 },
                });
            }
            if !with_vel {
                let pos: Vec<f64> = samples.iter().map(|s| s.pos).collect();
                for (k, s) in samples.iter_mut().enumerate() {
                    s.vel = estimated_velocity(&knots, &pos, k, setpoint.vel);
                }
            }
            if let Some(last) = samples.last()
                && (last.vel != 0.0 || last.acc != 0.0)
            {
                return Err(Rejection::EndsMoving {
                    joint: name(),
                    velocity_rad_s: last.vel,
                });
            }
            let joint_segments = knots
                .windows(2)
                .zip(samples.windows(2))
                .map(|(t, s)| {
                    let h = t[1] - t[0];
                    if with_acc {
                        Segment::quintic(h, s[0], s[1])
                    } else {
                        Segment::hermite(h, s[0], s[1])
                    }
                })
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| Rejection::Interpolation {
                    joint: name(),
                    reason: e.to_string(),
                })?;
            segments.push(joint_segments);
        }
        let plan = Self {
            joints,
            knots,
            segments,
        };
        plan.check(info, info.period_ns)?;
        Ok(plan)
    }

    /// Every period's sample against each joint's limits.
    fn check(&self, info: &DaemonInfo, period_ns: u64) -> Result<(), Rejection> {
        let period = (period_ns.max(1) as f64) * 1e-9;
        let steps = (self.duration_s() / period).ceil() as u64;
        for (column, &j) in self.joints.iter().enumerate() {
            let ji = &info.joints()[usize::from(j)];
            for k in 0..=steps {
                let t = (k as f64 * period).min(self.duration_s());
                let s = self.sample(column, t);
                check_limits(ji, t, s)?;
            }
        }
        Ok(())
    }

    /// The joints the plan streams, by index.
    pub fn joints(&self) -> &[u16] {
        &self.joints
    }

    /// The plan's length, s (the last point's time).
    pub fn duration_s(&self) -> f64 {
        self.knots.last().copied().unwrap_or(0.0)
    }

    /// Joint `column`'s (in the message's order) position, velocity and acceleration at `t` s.
    pub fn sample(&self, column: usize, t: f64) -> Sample {
        let Some(segments) = self.segments.get(column) else {
            return Sample::default();
        };
        let interval = self
            .knots
            .partition_point(|&k| k <= t)
            .saturating_sub(1)
            .min(segments.len() - 1);
        segments[interval].sample(t - self.knots[interval])
    }

    /// Sets each of the plan's joints in `sample` to its setpoint at `t` s (held at the end after it).
    pub fn fill(&self, t: f64, sample: &mut SetpointSample) {
        for (column, &j) in self.joints.iter().enumerate() {
            let s = self.sample(column, t);
            sample.set(
                usize::from(j),
                JointSetpoint {
                    acceleration_rad_s2: s.acc,
                    ..JointSetpoint::new(s.pos, s.vel)
                },
            );
        }
    }
}

fn check_limits(ji: &JointInfo, t_s: f64, s: Sample) -> Result<(), Rejection> {
    let joint = || ji.name.as_str().unwrap_or("?").to_owned();
    let span = (ji.position_max_rad - ji.position_min_rad).abs().max(1.0);
    let limit = if s.pos < ji.position_min_rad - SLACK * span {
        Some((Quantity::Position, s.pos, ji.position_min_rad))
    } else if s.pos > ji.position_max_rad + SLACK * span {
        Some((Quantity::Position, s.pos, ji.position_max_rad))
    } else if s.vel.abs() > ji.velocity_max_rad_s * (1.0 + SLACK) {
        Some((Quantity::Velocity, s.vel, ji.velocity_max_rad_s))
    } else if s.acc.abs() > ji.acceleration_max_rad_s2 * (1.0 + SLACK) {
        Some((Quantity::Acceleration, s.acc, ji.acceleration_max_rad_s2))
    } else {
        None
    };
    match limit {
        Some((quantity, value, limit)) => Err(Rejection::Limit {
            joint: joint(),
            quantity,
            t_s,
            value,
            limit,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests;
