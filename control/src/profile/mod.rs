//! Motion profiles: time-optimal moves within velocity, acceleration (and jerk) limits, planned from the
//! joint's current position **and velocity**, so a move can be replanned while the joint is moving.
//!
//! - [`TrapezoidProfile`]: acceleration limited (bang–cruise–bang, velocity continuous, acceleration steps).
//! - [`JerkLimitedProfile`]: jerk limited "S-curve" (up to 7 constant-jerk phases, acceleration continuous).
//!
//! Each offers `plan` (to a target, ending at rest), `stop` (decelerate to rest as fast as the limits allow:
//! stream timeouts, jog deadman, soft limits) and `velocity_ramp` (reach a velocity and keep it: jog). A
//! profile is a fixed array of constant-jerk segments: planning is closed-form (plus a bounded bisection for
//! the S-curve peak velocity), [`Sample`]ing is a scan over at most 7 segments; neither allocates, so both
//! may run in the cycle.
//!
//! Invariants (property-tested in `profile::tests`): |v| ≤ max(v_max, |v₀|) and never increases above v_max;
//! |a| ≤ a_max; |j| ≤ j_max (S-curve); position and velocity are continuous (and acceleration for the
//! S-curve); at and after `duration()` the sample is exactly the target at rest (or, for a velocity ramp, the
//! target velocity held). Both profiles start from zero acceleration: the S-curve is planned with a₀ = 0
//! (replanning in the middle of an acceleration phase steps the acceleration once, by at most a_max).
//!
//! Not here: position limits, the choice of limits, time (the caller samples at `t` seconds since the plan).

mod scurve;
mod segments;
#[cfg(test)]
mod tests;
mod trapezoid;

pub use scurve::JerkLimitedProfile;
pub use trapezoid::TrapezoidProfile;

/// A point on a profile (joint side for the daemon: rad, rad/s, rad/s²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Position.
    pub pos: f64,
    /// Velocity (position unit per second).
    pub vel: f64,
    /// Acceleration (position unit per second²).
    pub acc: f64,
}

/// Why a profile could not be planned.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProfileError {
    /// A limit is not a finite number > 0.
    #[error("{name} must be finite and > 0, got {value}")]
    InvalidLimit {
        /// Which limit (`v_max`, `a_max`, `j_max`).
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The start state or the target is NaN or infinite.
    #[error("{name} is not finite ({value})")]
    NonFinite {
        /// Which input (`p0`, `v0`, `target`).
        name: &'static str,
        /// The offending value.
        value: f64,
    },
}

fn check_limit(name: &'static str, value: f64) -> Result<f64, ProfileError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ProfileError::InvalidLimit { name, value })
    }
}

fn check_finite(name: &'static str, value: f64) -> Result<f64, ProfileError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ProfileError::NonFinite { name, value })
    }
}
