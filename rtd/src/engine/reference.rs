//! The values the reference generator works in: the [`Reference`] of one cycle (position, velocity,
//! acceleration) and the [`MotionLimits`] it keeps to. Plain data shared by the generator
//! ([`super::motion`]), the profiles ([`super::profile`]) and the admission checks (`super::admit`), so that
//! none of those imports another for its types. No behaviour beyond two predicates.

/// The setpoint of one cycle, joint side.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reference {
    /// Position setpoint, rad.
    pub position_rad: f64,
    /// Velocity setpoint, rad/s.
    pub velocity_rad_s: f64,
    /// Acceleration setpoint, rad/s².
    pub acceleration_rad_s2: f64,
}

impl Reference {
    /// At rest at `position_rad`.
    #[must_use]
    pub fn at_rest(position_rad: f64) -> Self {
        Self {
            position_rad,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
        }
    }

    /// True if every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.position_rad.is_finite()
            && self.velocity_rad_s.is_finite()
            && self.acceleration_rad_s2.is_finite()
    }
}

/// What the position bounds of [`MotionLimits`] are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PositionBounds {
    /// The joint's soft limits (homed).
    SoftLimits,
    /// The unhomed travel around the position the joint started at.
    UnhomedTravel,
}

/// The kinematic limits the reference respects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Lower position bound, rad.
    pub position_min_rad: f64,
    /// Upper position bound, rad.
    pub position_max_rad: f64,
    /// What the position bounds are (for the reason a target is refused).
    pub bounds: PositionBounds,
    /// Velocity bound, rad/s (> 0).
    pub velocity_rad_s: f64,
    /// Acceleration bound, rad/s² (> 0): also the stop ramp's deceleration.
    pub acceleration_rad_s2: f64,
}
