//! Acceleration-limited (trapezoidal velocity) profiles.

use super::segments::Segments;
use super::{ProfileError, Sample, check_finite, check_limit};

/// A time-optimal move under |v| ≤ v_max and |a| ≤ a_max from `(p0, v0)` (see the module docs for the
/// invariants). `Copy`, fixed size, no allocation.
///
/// Shape, in the direction of travel: one constant-acceleration phase from `v0` to the peak velocity (it may
/// pass through zero when the joint first has to turn around, or decelerate when `|v0| > v_max`), a cruise at
/// `v_max` if the distance allows it, and a braking phase to rest at the target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrapezoidProfile {
    segs: Segments,
}

impl TrapezoidProfile {
    /// Plans from position `p0` and velocity `v0` to rest at `target`.
    ///
    /// # Errors
    /// [`ProfileError`] for non-finite inputs or limits that are not finite and > 0.
    pub fn plan(p0: f64, v0: f64, target: f64, v_max: f64, a_max: f64) -> Result<Self, ProfileError> {
        let (p0, v0, target) = (
            check_finite("p0", p0)?,
            check_finite("v0", v0)?,
            check_finite("target", target)?,
        );
        let (vm, am) = (check_limit("v_max", v_max)?, check_limit("a_max", a_max)?);
        let d = target - p0;
        // Signed braking distance from v0; the target on its far side (or exactly at it) means "move
        // forward".
        let s_stop = v0 * v0.abs() / (2.0 * am);
        let dir = if d >= s_stop { 1.0 } else { -1.0 };
        let (d, v) = (dir * d, dir * v0);
        let mut segs = Segments::new(p0, v0);
        // Peak velocity: accelerate (or brake) from v to vp, cruise, brake from vp to 0.
        let vp = if v > vm {
            vm
        } else {
            (am * d + v * v / 2.0).max(0.0).sqrt().min(vm)
        };
        // Distance of a constant-acceleration change = mean velocity × duration (signed; braking included).
        let t_change = (vp - v).abs() / am;
        let (dist_change, dist_brake) = ((v + vp) / 2.0 * t_change, vp * vp / (2.0 * am));
        let cruise = if vp > 0.0 {
            ((d - dist_change - dist_brake) / vp).max(0.0)
        } else {
            0.0
        };
        let a_change = if vp >= v { am } else { -am };
        segs.push_accel(t_change, dir * a_change);
        segs.push_accel(cruise, 0.0);
        segs.push_accel(vp / am, -dir * am);
        segs.finish(target, 0.0);
        Ok(Self { segs })
    }

    /// Brakes from `(p0, v0)` to rest at `a_max`; the target is where it stops.
    ///
    /// # Errors
    /// [`ProfileError`] for non-finite inputs or an invalid `a_max`.
    pub fn stop(p0: f64, v0: f64, a_max: f64) -> Result<Self, ProfileError> {
        let (p0, v0) = (check_finite("p0", p0)?, check_finite("v0", v0)?);
        let am = check_limit("a_max", a_max)?;
        let mut segs = Segments::new(p0, v0);
        segs.push_accel(v0.abs() / am, -v0.signum() * am);
        segs.finish(p0 + v0 * v0.abs() / (2.0 * am), 0.0);
        Ok(Self { segs })
    }

    /// Ramps from `(p0, v0)` to `v_target` at `a_max` and holds it (jog). `duration()` is the end of the
    /// ramp; the profile continues at `v_target` after it.
    ///
    /// # Errors
    /// [`ProfileError`] for non-finite inputs or an invalid `a_max`.
    pub fn velocity_ramp(p0: f64, v0: f64, v_target: f64, a_max: f64) -> Result<Self, ProfileError> {
        let (p0, v0, vt) = (
            check_finite("p0", p0)?,
            check_finite("v0", v0)?,
            check_finite("v_target", v_target)?,
        );
        let am = check_limit("a_max", a_max)?;
        let mut segs = Segments::new(p0, v0);
        let dt = (vt - v0).abs() / am;
        segs.push_accel(dt, (vt - v0).signum() * am);
        segs.finish(p0 + (v0 + vt) / 2.0 * dt, vt);
        Ok(Self { segs })
    }

    /// The state `t` seconds after planning (before 0: the start; from `duration()` on: the end state).
    #[must_use]
    pub fn sample(&self, t: f64) -> Sample {
        self.segs.sample(t)
    }

    /// Time to reach the target at rest (or the ramp's end), s.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.segs.duration()
    }

    /// Where the profile ends (for [`TrapezoidProfile::stop`]: where the joint comes to rest).
    #[must_use]
    pub fn target(&self) -> f64 {
        self.segs.end_pos()
    }

    /// The velocity held after `duration()` (0 except for a velocity ramp).
    #[must_use]
    pub fn final_velocity(&self) -> f64 {
        self.segs.end_vel()
    }
}
