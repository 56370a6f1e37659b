//! The move profile the motion sequencer samples: `rtd-control`'s trapezoid or jerk-limited profile, chosen
//! by the joint's [`ProfileShape`], behind one `Copy` type. The profile math lives in `rtd-control`; this
//! module only selects and converts (its `Sample` into the engine's [`Reference`]). No allocation.

use rtd_control::profile::{JerkLimitedProfile, ProfileError, Sample, TrapezoidProfile};

use super::reference::Reference;
use super::settings::ProfileShape;

/// A planned move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MoveProfile {
    /// Acceleration-limited.
    Trapezoid(TrapezoidProfile),
    /// Jerk-limited (S-curve).
    JerkLimited(JerkLimitedProfile),
}

impl MoveProfile {
    /// Plan from position `p0` (rad) and velocity `v0` (rad/s) to rest at `target` (rad) within `v_max` (rad/s)
    /// and `a_max` (rad/s²), with the jerk bound of `shape` if it has one.
    ///
    /// # Errors
    /// [`ProfileError`] for non-finite inputs or bounds that are not finite and > 0.
    pub fn plan(
        shape: ProfileShape,
        p0: f64,
        v0: f64,
        target: f64,
        v_max: f64,
        a_max: f64,
    ) -> Result<Self, ProfileError> {
        Ok(match shape {
            ProfileShape::Trapezoid => Self::Trapezoid(TrapezoidProfile::plan(p0, v0, target, v_max, a_max)?),
            ProfileShape::JerkLimited { jerk_rad_s3 } => Self::JerkLimited(JerkLimitedProfile::plan(
                p0,
                v0,
                target,
                v_max,
                a_max,
                jerk_rad_s3,
            )?),
        })
    }

    /// Total duration, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        match self {
            Self::Trapezoid(p) => p.duration(),
            Self::JerkLimited(p) => p.duration(),
        }
    }

    /// The final position, rad.
    #[must_use]
    pub fn target_rad(&self) -> f64 {
        match self {
            Self::Trapezoid(p) => p.target(),
            Self::JerkLimited(p) => p.target(),
        }
    }

    /// The reference `t` seconds after the start (the target at rest from `duration_s()` on).
    #[must_use]
    pub fn sample(&self, t: f64) -> Reference {
        let Sample { pos, vel, acc } = match self {
            Self::Trapezoid(p) => p.sample(t),
            Self::JerkLimited(p) => p.sample(t),
        };
        Reference {
            position_rad: pos,
            velocity_rad_s: vel,
            acceleration_rad_s2: acc,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_shapes_end_at_the_target_at_rest() {
        for shape in [
            ProfileShape::Trapezoid,
            ProfileShape::JerkLimited { jerk_rad_s3: 5000.0 },
        ] {
            let p = MoveProfile::plan(shape, 0.0, 0.0, 4.712, 9.0, 200.0).unwrap();
            assert_eq!(p.target_rad(), 4.712);
            let end = p.sample(p.duration_s());
            assert_eq!((end.position_rad, end.velocity_rad_s), (4.712, 0.0));
            let mid = p.sample(p.duration_s() / 2.0);
            assert!(mid.velocity_rad_s > 0.0 && mid.velocity_rad_s <= 9.0 + 1e-9);
        }
        assert!(MoveProfile::plan(ProfileShape::Trapezoid, f64::NAN, 0.0, 1.0, 1.0, 1.0).is_err());
    }
}
