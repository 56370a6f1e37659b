//! The reference generator of one joint: hold, profiled moves, jog, streamed setpoints, stop ramps, and the
//! soft position limits.
//!
//! Every cycle [`Motion::update`] produces the [`Reference`] (position, velocity, acceleration) the joint's
//! controller tracks. Moves follow a profile planned by `rtd-control` (the math lives there; this module only
//! sequences it). Jog ramps the reference velocity toward the commanded one at the acceleration limit and
//! stops when its deadman expires; a stream follows a planner's setpoints (extrapolated with their velocity
//! between arrivals) and, if they stop coming for longer than the stream timeout, decelerates to rest and holds.
//! Near a soft position limit the reference brakes at the acceleration limit so that it comes to rest at the
//! limit; motion back inside is always allowed (see [`Motion::jog_allowed`]).
//!
//! All state is `Copy` and fixed-size; nothing here allocates. Time is `now` from the caller.

use rtd_can::time::Nanos;
use rtd_ipc_types::{MotionKind, WarningBits};

use super::profile::MoveProfile;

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

/// The kinematic limits the reference respects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Lower soft position limit, rad.
    pub position_min_rad: f64,
    /// Upper soft position limit, rad.
    pub position_max_rad: f64,
    /// Velocity bound, rad/s (> 0).
    pub velocity_rad_s: f64,
    /// Acceleration bound, rad/s² (> 0): also the stop ramp's deceleration.
    pub acceleration_rad_s2: f64,
}

/// Why the reference is ramping to rest.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StopCause {
    Command,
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

    /// Start a planned move at `now`. The profile must start at the current reference.
    pub fn start_move(&mut self, now: Nanos, profile: MoveProfile) {
        self.mode = Mode::Move { profile, start: now };
    }

    /// Jog: ramp toward `velocity_rad_s` at `acceleration_rad_s2` until `deadline` (renew by calling again).
    pub fn jog(&mut self, velocity_rad_s: f64, acceleration_rad_s2: f64, deadline: Nanos) {
        self.mode = Mode::Jog {
            velocity_rad_s,
            acceleration_rad_s2,
            deadline,
        };
    }

    /// Whether a jog at `velocity_rad_s` is allowed from the current reference: anything inside the limits,
    /// and at or beyond a limit only motion back inside (zero velocity is always allowed).
    #[must_use]
    pub fn jog_allowed(&self, velocity_rad_s: f64, limits: &MotionLimits, homed: bool) -> bool {
        if !homed {
            return true;
        }
        let p = self.reference.position_rad;
        !((p >= limits.position_max_rad && velocity_rad_s > 0.0)
            || (p <= limits.position_min_rad && velocity_rad_s < 0.0))
    }

    /// One streamed setpoint, received at `now`, valid until `deadline`.
    pub fn stream(&mut self, now: Nanos, setpoint: Reference, deadline: Nanos) {
        self.mode = Mode::Stream {
            setpoint,
            received: now,
            deadline,
        };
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

    /// Advance to `now` and return the cycle's reference plus the warnings it raises. `homed` enables the soft
    /// limits (an unhomed position is relative, so limits in absolute coordinates do not apply to it).
    pub fn update(&mut self, now: Nanos, limits: &MotionLimits, homed: bool) -> (Reference, WarningBits) {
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
                StopCause::Command | StopCause::Limit => {}
            }
            if self.reference.velocity_rad_s == 0.0 {
                self.mode = Mode::Hold;
            }
        }
        if homed {
            self.at_limit = self.apply_limits(prev.position_rad, limits);
        } else {
            self.at_limit = false;
        }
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
        velocity_rad_s: 5.0,
        acceleration_rad_s2: 50.0,
    };

    fn ms(k: u64) -> Nanos {
        Nanos::from_millis(k)
    }

    #[test]
    fn jog_ramps_at_the_acceleration_and_brakes_to_rest_at_the_limit() {
        let mut m = Motion::new(0.0);
        m.update(ms(0), &LIMITS, true);
        m.jog(4.0, 50.0, ms(10_000));
        let mut max = f64::MIN;
        let mut at_limit = false;
        for k in 1..=2000 {
            let (r, w) = m.update(ms(k), &LIMITS, true);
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
        assert!(!m.jog_allowed(1.0, &LIMITS, true));
        assert!(m.jog_allowed(-1.0, &LIMITS, true));
        assert!(m.jog_allowed(1.0, &LIMITS, false), "unhomed: no absolute limits");
    }

    #[test]
    fn outside_a_limit_the_reference_only_comes_back() {
        let mut m = Motion::new(1.5);
        m.update(ms(0), &LIMITS, true);
        m.jog(2.0, 50.0, ms(1000));
        for k in 1..100 {
            m.update(ms(k), &LIMITS, true);
        }
        assert_eq!(m.reference().position_rad, 1.5, "moved further out");
        m.jog(-2.0, 50.0, ms(1000));
        for k in 100..200 {
            m.update(ms(k), &LIMITS, true);
        }
        assert!(m.reference().position_rad < 1.5);
    }

    #[test]
    fn stream_is_extrapolated_then_times_out_to_rest() {
        let mut m = Motion::new(0.0);
        m.update(ms(0), &LIMITS, true);
        let sp = Reference {
            position_rad: 0.1,
            velocity_rad_s: 2.0,
            acceleration_rad_s2: 0.0,
        };
        m.stream(ms(1), sp, ms(11));
        let (r, _) = m.update(ms(6), &LIMITS, true);
        assert!((r.position_rad - (0.1 + 2.0 * 0.005)).abs() < 1e-12);
        assert_eq!(m.kind(), MotionKind::Stream);
        let (r, w) = m.update(ms(12), &LIMITS, true);
        assert!(w.contains(WarningBits::STREAM_TIMEOUT));
        assert!(r.velocity_rad_s < 2.0 && r.velocity_rad_s > 0.0);
        for k in 13..200 {
            m.update(ms(k), &LIMITS, true);
        }
        assert_eq!(m.kind(), MotionKind::Idle);
        assert_eq!(m.reference().velocity_rad_s, 0.0);
    }

    #[test]
    fn quick_stop_ramps_down_and_shift_moves_the_coordinates_only() {
        let mut m = Motion::new(0.0);
        m.update(ms(0), &LIMITS, false);
        m.jog(3.0, 50.0, ms(10_000));
        for k in 1..=100 {
            m.update(ms(k), &LIMITS, false);
        }
        m.stop(30.0);
        let (r, _) = m.update(ms(101), &LIMITS, false);
        assert!((r.acceleration_rad_s2 + 30.0).abs() < 1e-9);
        for k in 102..=300 {
            m.update(ms(k), &LIMITS, false);
        }
        assert_eq!(m.kind(), MotionKind::Idle);
        let before = m.reference().position_rad;
        m.shift(0.25);
        assert_eq!(m.reference().position_rad, before + 0.25);
    }
}
