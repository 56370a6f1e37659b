//! Physical value <-> raw wire integer, defined once.
//!
//! Every scaled signal is `physical = raw * FACTOR` (offset 0), the same factor the DBC file states.
//! Encoding rounds to the nearest raw step and **saturates** at the raw range (±infinity saturate too);
//! NaN is rejected with [`EncodeError::NotANumber`], because no raw value means "unknown" and silently
//! sending 0 A or the range end would both be wrong. Decoding is exact (every raw value has a meaning).

use super::EncodeError;
use super::error::Signal;

/// Current LSB of i_q / i_d (command and measurement), A. Raw is `i16`: ±32.767 A.
pub const CURRENT_A_PER_LSB: f64 = 0.001;
/// DC bus voltage LSB, V. Raw is `u16`: 0..=655.35 V.
pub const VBUS_V_PER_LSB: f64 = 0.01;
/// Temperature LSB, °C. Raw is `i16`: ±3276.7 °C (sensor range is far smaller; the wire range is not a limit).
pub const TEMPERATURE_C_PER_LSB: f64 = 0.1;

/// Counts of the AD2S1210 angle per motor-shaft turn (16-bit resolution mode): the frame carries the
/// converter's reading as rtd-model's resolver defines it ([`rtd_model::resolver::COUNTS_PER_TURN`]).
pub const ANGLE_COUNTS_PER_TURN: u32 = rtd_model::resolver::COUNTS_PER_TURN;
/// Motor-shaft angle LSB, rad: 2π / 65536 ([`rtd_model::resolver::RAD_PER_COUNT`]).
pub const ANGLE_RAD_PER_LSB: f64 = rtd_model::resolver::RAD_PER_COUNT;

/// AD2S1210 maximum tracking rate in 16-bit mode with the nominal 8.192 MHz CLKIN, rev/s
/// (datasheet, "Resolution" / maximum tracking rate table). The 16-bit velocity word is a signed
/// fraction of this full scale. Cross-checked against the Linux IIO `ad2s1210` driver: its 16-bit
/// scales are 2π · 125 / 2^15 rad/s per LSB at 8.192 MHz (velocity) and 95 874 nrad per LSB (angle).
/// The rate scales with CLKIN; a board with another crystal must rescale before sending.
pub const VELOCITY_FULL_SCALE_REV_S: f64 = 125.0;
/// Motor-shaft velocity LSB, rad/s: 2π · 125 rev/s / 32768 ≈ 0.023968 rad/s.
pub const VELOCITY_RAD_S_PER_LSB: f64 = core::f64::consts::TAU * VELOCITY_FULL_SCALE_REV_S / 32_768.0;

/// Resolver angle raw (0..=65535, one motor turn) -> motor-shaft angle in rad, 0 <= angle < 2π.
#[must_use]
pub fn angle_raw_to_rad(raw: u16) -> f64 {
    f64::from(raw) * ANGLE_RAD_PER_LSB
}

/// Motor-shaft angle in rad (any value; wrapped to one turn) -> nearest resolver count.
/// NaN and infinities map to `None`.
#[must_use]
pub fn angle_rad_to_raw(rad: f64) -> Option<u16> {
    if !rad.is_finite() {
        return None;
    }
    let counts = (rad / ANGLE_RAD_PER_LSB)
        .round()
        .rem_euclid(f64::from(ANGLE_COUNTS_PER_TURN));
    // 0 <= counts < 65536 after rem_euclid; the cast is exact. A rounding up to exactly 65536 cannot
    // survive rem_euclid, but clamp anyway so the cast can never saturate.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let raw = counts.clamp(0.0, 65_535.0) as u16;
    Some(raw)
}

/// Resolver velocity raw -> motor-shaft velocity in rad/s (±785.4 rad/s full scale).
#[must_use]
pub fn velocity_raw_to_rad_s(raw: i16) -> f64 {
    f64::from(raw) * VELOCITY_RAD_S_PER_LSB
}

/// Motor-shaft velocity in rad/s -> raw, rounded and saturated at the AD2S1210 full scale; NaN -> `None`.
#[must_use]
pub fn velocity_rad_s_to_raw(rad_s: f64) -> Option<i16> {
    if rad_s.is_nan() {
        return None;
    }
    let r = (rad_s / VELOCITY_RAD_S_PER_LSB)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX));
    // clamped to the i16 range, exact integer: lossless.
    #[allow(clippy::cast_possible_truncation)]
    Some(r as i16)
}

/// `value / lsb` rounded and saturated to `i16`; NaN is an error naming `signal`.
pub(crate) fn to_i16(value: f32, lsb: f64, signal: Signal) -> Result<i16, EncodeError> {
    if value.is_nan() {
        return Err(EncodeError::NotANumber(signal));
    }
    // f64 so that the division and rounding are exact for every f32 input.
    let r = (f64::from(value) / lsb)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX));
    #[allow(clippy::cast_possible_truncation)]
    Ok(r as i16)
}

/// `value / lsb` rounded and saturated to `u16`; NaN is an error naming `signal`.
pub(crate) fn to_u16(value: f32, lsb: f64, signal: Signal) -> Result<u16, EncodeError> {
    if value.is_nan() {
        return Err(EncodeError::NotANumber(signal));
    }
    let r = (f64::from(value) / lsb).round().clamp(0.0, f64::from(u16::MAX));
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    Ok(r as u16)
}

/// `raw * lsb` as `f32` (computed in f64, then rounded once).
pub(crate) fn from_i16(raw: i16, lsb: f64) -> f32 {
    #[allow(clippy::cast_possible_truncation)]
    let v = (f64::from(raw) * lsb) as f32;
    v
}

/// `raw * lsb` as `f32` (computed in f64, then rounded once).
pub(crate) fn from_u16(raw: u16, lsb: f64) -> f32 {
    #[allow(clippy::cast_possible_truncation)]
    let v = (f64::from(raw) * lsb) as f32;
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn current_saturates_and_rejects_nan() {
        assert_eq!(to_i16(1.2345, CURRENT_A_PER_LSB, Signal::IqCommand), Ok(1235));
        assert_eq!(to_i16(-0.0004, CURRENT_A_PER_LSB, Signal::IqCommand), Ok(0));
        assert_eq!(to_i16(40.0, CURRENT_A_PER_LSB, Signal::IqCommand), Ok(i16::MAX));
        assert_eq!(
            to_i16(f32::NEG_INFINITY, CURRENT_A_PER_LSB, Signal::IqCommand),
            Ok(i16::MIN)
        );
        assert_eq!(
            to_i16(f32::NAN, CURRENT_A_PER_LSB, Signal::IqCommand),
            Err(EncodeError::NotANumber(Signal::IqCommand))
        );
        assert_eq!(to_u16(-5.0, VBUS_V_PER_LSB, Signal::BusVoltage), Ok(0));
        assert_eq!(to_u16(48.004, VBUS_V_PER_LSB, Signal::BusVoltage), Ok(4800));
        assert_eq!(to_u16(1e9, VBUS_V_PER_LSB, Signal::BusVoltage), Ok(u16::MAX));
    }

    #[test]
    fn raw_values_decode_exactly_to_their_f32() {
        assert_eq!(from_i16(1235, CURRENT_A_PER_LSB), 1.235_f32);
        assert_eq!(from_i16(-32768, CURRENT_A_PER_LSB), -32.768_f32);
        assert_eq!(from_u16(4800, VBUS_V_PER_LSB), 48.0_f32);
        assert_eq!(from_i16(-400, TEMPERATURE_C_PER_LSB), -40.0_f32);
    }

    #[test]
    fn every_raw_current_survives_decode_encode() {
        for raw in i16::MIN..=i16::MAX {
            let a = from_i16(raw, CURRENT_A_PER_LSB);
            assert_eq!(to_i16(a, CURRENT_A_PER_LSB, Signal::IqMeasured), Ok(raw));
        }
    }

    #[test]
    fn angle_wraps_to_one_turn() {
        assert_eq!(angle_rad_to_raw(0.0), Some(0));
        assert_eq!(angle_rad_to_raw(core::f64::consts::PI), Some(32_768));
        assert_eq!(angle_rad_to_raw(-ANGLE_RAD_PER_LSB), Some(65_535));
        assert_eq!(angle_rad_to_raw(core::f64::consts::TAU), Some(0));
        assert_eq!(angle_rad_to_raw(f64::NAN), None);
        assert_eq!(angle_rad_to_raw(f64::INFINITY), None);
        for raw in [0u16, 1, 12_345, 65_535] {
            assert_eq!(angle_rad_to_raw(angle_raw_to_rad(raw)), Some(raw));
        }
        assert!(angle_raw_to_rad(u16::MAX) < core::f64::consts::TAU);
    }

    #[test]
    fn velocity_full_scale_is_125_rev_per_s() {
        let fs = velocity_raw_to_rad_s(i16::MAX) + VELOCITY_RAD_S_PER_LSB;
        assert!((fs - 125.0 * core::f64::consts::TAU).abs() < 1e-9);
        assert_eq!(velocity_rad_s_to_raw(1e6), Some(i16::MAX));
        assert_eq!(velocity_rad_s_to_raw(-1e6), Some(i16::MIN));
        assert_eq!(velocity_rad_s_to_raw(f64::NAN), None);
        assert_eq!(velocity_rad_s_to_raw(velocity_raw_to_rad_s(-1234)), Some(-1234));
    }
}
