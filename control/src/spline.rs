//! Interpolation through given waypoints: one polynomial segment between two knots, cubic Hermite (position
//! and velocity at both ends) or quintic (position, velocity and acceleration at both ends), sampled as a
//! [`Sample`] (position, velocity, acceleration) at any time of the segment.
//!
//! This is what a planner's trajectory (ROS 2's `JointTrajectory`, rtd-ros2) is played through: the points
//! give the knots, the caller chains segments and samples them at the daemon's period. A cubic Hermite segment
//! is velocity continuous with its neighbours (acceleration steps at the knots, linear inside); a quintic one
//! is acceleration continuous.
//!
//! Not here: limits (the caller checks the samples against the joint's), the choice of knot velocities when a
//! trajectory gives none, time (the caller passes seconds since the segment's start). Construction and
//! sampling do not allocate.

use crate::profile::Sample;

/// Why a segment could not be built.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SplineError {
    /// The segment's duration is not a finite number > 0.
    #[error("segment duration must be finite and > 0, got {0} s")]
    Duration(f64),
    /// A boundary value is NaN or infinite.
    #[error("{name} is not finite ({value})")]
    NonFinite {
        /// Which boundary value (`p0`, `v0`, `a0`, `p1`, `v1`, `a1`).
        name: &'static str,
        /// The offending value.
        value: f64,
    },
}

/// One polynomial segment of degree ≤ 5 on `[0, duration]`: `p(t) = Σ c_k t^k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    duration: f64,
    c: [f64; 6],
}

fn finite(name: &'static str, value: f64) -> Result<f64, SplineError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(SplineError::NonFinite { name, value })
    }
}

fn duration(h: f64) -> Result<f64, SplineError> {
    if h.is_finite() && h > 0.0 {
        Ok(h)
    } else {
        Err(SplineError::Duration(h))
    }
}

impl Segment {
    /// The cubic Hermite segment of duration `h` from `start` to `end` (positions and velocities; the
    /// accelerations of `start` and `end` are ignored).
    ///
    /// # Errors
    /// [`SplineError`] for a bad duration or a non-finite position or velocity.
    pub fn hermite(h: f64, start: Sample, end: Sample) -> Result<Self, SplineError> {
        let h = duration(h)?;
        let (p0, v0) = (finite("p0", start.pos)?, finite("v0", start.vel)?);
        let (p1, v1) = (finite("p1", end.pos)?, finite("v1", end.vel)?);
        let slope = (p1 - p0) / h;
        let c2 = (3.0 * slope - 2.0 * v0 - v1) / h;
        let c3 = (v0 + v1 - 2.0 * slope) / (h * h);
        Ok(Self {
            duration: h,
            c: [p0, v0, c2, c3, 0.0, 0.0],
        })
    }

    /// The quintic segment of duration `h` from `start` to `end` (positions, velocities and accelerations).
    ///
    /// # Errors
    /// [`SplineError`] for a bad duration or a non-finite boundary value.
    pub fn quintic(h: f64, start: Sample, end: Sample) -> Result<Self, SplineError> {
        let h = duration(h)?;
        let (p0, v0, a0) = (
            finite("p0", start.pos)?,
            finite("v0", start.vel)?,
            finite("a0", start.acc)?,
        );
        let (p1, v1, a1) = (
            finite("p1", end.pos)?,
            finite("v1", end.vel)?,
            finite("a1", end.acc)?,
        );
        // What the quadratic part (p0, v0, a0) leaves to the cubic, quartic and quintic terms at t = h.
        let dp = p1 - p0 - v0 * h - 0.5 * a0 * h * h;
        let dv = v1 - v0 - a0 * h;
        let da = a1 - a0;
        let (h2, h3) = (h * h, h * h * h);
        Ok(Self {
            duration: h,
            c: [
                p0,
                v0,
                0.5 * a0,
                (10.0 * dp - 4.0 * dv * h + 0.5 * da * h2) / h3,
                (-15.0 * dp + 7.0 * dv * h - da * h2) / (h3 * h),
                (6.0 * dp - 3.0 * dv * h + 0.5 * da * h2) / (h3 * h2),
            ],
        })
    }

    /// The segment's duration, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Position, velocity and acceleration at `t` seconds into the segment, `t` clamped to `[0, duration]`.
    pub fn sample(&self, t: f64) -> Sample {
        let t = t.clamp(0.0, self.duration);
        let [c0, c1, c2, c3, c4, c5] = self.c;
        Sample {
            pos: c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5)))),
            vel: c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5))),
            acc: 2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(pos: f64, vel: f64, acc: f64) -> Sample {
        Sample { pos, vel, acc }
    }

    fn close(a: Sample, b: Sample, tol: f64) -> bool {
        (a.pos - b.pos).abs() < tol && (a.vel - b.vel).abs() < tol && (a.acc - b.acc).abs() < tol
    }

    #[test]
    fn hermite_meets_its_boundary_positions_and_velocities() {
        let seg = Segment::hermite(0.8, s(0.2, -0.5, 9.0), s(1.4, 2.0, -9.0)).unwrap();
        let (a, b) = (seg.sample(0.0), seg.sample(0.8));
        assert!(
            (a.pos - 0.2).abs() < 1e-12 && (a.vel + 0.5).abs() < 1e-12,
            "{a:?}"
        );
        assert!(
            (b.pos - 1.4).abs() < 1e-12 && (b.vel - 2.0).abs() < 1e-12,
            "{b:?}"
        );
        // Linear acceleration inside a cubic: the midpoint's is the mean of the ends'.
        let mid = seg.sample(0.4).acc;
        assert!((mid - 0.5 * (a.acc + b.acc)).abs() < 1e-9);
    }

    #[test]
    fn hermite_with_the_chord_slope_at_both_ends_is_a_straight_line() {
        let seg = Segment::hermite(2.0, s(1.0, 0.5, 0.0), s(2.0, 0.5, 0.0)).unwrap();
        for k in 0..=20 {
            let t = f64::from(k) * 0.1;
            assert!(close(seg.sample(t), s(1.0 + 0.5 * t, 0.5, 0.0), 1e-12), "t {t}");
        }
    }

    #[test]
    fn quintic_meets_all_six_boundary_values() {
        let (start, end) = (s(-0.3, 1.2, -4.0), s(2.1, -0.7, 3.5));
        let seg = Segment::quintic(1.7, start, end).unwrap();
        assert!(close(seg.sample(0.0), start, 1e-12), "{:?}", seg.sample(0.0));
        assert!(close(seg.sample(1.7), end, 1e-9), "{:?}", seg.sample(1.7));
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let seg = Segment::quintic(1.0, s(0.0, 0.0, 0.0), s(1.0, 0.0, 0.0)).unwrap();
        let dt = 1e-6;
        for k in 1..10 {
            let t = f64::from(k) * 0.1;
            let (lo, hi, at) = (seg.sample(t - dt), seg.sample(t + dt), seg.sample(t));
            assert!(((hi.pos - lo.pos) / (2.0 * dt) - at.vel).abs() < 1e-6);
            assert!(((hi.vel - lo.vel) / (2.0 * dt) - at.acc).abs() < 1e-5);
        }
        // Rest to rest over 1 s and 1 rad: the minimum-jerk peak velocity is 15/8 rad/s at the middle.
        assert!((seg.sample(0.5).vel - 1.875).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_are_refused_by_name() {
        assert_eq!(
            Segment::hermite(0.0, Sample::default(), Sample::default()),
            Err(SplineError::Duration(0.0))
        );
        assert!(matches!(
            Segment::quintic(1.0, s(0.0, f64::NAN, 0.0), Sample::default()),
            Err(SplineError::NonFinite { name: "v0", .. })
        ));
        // Hermite ignores the accelerations, so a NaN there is no error.
        assert!(Segment::hermite(1.0, s(0.0, 0.0, f64::NAN), Sample::default()).is_ok());
    }

    #[test]
    fn sampling_outside_the_segment_clamps_to_its_ends() {
        let seg = Segment::hermite(1.0, s(0.0, 0.0, 0.0), s(1.0, 0.0, 0.0)).unwrap();
        assert_eq!(seg.sample(-1.0), seg.sample(0.0));
        assert_eq!(seg.sample(5.0), seg.sample(1.0));
    }
}
