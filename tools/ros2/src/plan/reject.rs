//! Why a trajectory is refused, as a typed reason with the values a planner needs to fix it.

/// The quantity a limit bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Position (rad) against the soft limits.
    Position,
    /// Velocity (rad/s) against the velocity limit.
    Velocity,
    /// Acceleration (rad/s²) against the acceleration limit.
    Acceleration,
}

impl core::fmt::Display for Quantity {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Acceleration => "acceleration",
        })
    }
}

/// A trajectory refused as a whole: nothing of it is sent.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Rejection {
    /// `header.stamp` is not zero: only "start now" is supported.
    #[error("header.stamp is {sec} s {nanosec} ns: only 0 (start now) is supported")]
    StartTime {
        /// Seconds.
        sec: i32,
        /// Nanoseconds.
        nanosec: u32,
    },
    /// No joint names, or no points.
    #[error("the trajectory has no {0}")]
    Empty(&'static str),
    /// A name the daemon does not have.
    #[error("joint '{0}' is not one of the daemon's joints")]
    UnknownJoint(String),
    /// A name given twice.
    #[error("joint '{0}' is named twice")]
    DuplicateJoint(String),
    /// A point's vector has the wrong length (each has one entry per joint name, or, but for positions, none).
    #[error("point {point}: {field} has {len} entries, expected {expected}")]
    Length {
        /// Point index.
        point: usize,
        /// `positions`, `velocities`, `accelerations`.
        field: &'static str,
        /// Entries given.
        len: usize,
        /// Entries expected.
        expected: usize,
    },
    /// Some points give velocities (or accelerations) and others do not, or accelerations come without velocities.
    #[error(
        "point {point}: {field} must be given for every point or for none (and accelerations only with velocities)"
    )]
    Mixed {
        /// Point index.
        point: usize,
        /// The field.
        field: &'static str,
    },
    /// A NaN or infinite value.
    #[error("point {point}: {field}[{index}] is not finite ({value})")]
    NonFinite {
        /// Point index.
        point: usize,
        /// The field.
        field: &'static str,
        /// Entry (joint) index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Point times do not increase (the first may be 0).
    #[error("point {point}: time_from_start {t_s} s does not come after the previous point's {previous_s} s")]
    Time {
        /// Point index.
        point: usize,
        /// Its time, s.
        t_s: f64,
        /// The previous point's (or the start's, 0), s.
        previous_s: f64,
    },
    /// Longer than the bridge plays.
    #[error("the trajectory lasts {0} s, more than the {max} s played", max = super::MAX_DURATION_S)]
    TooLong(f64),
    /// A point at time 0 is not where the joint's setpoint is.
    #[error(
        "joint '{joint}' starts at {start_rad} rad but its setpoint is {setpoint_rad} rad (more than the \
         {tolerance_rad} rad the daemon takes as no jump): start at the setpoint or give the first point a time > 0"
    )]
    Start {
        /// Joint name.
        joint: String,
        /// The trajectory's first position.
        start_rad: f64,
        /// The joint's setpoint now.
        setpoint_rad: f64,
        /// The daemon's following-error floor.
        tolerance_rad: f64,
    },
    /// The last point is not at rest.
    #[error("joint '{joint}' ends moving at {velocity_rad_s} rad/s: the last point must be at rest")]
    EndsMoving {
        /// Joint name.
        joint: String,
        /// The last velocity.
        velocity_rad_s: f64,
    },
    /// A segment could not be built (the joint's setpoint is not finite).
    #[error("joint '{joint}': {reason}")]
    Interpolation {
        /// Joint name.
        joint: String,
        /// rtd-control's reason.
        reason: String,
    },
    /// The interpolated motion leaves a limit.
    #[error("joint '{joint}': {quantity} {value} at t = {t_s:.3} s is outside its limit {limit}")]
    Limit {
        /// Joint name.
        joint: String,
        /// Which quantity.
        quantity: Quantity,
        /// Time into the trajectory, s.
        t_s: f64,
        /// The interpolated value.
        value: f64,
        /// The limit it passes (the bound it crosses for positions, the magnitude for rates).
        limit: f64,
    },
}
