//! Jerk-limited ("S-curve") profiles: up to 7 constant-jerk phases, acceleration continuous.

use super::segments::Segments;
use super::{ProfileError, Sample, check_finite, check_limit};

/// Bisection steps for the peak velocity: halves the bracket each step, so 200 is far beyond f64 resolution
/// (the loop stops when the bracket no longer shrinks).
const MAX_BISECTIONS: u32 = 200;

/// A move under |v| ≤ v_max, |a| ≤ a_max, |j| ≤ j_max from `(p0, v0)` with zero initial acceleration (see the
/// module docs for the invariants). `Copy`, fixed size, no allocation.
///
/// Shape, in the direction of travel: a jerk-limited velocity change from `v0` to the peak velocity `vp`
/// (jerk up, optional constant acceleration, jerk down), a cruise at `vp`, and a jerk-limited braking to
/// rest. `vp = v_max` when the distance allows it; otherwise the largest `vp` that still arrives, found by
/// bisection on the closed-form travelled distance. Time-optimal among profiles of this shape (the classic
/// 7-phase S-curve); not time-optimal when starting with a non-zero acceleration, which it does not model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JerkLimitedProfile {
    segs: Segments,
}

/// Durations of a jerk-limited velocity change of size `dv ≥ 0` that starts and ends at zero acceleration:
/// `(t_jerk, t_const_acc)`, total `2·t_jerk + t_const_acc`.
fn change_times(dv: f64, am: f64, jm: f64) -> (f64, f64) {
    if dv * jm >= am * am {
        (am / jm, dv / am - am / jm)
    } else {
        ((dv / jm).sqrt(), 0.0)
    }
}

fn change_time(dv: f64, am: f64, jm: f64) -> f64 {
    let (tj, ta) = change_times(dv, am, jm);
    2.0 * tj + ta
}

/// Appends the velocity change `from → to` (direction-frame velocities, `dir` maps them to the real axis).
fn push_change(segs: &mut Segments, from: f64, to: f64, dir: f64, am: f64, jm: f64) {
    let (tj, ta) = change_times((to - from).abs(), am, jm);
    let j = dir * (to - from).signum() * jm;
    segs.push(tj, j);
    segs.push(ta, 0.0);
    segs.push(tj, -j);
}

impl JerkLimitedProfile {
    /// Plans from position `p0` and velocity `v0` (acceleration taken as 0) to rest at `target`.
    ///
    /// # Errors
    /// [`ProfileError`] for non-finite inputs or limits that are not finite and > 0.
    pub fn plan(
        p0: f64,
        v0: f64,
        target: f64,
        v_max: f64,
        a_max: f64,
        j_max: f64,
    ) -> Result<Self, ProfileError> {
        let (p0, v0, target) = (
            check_finite("p0", p0)?,
            check_finite("v0", v0)?,
            check_finite("target", target)?,
        );
        let (vm, am, jm) = (
            check_limit("v_max", v_max)?,
            check_limit("a_max", a_max)?,
            check_limit("j_max", j_max)?,
        );
        let d = target - p0;
        // Signed braking distance: a symmetric change covers the mean velocity times its duration.
        let s_stop = v0 / 2.0 * change_time(v0.abs(), am, jm);
        let dir = if d >= s_stop { 1.0 } else { -1.0 };
        let (d, v) = (dir * d, dir * v0);
        // Distance travelled going v → vp → 0 with no cruise.
        let dist = |vp: f64| {
            (v + vp) / 2.0 * change_time((vp - v).abs(), am, jm) + vp / 2.0 * change_time(vp, am, jm)
        };
        // `good` arrives without overshooting (dist ≤ d); it is v (or 0 when moving away), since d ≥ s_stop.
        let good_start = v.max(0.0);
        let vp = if dist(vm) <= d {
            vm
        } else {
            let (mut good, mut bad) = (good_start, vm);
            for _ in 0..MAX_BISECTIONS {
                let mid = 0.5 * (good + bad);
                if mid == good || mid == bad {
                    break;
                }
                if dist(mid) <= d {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            good
        };
        let cruise = if vp > 0.0 {
            ((d - dist(vp)) / vp).max(0.0)
        } else {
            0.0
        };
        let mut segs = Segments::new(p0, v0);
        push_change(&mut segs, v, vp, dir, am, jm);
        segs.push(cruise, 0.0);
        push_change(&mut segs, vp, 0.0, dir, am, jm);
        segs.finish(target, 0.0);
        Ok(Self { segs })
    }

    /// Brakes from `(p0, v0)` (zero acceleration) to rest within `a_max` and `j_max`; the target is where it
    /// stops.
    ///
    /// # Errors
    /// [`ProfileError`] for non-finite inputs or invalid limits.
    pub fn stop(p0: f64, v0: f64, a_max: f64, j_max: f64) -> Result<Self, ProfileError> {
        Self::velocity_ramp(p0, v0, 0.0, a_max, j_max)
    }

    /// Changes velocity from `v0` to `v_target` within `a_max` and `j_max` and holds it (jog). `duration()`
    /// is the end of the change; the profile continues at `v_target` after it.
    ///
    /// # Errors
    /// [`ProfileError`] for non-finite inputs or invalid limits.
    pub fn velocity_ramp(
        p0: f64,
        v0: f64,
        v_target: f64,
        a_max: f64,
        j_max: f64,
    ) -> Result<Self, ProfileError> {
        let (p0, v0, vt) = (
            check_finite("p0", p0)?,
            check_finite("v0", v0)?,
            check_finite("v_target", v_target)?,
        );
        let (am, jm) = (check_limit("a_max", a_max)?, check_limit("j_max", j_max)?);
        let mut segs = Segments::new(p0, v0);
        push_change(&mut segs, v0, vt, 1.0, am, jm);
        segs.finish(p0 + (v0 + vt) / 2.0 * change_time((vt - v0).abs(), am, jm), vt);
        Ok(Self { segs })
    }

    /// The state `t` seconds after planning (before 0: the start; from `duration()` on: the end state).
    #[must_use]
    pub fn sample(&self, t: f64) -> Sample {
        self.segs.sample(t)
    }

    /// Time to reach the target at rest (or the end of the velocity change), s.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.segs.duration()
    }

    /// Where the profile ends (for [`JerkLimitedProfile::stop`]: where the joint comes to rest).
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
