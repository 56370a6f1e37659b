//! The reference generator of one joint: hold, profiled moves, jog, streamed setpoints, stop ramps, and the
//! soft position limits.
//!
//! Every cycle [`Motion::update`] produces the [`Reference`] (position, velocity, acceleration) the joint's
//! controller tracks. Moves follow a profile planned by `rtd-control` (the math lives there; this module only
//! sequences it). Jog ramps the reference velocity toward the commanded one at the acceleration limit and
//! stops when its deadman expires; a stream follows a planner's setpoints (extrapolated with their velocity
//! between arrivals) and, if they stop coming for longer than the stream timeout, decelerates to rest and holds.
//! Near a position bound (the soft limits once homed, the unhomed travel before, [`MotionLimits`]) the reference
//! brakes at the acceleration limit so that it comes to rest at the bound; motion back inside is always allowed
//! (see [`Motion::jog_allowed`]).
//!
//! The entry points [`Motion::start_move`], [`Motion::jog`] and [`Motion::stream`] are the one gate through
//! which commanded values reach the reference: each argument must be finite and within the bounds, and a move
//! must finish within [`MAX_MOVE_DURATION_S`], or the call is refused with the typed [`RejectReason`] and the
//! motion is left as it was. Which commands a joint's state allows is `command`'s business, not this module's.
//!
//! All state is `Copy` and fixed-size; nothing here allocates. Time is `now` from the caller.

use rtd_ipc_types::{CommandField, MotionKind, RejectReason, WarningBits};
use rtd_time::Nanos;

use super::admit::{admit_bound, admit_position, admit_rate, outside};
use super::profile::MoveProfile;
pub use super::reference::{MotionLimits, PositionBounds, Reference};
use super::settings::ProfileShape;

/// The longest move that is planned, s: a move that would take longer (bounds far below the joint's) is refused
/// with [`RejectReason::ProfileTooLong`], so that every move ends.
pub const MAX_MOVE_DURATION_S: f64 = 3600.0;

/// Why the reference is ramping to rest.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StopCause {
    Command,
    /// Enabled while moving: the reference caught the joint at its measured velocity.
    Catch,
    JogDeadman,
    StreamTimeout,
    Limit,
}

// The move variant holds the whole profile (a few hundred bytes) inline: boxing it would allocate per move
// in the RT cycle.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Hold,
    Move {
        profile: MoveProfile,
        start: Nanos,
    },
    Jog {
        velocity_rad_s: f64,
        acceleration_rad_s2: f64,
        deadline: Nanos,
    },
    Stream {
        setpoint: Reference,
        received: Nanos,
        deadline: Nanos,
    },
    Stopping {
        deceleration_rad_s2: f64,
        cause: StopCause,
    },
}

/// The reference generator of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    mode: Mode,
    reference: Reference,
    last: Option<Nanos>,
    at_limit: bool,
}

impl Motion {
    /// Holding at `position_rad`.
    #[must_use]
    pub fn new(position_rad: f64) -> Self {
        Self {
            mode: Mode::Hold,
            reference: Reference::at_rest(position_rad),
            last: None,
            at_limit: false,
        }
    }

    /// Bumpless restart: hold at the measured position, forget any motion.
    pub fn reset_to(&mut self, position_rad: f64) {
        *self = Self::new(position_rad);
    }

    /// Bumpless start on a joint that may still be moving (enabled while it coasts): the reference starts at the
    /// measured `position_rad` and `velocity_rad_s` and ramps to rest at `deceleration_rad_s2`, then holds. A
    /// reference held at the position the joint passed at enable would leave it a following error that grows by
    /// its velocity every cycle. A velocity that is not finite counts as rest.
    pub fn catch(&mut self, position_rad: f64, velocity_rad_s: f64, deceleration_rad_s2: f64) {
        self.reset_to(position_rad);
        if velocity_rad_s.is_finite() && velocity_rad_s != 0.0 {
            self.reference.velocity_rad_s = velocity_rad_s;
            self.mode = Mode::Stopping {
                deceleration_rad_s2,
                cause: StopCause::Catch,
            };
        }
    }

    /// Shift the reference (and a running move or stream) by `delta_rad`: the coordinates changed (homing), the
    /// joint did not move.
    pub fn shift(&mut self, delta_rad: f64) {
        self.reference.position_rad += delta_rad;
        match &mut self.mode {
            Mode::Stream { setpoint, .. } => setpoint.position_rad += delta_rad,
            Mode::Move { .. } => self.mode = Mode::Hold,
            Mode::Hold | Mode::Jog { .. } | Mode::Stopping { .. } => {}
        }
    }

    /// The current reference (the one the last [`Self::update`] produced).
    #[must_use]
    pub fn reference(&self) -> Reference {
        self.reference
    }

    /// What generates the reference now.
    #[must_use]
    pub fn kind(&self) -> MotionKind {
        match self.mode {
            Mode::Hold => MotionKind::Idle,
            Mode::Move { .. } => MotionKind::Move,
            Mode::Jog { .. } => MotionKind::Jog,
            Mode::Stream { .. } => MotionKind::Stream,
            Mode::Stopping { .. } => MotionKind::Stopping,
        }
    }

    /// True while the reference is moving or will move (not holding at rest).
    #[must_use]
    pub fn is_moving(&self) -> bool {
        !matches!(self.mode, Mode::Hold)
    }

    /// Start a move at `now` from the current reference to rest at `target_rad`, planned with `shape` within
    /// `max_velocity_rad_s` and `max_acceleration_rad_s2` (each finite, > 0 and at most the limit's).
    ///
    /// # Errors
    /// The target outside the bounds ([`RejectReason::OutsideLimits`], [`RejectReason::OutsideTravel`]), a bound
    /// not finite and positive ([`RejectReason::InvalidArgument`]) or above the limit's
    /// ([`RejectReason::LimitExceeded`]), a move longer than [`MAX_MOVE_DURATION_S`]
    /// ([`RejectReason::ProfileTooLong`]). The motion is unchanged then.
    pub fn start_move(
        &mut self,
        now: Nanos,
        shape: ProfileShape,
        target_rad: f64,
        max_velocity_rad_s: f64,
        max_acceleration_rad_s2: f64,
        limits: &MotionLimits,
    ) -> Result<(), RejectReason> {
        let target = admit_position(target_rad, limits)?;
        let v = admit_bound(CommandField::Velocity, max_velocity_rad_s, limits.velocity_rad_s)?;
        let a = admit_bound(
            CommandField::Acceleration,
            max_acceleration_rad_s2,
            limits.acceleration_rad_s2,
        )?;
        let r = self.reference;
        let profile =
            MoveProfile::plan(shape, r.position_rad, r.velocity_rad_s, target, v, a).map_err(|_| {
                RejectReason::InvalidArgument {
                    field: CommandField::Position,
                    value: target,
                }
            })?;
        let duration_s = profile.duration_s();
        if !(0.0..=MAX_MOVE_DURATION_S).contains(&duration_s) {
            return Err(RejectReason::ProfileTooLong {
                duration_s,
                max_s: MAX_MOVE_DURATION_S,
            });
        }
        self.mode = Mode::Move { profile, start: now };
        Ok(())
    }

    /// Jog: ramp toward `velocity_rad_s` at `acceleration_rad_s2` until `deadline` (renew by calling again).
    ///
    /// # Errors
    /// A velocity that is not finite or above the limit, an acceleration as for [`Self::start_move`], or a jog
    /// further out from a position bound ([`Self::jog_allowed`]). The motion is unchanged then.
    pub fn jog(
        &mut self,
        velocity_rad_s: f64,
        acceleration_rad_s2: f64,
        deadline: Nanos,
        limits: &MotionLimits,
    ) -> Result<(), RejectReason> {
        let velocity_rad_s = admit_rate(CommandField::Velocity, velocity_rad_s, limits.velocity_rad_s)?;
        let acceleration_rad_s2 = admit_bound(
            CommandField::Acceleration,
            acceleration_rad_s2,
            limits.acceleration_rad_s2,
        )?;
        if !self.jog_allowed(velocity_rad_s, limits) {
            return Err(outside(self.reference.position_rad, limits));
        }
        self.mode = Mode::Jog {
            velocity_rad_s,
            acceleration_rad_s2,
            deadline,
        };
        Ok(())
    }

    /// Whether a jog at `velocity_rad_s` is allowed from the current reference: anything inside the bounds,
    /// and at or beyond one only motion back inside (zero velocity is always allowed).
    #[must_use]
    pub fn jog_allowed(&self, velocity_rad_s: f64, limits: &MotionLimits) -> bool {
        let p = self.reference.position_rad;
        !((p >= limits.position_max_rad && velocity_rad_s > 0.0)
            || (p <= limits.position_min_rad && velocity_rad_s < 0.0))
    }

    /// One streamed setpoint, received at `now`, valid until `deadline`, at most `max_step_rad` from the
    /// current reference.
    ///
    /// # Errors
    /// A position outside the bounds, a velocity or acceleration that is not finite or above its limit, a step
    /// further than `max_step_rad` ([`RejectReason::InvalidArgument`] on the position). The motion is unchanged
    /// then.
    pub fn stream(
        &mut self,
        now: Nanos,
        setpoint: Reference,
        deadline: Nanos,
        max_step_rad: f64,
        limits: &MotionLimits,
    ) -> Result<(), RejectReason> {
        let p = admit_position(setpoint.position_rad, limits)?;
        admit_rate(
            CommandField::Velocity,
            setpoint.velocity_rad_s,
            limits.velocity_rad_s,
        )?;
        admit_rate(
            CommandField::Acceleration,
            setpoint.acceleration_rad_s2,
            limits.acceleration_rad_s2,
        )?;
        if (p - self.reference.position_rad).abs() > max_step_rad {
            return Err(RejectReason::InvalidArgument {
                field: CommandField::Position,
                value: p,
            });
        }
        self.mode = Mode::Stream {
            setpoint,
            received: now,
            deadline,
        };
        Ok(())
    }

    /// Ramp to rest at `deceleration_rad_s2` and hold (quick-stop).
    pub fn stop(&mut self, deceleration_rad_s2: f64) {
        self.begin_stop(deceleration_rad_s2, StopCause::Command);
    }

    fn begin_stop(&mut self, deceleration_rad_s2: f64, cause: StopCause) {
        if !matches!(self.mode, Mode::Hold) {
            self.mode = Mode::Stopping {
                deceleration_rad_s2,
                cause,
            };
        }
    }

    /// Advance to `now` and return the cycle's reference plus the warnings it raises, keeping the reference
    /// within `limits`' position bounds (the soft limits once homed, the unhomed travel before).
    pub fn update(&mut self, now: Nanos, limits: &MotionLimits) -> (Reference, WarningBits) {
        let dt = self
            .last
            .map_or(0.0, |last| now.saturating_sub(last).as_secs_f64());
        self.last = Some(now);
        let mut warnings = WarningBits::empty();
        let prev = self.reference;
        self.reference = match self.mode {
            Mode::Hold => Reference::at_rest(prev.position_rad),
            Mode::Move { profile, start } => {
                let t = now.saturating_sub(start).as_secs_f64();
                let r = profile.sample(t);
                if t >= profile.duration_s() {
                    self.mode = Mode::Hold;
                    Reference::at_rest(r.position_rad)
                } else {
                    r
                }
            }
            Mode::Jog {
                velocity_rad_s,
                acceleration_rad_s2,
                deadline,
            } => {
                if now > deadline {
                    self.mode = Mode::Stopping {
                        deceleration_rad_s2: acceleration_rad_s2,
                        cause: StopCause::JogDeadman,
                    };
                    ramp(prev, 0.0, acceleration_rad_s2, dt)
                } else {
                    ramp(prev, velocity_rad_s, acceleration_rad_s2, dt)
                }
            }
            Mode::Stream {
                setpoint,
                received,
                deadline,
            } => {
                if now > deadline {
                    let decel = limits.acceleration_rad_s2;
                    self.mode = Mode::Stopping {
                        deceleration_rad_s2: decel,
                        cause: StopCause::StreamTimeout,
                    };
                    ramp(prev, 0.0, decel, dt)
                } else {
                    // First-order hold between the planner's setpoints.
                    let age = now.saturating_sub(received).as_secs_f64();
                    Reference {
                        position_rad: setpoint.position_rad + setpoint.velocity_rad_s * age,
                        ..setpoint
                    }
                }
            }
            Mode::Stopping {
                deceleration_rad_s2, ..
            } => ramp(prev, 0.0, deceleration_rad_s2, dt),
        };
        if let Mode::Stopping { cause, .. } = self.mode {
            match cause {
                StopCause::JogDeadman => warnings.insert(WarningBits::JOG_DEADMAN),
                StopCause::StreamTimeout => warnings.insert(WarningBits::STREAM_TIMEOUT),
                StopCause::Command | StopCause::Catch | StopCause::Limit => {}
            }
            if self.reference.velocity_rad_s == 0.0 {
                self.mode = Mode::Hold;
            }
        }
        self.at_limit = self.apply_limits(prev.position_rad, limits);
        if self.at_limit {
            warnings.insert(WarningBits::AT_POSITION_LIMIT);
        }
        (self.reference, warnings)
    }

    /// Brake toward the limits: if the reference moves outward and cannot stop before the limit at the
    /// acceleration bound, ramp it down; never let it pass a limit it was inside of, and never let it go further
    /// out from beyond one (a joint cleared outside its limits may only come back). Returns true if a limit
    /// constrains the reference this cycle.
    fn apply_limits(&mut self, prev_position_rad: f64, limits: &MotionLimits) -> bool {
        let a = limits.acceleration_rad_s2;
        let (lo, hi) = (limits.position_min_rad, limits.position_max_rad);
        let r = self.reference;
        let v = r.velocity_rad_s;
        let stopping = v * v / (2.0 * a);
        let heading_out =
            (v > 0.0 && r.position_rad + stopping >= hi) || (v < 0.0 && r.position_rad - stopping <= lo);
        let mut constrained = false;
        // A planned move stays inside by construction (its target was checked against the limits).
        if heading_out && !matches!(self.mode, Mode::Move { .. }) {
            if !matches!(self.mode, Mode::Stopping { .. } | Mode::Hold) {
                self.mode = Mode::Stopping {
                    deceleration_rad_s2: a,
                    cause: StopCause::Limit,
                };
            }
            constrained = true;
        }
        // The furthest the reference may be this cycle on each side: the limit, or where it already was if
        // it was beyond it.
        let upper = hi.max(prev_position_rad);
        let lower = lo.min(prev_position_rad);
        if r.position_rad > upper {
            self.reference = Reference::at_rest(upper);
            self.mode = Mode::Hold;
            constrained = true;
        } else if r.position_rad < lower {
            self.reference = Reference::at_rest(lower);
            self.mode = Mode::Hold;
            constrained = true;
        }
        constrained || r.position_rad >= hi || r.position_rad <= lo
    }
}

/// One step of a velocity ramp: move the reference velocity toward `target` by at most `accel · dt` and
/// integrate the position with the trapezoidal rule.
fn ramp(prev: Reference, target_rad_s: f64, accel_rad_s2: f64, dt: f64) -> Reference {
    let dv_max = accel_rad_s2 * dt;
    let dv = (target_rad_s - prev.velocity_rad_s).clamp(-dv_max, dv_max);
    let v = prev.velocity_rad_s + dv;
    let acc = if dt > 0.0 { dv / dt } else { 0.0 };
    Reference {
        position_rad: prev.position_rad + 0.5 * (prev.velocity_rad_s + v) * dt,
        velocity_rad_s: v,
        acceleration_rad_s2: acc,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: MotionLimits = MotionLimits {
        position_min_rad: -1.0,
        position_max_rad: 1.0,
        bounds: PositionBounds::SoftLimits,
        velocity_rad_s: 5.0,
        acceleration_rad_s2: 50.0,
    };

    /// Bounds far away, for tests of the ramps alone.
    const WIDE: MotionLimits = MotionLimits {
        position_min_rad: -1e3,
        position_max_rad: 1e3,
        bounds: PositionBounds::UnhomedTravel,
        ..LIMITS
    };

    fn ms(k: u64) -> Nanos {
        Nanos::from_millis(k)
    }

    #[test]
    fn jog_ramps_at_the_acceleration_and_brakes_to_rest_at_the_limit() {
        let mut m = Motion::new(0.0);
        m.update(ms(0), &LIMITS);
        m.jog(4.0, 50.0, ms(10_000), &LIMITS).unwrap();
        let mut max = f64::MIN;
        let mut at_limit = false;
        for k in 1..=2000 {
            let (r, w) = m.update(ms(k), &LIMITS);
            assert!(r.acceleration_rad_s2.abs() <= 50.0 + 1e-9);
            max = max.max(r.position_rad);
            at_limit |= w.contains(WarningBits::AT_POSITION_LIMIT);
        }
        let r = m.reference();
        assert!(max <= 1.0, "{max}");
        assert!(r.position_rad > 0.99, "stopped short: {r:?}");
        assert_eq!(r.velocity_rad_s, 0.0);
        assert_eq!(m.kind(), MotionKind::Idle);
        assert!(at_limit);
        assert!(!m.jog_allowed(1.0, &LIMITS));
        assert!(m.jog_allowed(-1.0, &LIMITS));
        assert_eq!(
            m.jog(1.0, 50.0, ms(3000), &LIMITS),
            Err(RejectReason::OutsideLimits {
                value: m.reference().position_rad,
                min: -1.0,
                max: 1.0
            })
        );
    }

    #[test]
    fn outside_a_limit_the_reference_only_comes_back() {
        let mut m = Motion::new(1.5);
        m.update(ms(0), &LIMITS);
        m.jog(2.0, 50.0, ms(1000), &WIDE).unwrap();
        for k in 1..100 {
            m.update(ms(k), &LIMITS);
        }
        assert_eq!(m.reference().position_rad, 1.5, "moved further out");
        m.jog(-2.0, 50.0, ms(1000), &LIMITS).unwrap();
        for k in 100..200 {
            m.update(ms(k), &LIMITS);
        }
        assert!(m.reference().position_rad < 1.5);
    }

    #[test]
    fn stream_is_extrapolated_then_times_out_to_rest() {
        let mut m = Motion::new(0.0);
        m.update(ms(0), &LIMITS);
        let sp = Reference {
            position_rad: 0.1,
            velocity_rad_s: 2.0,
            acceleration_rad_s2: 0.0,
        };
        m.stream(ms(1), sp, ms(11), 0.5, &LIMITS).unwrap();
        let (r, _) = m.update(ms(6), &LIMITS);
        assert!((r.position_rad - (0.1 + 2.0 * 0.005)).abs() < 1e-12);
        assert_eq!(m.kind(), MotionKind::Stream);
        let (r, w) = m.update(ms(12), &LIMITS);
        assert!(w.contains(WarningBits::STREAM_TIMEOUT));
        assert!(r.velocity_rad_s < 2.0 && r.velocity_rad_s > 0.0);
        for k in 13..200 {
            m.update(ms(k), &LIMITS);
        }
        assert_eq!(m.kind(), MotionKind::Idle);
        assert_eq!(m.reference().velocity_rad_s, 0.0);
    }

    #[test]
    fn quick_stop_ramps_down_and_shift_moves_the_coordinates_only() {
        let mut m = Motion::new(0.0);
        m.update(ms(0), &WIDE);
        m.jog(3.0, 50.0, ms(10_000), &WIDE).unwrap();
        for k in 1..=100 {
            m.update(ms(k), &WIDE);
        }
        m.stop(30.0);
        let (r, _) = m.update(ms(101), &WIDE);
        assert!((r.acceleration_rad_s2 + 30.0).abs() < 1e-9);
        for k in 102..=300 {
            m.update(ms(k), &WIDE);
        }
        assert_eq!(m.kind(), MotionKind::Idle);
        let before = m.reference().position_rad;
        m.shift(0.25);
        assert_eq!(m.reference().position_rad, before + 0.25);
    }
}
