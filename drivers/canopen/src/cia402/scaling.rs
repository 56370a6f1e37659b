//! Scaling between the drive's units and rtd's: position and velocity in increments of the motor
//! encoder (through the gear to the joint), torque in per mille of the motor's rated torque (0x6076).
//! Encoding rounds and saturates; NaN becomes 0 only where the caller asks (see each function).

use core::f64::consts::TAU;

/// A drive's scaling, from configuration (or its objects 0x608F, 0x6091, 0x6076).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaling {
    /// Encoder increments per motor revolution (0x608F: increments / motor revolutions).
    pub increments_per_motor_rev: f64,
    /// Motor revolutions per joint revolution (0x6091: motor / shaft revolutions; the paper's 80).
    pub gear_ratio: f64,
    /// The motor's rated torque, N·m (0x6076 is in mN·m).
    pub rated_torque_nm: f64,
}

fn saturate_i32(x: f64) -> Option<i32> {
    if x.is_nan() {
        return None;
    }
    // Clamped to the i32 range first: the cast is exact after rounding.
    #[allow(clippy::cast_possible_truncation)]
    Some(x.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32)
}

impl Scaling {
    /// Increments per joint radian.
    #[must_use]
    pub fn increments_per_rad(&self) -> f64 {
        self.increments_per_motor_rev * self.gear_ratio / TAU
    }

    /// Joint position, rad, of a position in increments.
    #[must_use]
    pub fn position_rad(&self, increments: i32) -> f64 {
        f64::from(increments) / self.increments_per_rad()
    }

    /// Joint velocity, rad/s, of increments per second.
    #[must_use]
    pub fn velocity_rad_s(&self, increments_per_s: i32) -> f64 {
        f64::from(increments_per_s) / self.increments_per_rad()
    }

    /// Increments of a joint position, rounded and saturated; `None` for NaN.
    #[must_use]
    pub fn position_increments(&self, rad: f64) -> Option<i32> {
        saturate_i32(rad * self.increments_per_rad())
    }

    /// Increments per second of a joint velocity; `None` for NaN.
    #[must_use]
    pub fn velocity_increments(&self, rad_s: f64) -> Option<i32> {
        saturate_i32(rad_s * self.increments_per_rad())
    }

    /// Motor torque, N·m, of a per-mille value.
    #[must_use]
    pub fn torque_nm(&self, per_mille: i16) -> f64 {
        f64::from(per_mille) * self.rated_torque_nm / 1000.0
    }

    /// Per mille of the rated torque for a motor torque, rounded and saturated to ±32767; `None` for NaN.
    #[must_use]
    pub fn torque_per_mille(&self, nm: f64) -> Option<i16> {
        if nm.is_nan() {
            return None;
        }
        let raw = (nm / self.rated_torque_nm * 1000.0).round();
        // Clamped to the i16 range: exact.
        #[allow(clippy::cast_possible_truncation)]
        Some(raw.clamp(-32767.0, 32767.0) as i16)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_round_trips_and_saturates() {
        let s = Scaling {
            increments_per_motor_rev: 65536.0,
            gear_ratio: 80.0,
            rated_torque_nm: 0.5,
        };
        assert_eq!(s.position_increments(TAU), Some(65536 * 80));
        assert!((s.position_rad(65536 * 80) - TAU).abs() < 1e-12);
        assert_eq!(s.position_increments(1e12), Some(i32::MAX));
        assert_eq!(s.position_increments(f64::NAN), None);
        assert_eq!(s.torque_per_mille(0.25), Some(500));
        assert_eq!(s.torque_per_mille(-1e9), Some(-32767));
        assert!((s.torque_nm(500) - 0.25).abs() < 1e-12);
        assert_eq!(s.torque_per_mille(f64::NAN), None);
        assert!((s.velocity_rad_s(s.velocity_increments(1.5).unwrap()) - 1.5).abs() < 1e-5);
    }
}
