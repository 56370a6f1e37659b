//! The resolver board's view of the joint: motor-shaft angle wrapped to one turn and quantized like the
//! AD2S1210's position register, velocity as the converter tracks it, and optional seeded noise.
//!
//! The resolver sits on the motor shaft, so it sees `θ_m = I θ_j` and wraps every motor turn; the
//! daemon unwraps. Raw wire scaling (velocity LSB, frame layout) belongs to `rtd-can`'s protocol; this
//! module returns the angle as a 16-bit fraction of a turn and the velocity in rad/s. It does not model
//! the converter's tracking-loop dynamics (a type-II loop with kHz bandwidth, far above the position
//! loop's) or its fault detection.

use core::f64::consts::TAU;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// Resolution of the paper's converter mode: 16 bits per motor turn.
pub const RESOLVER_BITS: u32 = 16;

/// Counts per motor turn of a reading: `2^RESOLVER_BITS` (a lower resolution is MSB-aligned, so one turn is
/// always this many counts). rtd-can's wire scaling of the resolver sample is this.
pub const COUNTS_PER_TURN: u32 = 1 << RESOLVER_BITS;

/// One count of a reading, rad of motor shaft: `2π / COUNTS_PER_TURN`.
pub const RAD_PER_COUNT: f64 = TAU / COUNTS_PER_TURN as f64;

/// `θ` wrapped to `[0, 2π)`.
#[must_use]
pub fn wrap_turn(theta_rad: f64) -> f64 {
    let w = theta_rad.rem_euclid(TAU);
    // rem_euclid can return exactly TAU for tiny negative inputs after rounding.
    if w >= TAU { 0.0 } else { w }
}

/// The motor-shaft angle as the AD2S1210 reports it: wrapped to one turn, truncated to `bits` bits
/// (clamped to 1..=16) and MSB-aligned in a `u16`, so that one turn is always 65536 counts and a
/// 12-bit reading has its 4 low bits zero. Non-finite input reads as 0.
#[must_use]
pub fn quantize_motor_angle(theta_motor_rad: f64, bits: u32) -> u16 {
    if !theta_motor_rad.is_finite() {
        return 0;
    }
    let bits = bits.clamp(1, RESOLVER_BITS);
    let counts = f64::from(1u32 << bits);
    let code = (wrap_turn(theta_motor_rad) / TAU * counts).floor();
    // `code` is in [0, counts) by construction; the clamp guards the rounding edge.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let code = code.clamp(0.0, counts - 1.0) as u32;
    let aligned = code << (RESOLVER_BITS - bits);
    u16::try_from(aligned).unwrap_or(u16::MAX)
}

/// The angle of a raw 16-bit reading, rad in `[0, 2π)` (inverse of [`quantize_motor_angle`] at 16 bits,
/// to within one count).
#[must_use]
pub fn raw_to_motor_angle(raw: u16) -> f64 {
    f64::from(raw) * RAD_PER_COUNT
}

/// Resolver board configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResolverConfig {
    /// Resolution, bits per motor turn (10, 12, 14 or 16 on the AD2S1210; default 16).
    pub bits: u32,
    /// Standard deviation of white Gaussian noise on the motor angle, rad (≥ 0; default 0).
    pub angle_noise_rad: f64,
    /// Standard deviation of white Gaussian noise on the motor velocity, rad/s (≥ 0; default 0).
    pub velocity_noise_rad_s: f64,
}

impl Default for ResolverConfig {
    fn default() -> Self {
        Self {
            bits: RESOLVER_BITS,
            angle_noise_rad: 0.0,
            velocity_noise_rad_s: 0.0,
        }
    }
}

/// One reading of the resolver board.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResolverReading {
    /// Motor-shaft angle, one turn = 65536 counts (see [`quantize_motor_angle`]).
    pub angle_raw: u16,
    /// Motor-shaft velocity, rad/s (true rate plus noise; the wire quantization is rtd-can's).
    pub velocity_rad_s: f64,
}

/// The resolver with its seeded noise source.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolver {
    config: ResolverConfig,
    rng: Pcg64,
}

impl Resolver {
    /// A resolver whose noise comes from PCG-64 seeded with `seed` (same seed, same readings).
    #[must_use]
    pub fn new(config: ResolverConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Pcg64::seed_from_u64(seed),
        }
    }

    /// The configuration.
    #[must_use]
    pub const fn config(&self) -> &ResolverConfig {
        &self.config
    }

    /// Reads the converter at motor angle `theta_motor_rad` (unwrapped) and rate `omega_motor_rad_s`.
    /// Draws random numbers only for non-zero noise settings.
    pub fn read(&mut self, theta_motor_rad: f64, omega_motor_rad_s: f64) -> ResolverReading {
        let angle_noise = self.gaussian(self.config.angle_noise_rad);
        let velocity_noise = self.gaussian(self.config.velocity_noise_rad_s);
        ResolverReading {
            angle_raw: quantize_motor_angle(theta_motor_rad + angle_noise, self.config.bits),
            velocity_rad_s: omega_motor_rad_s + velocity_noise,
        }
    }

    /// A zero-mean Gaussian sample with standard deviation `sigma` (Box–Muller), 0 without a draw for
    /// `sigma <= 0` or NaN.
    fn gaussian(&mut self, sigma: f64) -> f64 {
        if sigma.is_nan() || sigma <= 0.0 {
            return 0.0;
        }
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random::<f64>();
        sigma * (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantization_wraps_and_truncates() {
        assert_eq!(quantize_motor_angle(0.0, 16), 0);
        assert_eq!(quantize_motor_angle(TAU * 0.25, 16), 16384);
        assert_eq!(quantize_motor_angle(TAU * 3.25, 16), 16384);
        assert_eq!(quantize_motor_angle(-TAU * 0.25, 16), 49152);
        assert_eq!(quantize_motor_angle(TAU - 1e-9, 16), 65535);
        assert_eq!(quantize_motor_angle(-1e-300, 16), 0);
        // One count is 2π/65536: just below a count edge truncates down.
        let lsb = TAU / 65536.0;
        assert_eq!(quantize_motor_angle(lsb * 10.999, 16), 10);
        assert_eq!(quantize_motor_angle(f64::NAN, 16), 0);
    }

    #[test]
    fn lower_resolutions_are_msb_aligned() {
        let theta = TAU * 0.3;
        let q12 = quantize_motor_angle(theta, 12);
        assert_eq!(q12 & 0x000F, 0);
        assert_eq!(q12 >> 4, quantize_motor_angle(theta, 16) >> 4);
    }

    #[test]
    fn raw_round_trips_within_one_count() {
        for k in 0..1000u32 {
            let theta = f64::from(k) * 0.0137;
            let back = raw_to_motor_angle(quantize_motor_angle(theta, 16));
            let err = wrap_turn(theta) - back;
            assert!((0.0..TAU / 65536.0).contains(&err), "{theta}: {err}");
        }
    }

    #[test]
    fn noise_is_seeded_and_has_the_configured_spread() {
        let cfg = ResolverConfig {
            velocity_noise_rad_s: 0.5,
            ..ResolverConfig::default()
        };
        let mut a = Resolver::new(cfg, 9);
        let mut b = Resolver::new(cfg, 9);
        let n = 20_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let ra = a.read(1.0, 10.0);
            assert_eq!(ra, b.read(1.0, 10.0));
            sum2 += (ra.velocity_rad_s - 10.0).powi(2);
        }
        let sigma = (sum2 / f64::from(n)).sqrt();
        assert!((sigma - 0.5).abs() < 0.02, "sigma = {sigma}");
        let mut quiet = Resolver::new(ResolverConfig::default(), 1);
        assert_eq!(quiet.read(1.0, 10.0).velocity_rad_s, 10.0);
    }
}
