//! Multi-turn joint position from the single-turn motor-shaft angle, and homing.
//!
//! The resolver board reports the motor-shaft angle as a 16-bit count (one motor turn = 2¹⁶ counts). This
//! module counts the turns (a wrap is assumed whenever two consecutive samples differ by more than half a
//! turn, so the motor must turn less than half a turn per cycle: |ω_motor| < π / period, which
//! [`max_motor_speed_rad_s`] gives and [`check_velocity_limit`] holds the velocity limit to, with a margin), divides by the
//! gear ratio, and applies the homing offset.
//!
//! Homing: `set_zero` makes the current position the joint's zero. The offset, the turn count and the motor
//! angle at that moment form a [`HomingRecord`] that the shell persists atomically; at startup the record is
//! restored only if the stored motor angle agrees with the first live reading (the motor has not been turned by
//! hand while the daemon was down), otherwise the joint stays unhomed. Without homing the position is relative
//! to where the first sample was taken, so only relative motion makes sense (the engine rejects absolute moves).
//!
//! Pure arithmetic on integers and f64: no time, no I/O, no allocation.

use rtd_can::protocol::scaling::{ANGLE_COUNTS_PER_TURN, ANGLE_RAD_PER_LSB as RAD_PER_COUNT};

/// Resolver counts per motor turn (rtd-can's scaling), as the turn counter's integer type.
pub const COUNTS_PER_TURN: i64 = ANGLE_COUNTS_PER_TURN as i64;

/// Default agreement required between a stored and a live motor angle to restore homing: 0.5° of motor shaft
/// (91 counts; 0.006° at the joint through I = 80).
pub const DEFAULT_RESTORE_TOLERANCE_COUNTS: u16 = 91;

/// The fastest motor speed the unwrapping can follow at a given sample period, in rad/s (half a turn per sample).
#[must_use]
pub fn max_motor_speed_rad_s(period_s: f64) -> f64 {
    core::f64::consts::PI / period_s
}

/// The margin a joint's velocity limit keeps below [`max_motor_speed_rad_s`]: a factor 2, so the motor turns at
/// most a quarter turn per cycle even when a plant overshoots the reference velocity.
pub const SPEED_MARGIN: f64 = 0.5;

/// The speed-margin rule: `Err(max)` if a velocity limit of `velocity_rad_s` (joint side) through `gear_ratio`
/// asks the motor for more than [`SPEED_MARGIN`] × [`max_motor_speed_rad_s`] at `period_s`; `max` is the
/// fastest joint velocity limit that passes, rad/s.
///
/// # Errors
/// The fastest velocity limit allowed, when `velocity_rad_s` is above it.
pub fn check_velocity_limit(velocity_rad_s: f64, gear_ratio: f64, period_s: f64) -> Result<(), f64> {
    let max_motor = SPEED_MARGIN * max_motor_speed_rad_s(period_s);
    if velocity_rad_s * gear_ratio > max_motor {
        Err(max_motor / gear_ratio)
    } else {
        Ok(())
    }
}

/// What the shell persists so a restart keeps the joint's zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HomingRecord {
    /// Homing offset in rad, joint side: subtracted from the unwrapped joint angle.
    pub offset_rad: f64,
    /// Whole motor turns of the unwrapped angle when the record was taken (floor, may be negative).
    pub turns: i64,
    /// The single-turn motor angle (resolver counts, 0..=65535) when the record was taken.
    pub motor_angle_raw: u16,
}

/// Result of applying a stored [`HomingRecord`] to the first live reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RestoreOutcome {
    /// The live angle agreed: the joint is homed with the stored offset and turn count.
    Restored,
    /// The live angle differed by this many counts (circular, ≥ 0): the joint starts unhomed.
    Mismatch {
        /// |live − stored| in resolver counts, the short way round the circle.
        difference_counts: u16,
    },
    /// The live angle agreed, but the record puts the joint outside its soft limits (or its offset is not
    /// finite): the joint starts unhomed. Decided by the engine, which knows the limits.
    OutsideLimits {
        /// The position the record gives the joint, rad.
        position_rad: f64,
    },
}

/// `set_zero` before any resolver sample arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("no resolver sample yet: the position is unknown")]
pub struct NoPositionYet;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Homing {
    Unhomed,
    /// A record waits for the first live sample to be checked against.
    Pending {
        record: HomingRecord,
        tolerance_counts: u16,
    },
    Homed {
        offset_rad: f64,
    },
}

/// Turn counter and homing state of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionTracker {
    gear_ratio: f64,
    resolver_offset_rad: f64,
    /// Unwrapped motor angle in counts (turns · 2¹⁶ + raw); `None` before the first sample.
    count: Option<i64>,
    /// `count` after the first sample: where the unhomed coordinates put the joint at start.
    first_count: Option<i64>,
    last_raw: u16,
    homing: Homing,
}

impl PositionTracker {
    /// A tracker for a joint with gear ratio `gear_ratio` (> 0, motor turns per joint turn) and a resolver
    /// mounting offset in motor-shaft rad. Starts unhomed with no position.
    #[must_use]
    pub fn new(gear_ratio: f64, resolver_offset_rad: f64) -> Self {
        Self {
            gear_ratio,
            resolver_offset_rad,
            count: None,
            first_count: None,
            last_raw: 0,
            homing: Homing::Unhomed,
        }
    }

    /// Offer a stored record; it is checked against the first sample given to [`Self::update`] (with
    /// `tolerance_counts` of agreement required). Replaces the current homing if no sample was seen yet;
    /// returns `false` and changes nothing if the tracker already has a position.
    pub fn restore(&mut self, record: HomingRecord, tolerance_counts: u16) -> bool {
        if self.count.is_some() {
            return false;
        }
        self.homing = Homing::Pending {
            record,
            tolerance_counts,
        };
        true
    }

    /// Feed one resolver sample. Returns the outcome of a pending restore, if this sample decided one.
    pub fn update(&mut self, raw: u16) -> Option<RestoreOutcome> {
        let outcome = self.unwrap_sample(raw);
        if self.first_count.is_none() {
            self.first_count = self.count;
        }
        outcome
    }

    /// Feed one sample whose exact move since the previous one is known (`step`, counts: a CiA 402 drive's
    /// multi-turn position actual): the count follows it, however far, instead of the short way round; without a
    /// previous sample (or `step` `None`) as [`Self::update`].
    pub fn update_by(&mut self, raw: u16, step: Option<i64>) -> Option<RestoreOutcome> {
        match (self.count, step) {
            (Some(count), Some(step)) => {
                self.count = Some(count.wrapping_add(step));
                self.last_raw = raw;
                None
            }
            _ => self.update(raw),
        }
    }

    fn unwrap_sample(&mut self, raw: u16) -> Option<RestoreOutcome> {
        match self.count {
            Some(count) => {
                // Two's-complement difference is the short way round the circle.
                let step = i64::from(raw.wrapping_sub(self.last_raw) as i16);
                self.count = Some(count.wrapping_add(step));
                self.last_raw = raw;
                None
            }
            None => {
                self.last_raw = raw;
                match self.homing {
                    Homing::Pending {
                        record,
                        tolerance_counts,
                    } => {
                        let diff = raw.wrapping_sub(record.motor_angle_raw) as i16;
                        let stored = record
                            .turns
                            .saturating_mul(COUNTS_PER_TURN)
                            .saturating_add(i64::from(record.motor_angle_raw));
                        if diff.unsigned_abs() <= tolerance_counts {
                            self.count = Some(stored.saturating_add(i64::from(diff)));
                            self.homing = Homing::Homed {
                                offset_rad: record.offset_rad,
                            };
                            Some(RestoreOutcome::Restored)
                        } else {
                            self.count = Some(i64::from(raw));
                            self.homing = Homing::Unhomed;
                            Some(RestoreOutcome::Mismatch {
                                difference_counts: diff.unsigned_abs(),
                            })
                        }
                    }
                    Homing::Unhomed | Homing::Homed { .. } => {
                        self.count = Some(i64::from(raw));
                        None
                    }
                }
            }
        }
    }

    /// Joint angle in rad without the homing offset (relative to the first sample's turn), if known.
    fn unhomed_rad(&self) -> Option<f64> {
        self.count.map(|c| self.joint_rad(c))
    }

    fn joint_rad(&self, count: i64) -> f64 {
        (count as f64 * RAD_PER_COUNT - self.resolver_offset_rad) / self.gear_ratio
    }

    /// Where the joint was at the first sample, in the coordinates [`Self::position_rad`] uses while unhomed
    /// (the centre of the unhomed travel); `None` before the first sample.
    #[must_use]
    pub fn unhomed_origin_rad(&self) -> Option<f64> {
        self.first_count.map(|c| self.joint_rad(c))
    }

    /// Drop the homing (a restored record the engine refuses): the position becomes unhomed again.
    pub fn forget_homing(&mut self) {
        self.homing = Homing::Unhomed;
    }

    /// Joint position in rad: homed if [`Self::is_homed`], else relative to the start-up turn. `None` before
    /// the first sample.
    #[must_use]
    pub fn position_rad(&self) -> Option<f64> {
        let offset = match self.homing {
            Homing::Homed { offset_rad } => offset_rad,
            Homing::Unhomed | Homing::Pending { .. } => 0.0,
        };
        self.unhomed_rad().map(|p| p - offset)
    }

    /// True once `set_zero` ran or a stored record was restored.
    #[must_use]
    pub fn is_homed(&self) -> bool {
        matches!(self.homing, Homing::Homed { .. })
    }

    /// Homing: make the current position read `position_rad` (0 for "here is zero") and return the record to
    /// persist.
    ///
    /// # Errors
    /// [`NoPositionYet`] before the first sample.
    pub fn set_zero(&mut self, position_rad: f64) -> Result<HomingRecord, NoPositionYet> {
        let offset_rad = self.unhomed_rad().ok_or(NoPositionYet)? - position_rad;
        self.homing = Homing::Homed { offset_rad };
        self.record().ok_or(NoPositionYet)
    }

    /// The record describing the current homing and turn count (to persist, e.g. at shutdown), if homed.
    #[must_use]
    pub fn record(&self) -> Option<HomingRecord> {
        match (self.homing, self.count) {
            (Homing::Homed { offset_rad }, Some(count)) => Some(HomingRecord {
                offset_rad,
                turns: count.div_euclid(COUNTS_PER_TURN),
                // rem_euclid of 2^16 is in 0..2^16, so the conversion cannot fail.
                motor_angle_raw: u16::try_from(count.rem_euclid(COUNTS_PER_TURN)).unwrap_or(0),
            }),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::TAU;

    fn raw_of(motor_rad: f64) -> u16 {
        (motor_rad.rem_euclid(TAU) / RAD_PER_COUNT).round() as i64 as u16
    }

    #[test]
    fn counts_turns_both_ways_through_the_gear() {
        let mut t = PositionTracker::new(80.0, 0.0);
        assert_eq!(t.position_rad(), None);
        // Drive the motor 3.3 turns forward and back in 0.3 rad steps (< half a turn).
        let mut motor = 0.0_f64;
        t.update(raw_of(motor));
        for _ in 0..70 {
            motor += 0.3;
            t.update(raw_of(motor));
        }
        let p = t.position_rad().unwrap();
        assert!(
            (p - motor / 80.0).abs() < 2.0 * RAD_PER_COUNT,
            "{p} vs {}",
            motor / 80.0
        );
        for _ in 0..150 {
            motor -= 0.3;
            t.update(raw_of(motor));
        }
        let p = t.position_rad().unwrap();
        assert!(motor < -TAU);
        assert!((p - motor / 80.0).abs() < 2.0 * RAD_PER_COUNT);
    }

    #[test]
    fn set_zero_and_resolver_offset() {
        let mut t = PositionTracker::new(10.0, 1.0);
        t.update(raw_of(3.0));
        assert!((t.position_rad().unwrap() - 0.2).abs() < 1e-3);
        assert!(!t.is_homed());
        let rec = t.set_zero(0.0).unwrap();
        assert!(t.is_homed());
        assert!(t.position_rad().unwrap().abs() < 1e-12);
        t.set_zero(1.5).unwrap();
        assert!((t.position_rad().unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(rec.turns, 0);
        assert_eq!(rec.motor_angle_raw, raw_of(3.0));
    }

    #[test]
    fn set_zero_needs_a_sample() {
        let mut t = PositionTracker::new(80.0, 0.0);
        assert_eq!(t.set_zero(0.0), Err(NoPositionYet));
        assert_eq!(t.record(), None);
    }

    #[test]
    fn restore_accepts_an_agreeing_angle_across_the_wrap() {
        // Record taken at -2 turns, raw 65530; the live reading is 20 counts further, across the wrap.
        let rec = HomingRecord {
            offset_rad: 0.25,
            turns: -2,
            motor_angle_raw: 65530,
        };
        let mut t = PositionTracker::new(80.0, 0.0);
        assert!(t.restore(rec, DEFAULT_RESTORE_TOLERANCE_COUNTS));
        assert!(!t.is_homed());
        assert_eq!(t.update(14), Some(RestoreOutcome::Restored));
        assert!(t.is_homed());
        let count = -2 * COUNTS_PER_TURN + 65530 + 20;
        let expect = count as f64 * RAD_PER_COUNT / 80.0 - 0.25;
        assert!((t.position_rad().unwrap() - expect).abs() < 1e-12);
        let now = t.record().unwrap();
        assert_eq!((now.turns, now.motor_angle_raw), (-1, 14));
        // A later restore is refused: the tracker already has a position.
        assert!(!t.restore(rec, 10));
    }

    #[test]
    fn restore_rejects_a_moved_motor() {
        let rec = HomingRecord {
            offset_rad: 0.25,
            turns: 5,
            motor_angle_raw: 1000,
        };
        let mut t = PositionTracker::new(80.0, 0.0);
        t.restore(rec, DEFAULT_RESTORE_TOLERANCE_COUNTS);
        assert_eq!(
            t.update(1200),
            Some(RestoreOutcome::Mismatch {
                difference_counts: 200
            })
        );
        assert!(!t.is_homed());
        assert_eq!(t.record(), None);
        assert!((t.position_rad().unwrap() - 1200.0 * RAD_PER_COUNT / 80.0).abs() < 1e-12);
    }

    #[test]
    fn record_round_trips_through_restore() {
        let mut a = PositionTracker::new(80.0, 0.1);
        a.update(0);
        for k in 1..=400u32 {
            a.update((k * 3000 % 65536) as u16);
        }
        a.set_zero(0.3).unwrap();
        for k in 401..=900u32 {
            a.update((k * 3000 % 65536) as u16);
        }
        let rec = a.record().unwrap();
        let mut b = PositionTracker::new(80.0, 0.1);
        b.restore(rec, 0);
        assert_eq!(b.update(rec.motor_angle_raw), Some(RestoreOutcome::Restored));
        assert_eq!(a.position_rad(), b.position_rad());
    }
}
