//! The controller that runs every cycle: a Tustin discretization of a [`TransferFunction`], realized as a
//! cascade of first/second-order **delta-operator** sections in f64.
//!
//! # Why this realization
//! K_r's slow pole (−9.93e-4 rad/s) maps to `z = 1 − ε` with `ε ≈ 9.93e-7` at 1 kHz (1.99e-6 at 500 Hz). A
//! direct form stores `z`-polynomial coefficients whose sum (the DC behaviour) is a difference of numbers of
//! order 1 that is ~1e-9 of them: 10 significant digits lose 17 % of the DC gain, and f32 rounds the pole
//! onto `z = 1` (`paper-notes.md`; see the test `naive_direct_form_in_f32_puts_a_pole_on_the_unit_circle`).
//! Here each root is kept as `ε = 1 − z`, computed in closed form from the continuous root
//! (`ε = −2r/(c − r)`, `c = 2/T`), and every section is written in `δ = z − 1`:
//!
//! ```text
//! H(δ) = g · Π_k N_k(δ)/D_k(δ),  D_k = δ² + a1 δ + a0  (or δ + a0),  N_k = δ² + b1 δ + b0  (or δ + b0)
//! ```
//!
//! so the coefficients are sums and products of the ε's, each accurate to a few ulps *relative*, and the DC
//! gain `g · Π b0/a0` is a ratio of accurately known small numbers (reproduced to ~1e-15 here). Each section
//! runs as a transposed direct form II in which the delay `z⁻¹` is replaced by the accumulator `δ⁻¹`
//! (`w ← w + input`):
//!
//! ```text
//! second order:  y = x + w1;   w1 ← w1 + b1·x − a1·y + w2;   w2 ← w2 + b0·x − a0·y
//! first order:   y = x + w1;   w1 ← w1 + b0·x − a0·y
//! ```
//!
//! The state therefore holds integrated quantities of normal size instead of near-cancelling differences.
//! For K_r at 1 kHz the cascade is `[complex pole pair −30.6 ± 38.6j with zeros −1.78 and ∞ (z = −1)]` →
//! `[slow pole −9.93e-4 with zero −0.311]`; the sections are ordered fastest first so that the slowest
//! (nearly integrating) one is last, where [`DiscreteController::step_limited`] and
//! [`DiscreteController::reset_to_output`] act on it.
//!
//! # Saturation and anti-windup
//! The current limit is the caller's (it belongs to the joint's config); [`DiscreteController::step_limited`]
//! takes it, returns the clamped output and applies **conditional integration** to the last (slowest)
//! section: while the output is saturated, that section's state is not advanced when advancing it would push
//! the output further into the limit. The faster sections keep running on the true error (they are stable and
//! forget quickly), so the controller state stays what the linear controller would hold, minus the integrated
//! excess. The slow pole is nearly an integrator (time constant 1007 s), so without this the state winds up.
//! Measured on the nominal plant (tests in `discrete::tests::windup`), a 3π/2 step: unsaturated loop 1.8 %
//! overshoot; limit 1 A (saturated ~70 ms) or 0.3 A (~150 ms): 0.0 % / 0.3 % with anti-windup, 9.3 % / 11 %
//! with a bare clamp. A joint blocked for 3 s and then released: with a limit below the non-integrating part
//! of the output (0.3 A) the recovery stays clean (< 1 %, bare clamp 72 %); with 1 A the slow section is
//! allowed to supply the missing 0.4 A while blocked and must unwind it after release (41 %, bare clamp
//! 70 %), so a blocked joint is a case for the caller's saturation-time fault, not something the controller
//! can undo.
//!
//! # Bumpless start
//! [`DiscreteController::reset`] zeroes the state: with the setpoint taken from the measured position the
//! error is zero and so is the output. [`DiscreteController::reset_to_output`] instead loads the state that
//! outputs `u0` at zero error (e.g. to hand over from a holding current without a step); it is an exact
//! equilibrium only if the last section has a pole at `z = 1`, otherwise the output relaxes with that
//! section's slowest pole (time constant `T/a0`, 1007 s for K_r).
//!
//! Per-cycle methods ([`DiscreteController::step`], [`DiscreteController::step_limited`]) use fixed arrays:
//! no allocation, no branches on data other than the saturation test.

mod factor;
#[cfg(test)]
mod tests;

use num_complex::Complex64;

use crate::poly::RootsError;
use crate::tf::TransferFunction;
use factor::Root;

/// Largest controller order [`DiscreteController`] realizes (state dimension).
pub const MAX_ORDER: usize = 8;

/// Why a transfer function could not be discretized.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DiscretizeError {
    /// The period is not a finite positive number of seconds.
    #[error("sample period {period_s} s is not finite and positive")]
    InvalidPeriod {
        /// The rejected period, s.
        period_s: f64,
    },
    /// The pre-warping frequency is not in `(0, π/T)` rad/s.
    #[error("pre-warp frequency {omega_rad_s} rad/s is not in (0, π/T)")]
    InvalidPrewarp {
        /// The rejected frequency, rad/s.
        omega_rad_s: f64,
    },
    /// The controller's order exceeds [`MAX_ORDER`].
    #[error("controller order {order} exceeds the maximum {max}")]
    OrderTooHigh {
        /// Order of the transfer function.
        order: usize,
        /// [`MAX_ORDER`].
        max: usize,
    },
    /// Poles or zeros could not be computed.
    #[error("roots of the transfer function: {0}")]
    Roots(#[from] RootsError),
    /// A pole or zero sits at `s = c` (`2/T` or the pre-warp constant), which Tustin maps to `z = ∞`.
    #[error("a root at s = {s_rad_s} rad/s maps to z = infinity under Tustin")]
    RootAtBilinearSingularity {
        /// The offending root, rad/s.
        s_rad_s: f64,
    },
    /// The discretization produced a non-finite coefficient.
    #[error("the discretization produced a non-finite coefficient")]
    NonFinite,
}

/// Why [`DiscreteController::reset_to_output`] could not load the requested output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ResetError {
    /// The controller is a static gain (no state), so only its zero-error output 0 is possible.
    #[error("the controller has no state")]
    NoState,
    /// The controller's gain is zero.
    #[error("the controller gain is zero")]
    ZeroGain,
    /// The requested output is not finite.
    #[error("the requested output is not finite")]
    NonFinite,
}

/// Coefficients of one delta-operator section, `(δ² + b1 δ + b0)/(δ² + a1 δ + a0)` or `(δ + b0)/(δ + a0)`,
/// with `δ = z − 1` (dimensionless per sample).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionCoefficients {
    /// 1 or 2.
    pub order: u8,
    /// Denominator `δ¹` coefficient (0 for first order).
    pub a1: f64,
    /// Denominator `δ⁰` coefficient: `ε` of the pole (first order) or the product of the two ε's.
    pub a0: f64,
    /// Numerator `δ¹` coefficient (0 for first order).
    pub b1: f64,
    /// Numerator `δ⁰` coefficient.
    pub b0: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Section {
    c: SectionCoefficients,
    w1: f64,
    w2: f64,
}

impl Section {
    const EMPTY: Self = Self {
        c: SectionCoefficients {
            order: 1,
            a1: 0.0,
            a0: 0.0,
            b1: 0.0,
            b0: 0.0,
        },
        w1: 0.0,
        w2: 0.0,
    };

    #[inline]
    fn output(&self, x: f64) -> f64 {
        x + self.w1
    }

    #[inline]
    fn advance(&mut self, x: f64, y: f64) {
        let c = &self.c;
        if c.order == 2 {
            let w2 = self.w2;
            self.w2 += c.b0 * x - c.a0 * y;
            self.w1 += c.b1 * x - c.a1 * y + w2;
        } else {
            self.w1 += c.b0 * x - c.a0 * y;
        }
    }

    /// The change of `w1` that [`Section::advance`] would make.
    #[inline]
    fn w1_increment(&self, x: f64, y: f64) -> f64 {
        let c = &self.c;
        if c.order == 2 {
            c.b1 * x - c.a1 * y + self.w2
        } else {
            c.b0 * x - c.a0 * y
        }
    }

    fn eval_delta(&self, d: Complex64) -> Complex64 {
        let c = &self.c;
        if c.order == 2 {
            (d * d + d * c.b1 + c.b0) / (d * d + d * c.a1 + c.a0)
        } else {
            (d + c.b0) / (d + c.a0)
        }
    }
}

/// A discrete-time controller `e (rad) → i_q (A)` at a fixed period: cascade of delta-operator sections (see
/// the module docs for the realization and its numbers). `Clone` (not `Copy`, so state is not duplicated by
/// accident); fixed-size, no heap.
#[derive(Clone, Debug, PartialEq)]
pub struct DiscreteController {
    period_s: f64,
    gain: f64,
    len: usize,
    sections: [Section; MAX_ORDER],
}

impl DiscreteController {
    /// Tustin (bilinear, `s = (2/T)(z − 1)/(z + 1)`) discretization of `tf` at `period_s` seconds, without
    /// pre-warping. Startup-time: allocates while factoring, the result does not.
    ///
    /// # Errors
    /// [`DiscretizeError`] for an invalid period, too high an order, root-finding failure or a root at
    /// `s = 2/T`.
    pub fn tustin(tf: &TransferFunction, period_s: f64) -> Result<Self, DiscretizeError> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(DiscretizeError::InvalidPeriod { period_s });
        }
        Self::bilinear(tf, period_s, 2.0 / period_s)
    }

    /// Tustin with pre-warping: `s = (ω₀/tan(ω₀T/2))(z − 1)/(z + 1)`, so that the discrete response matches
    /// the continuous one exactly at `prewarp_rad_s` (0 < ω₀ < π/T).
    ///
    /// # Errors
    /// As [`DiscreteController::tustin`], plus [`DiscretizeError::InvalidPrewarp`].
    pub fn tustin_prewarped(
        tf: &TransferFunction,
        period_s: f64,
        prewarp_rad_s: f64,
    ) -> Result<Self, DiscretizeError> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(DiscretizeError::InvalidPeriod { period_s });
        }
        let nyquist = core::f64::consts::PI / period_s;
        if !(prewarp_rad_s > 0.0 && prewarp_rad_s < nyquist) {
            return Err(DiscretizeError::InvalidPrewarp {
                omega_rad_s: prewarp_rad_s,
            });
        }
        Self::bilinear(
            tf,
            period_s,
            prewarp_rad_s / (prewarp_rad_s * period_s / 2.0).tan(),
        )
    }

    fn bilinear(tf: &TransferFunction, period_s: f64, c: f64) -> Result<Self, DiscretizeError> {
        let order = tf.order();
        if order > MAX_ORDER {
            return Err(DiscretizeError::OrderTooHigh {
                order,
                max: MAX_ORDER,
            });
        }
        let lead_den = tf.den().first().copied().unwrap_or(1.0);
        let lead_num = tf.num().first().copied().unwrap_or(0.0);
        let mut out = Self {
            period_s,
            gain: 0.0,
            len: 0,
            sections: [Section::EMPTY; MAX_ORDER],
        };
        if tf.is_zero() {
            return Ok(out);
        }
        let cont_poles = tf.poles()?;
        let cont_zeros = tf.zeros()?;
        // g = k Π(c − z_i) / Π(c − p_j), k = ratio of leading coefficients (conjugate pairs make it real).
        let mut gain = Complex64::new(lead_num / lead_den, 0.0);
        for r in &cont_zeros {
            gain *= c - r;
        }
        for r in &cont_poles {
            gain /= c - r;
        }
        if let Some(r) = cont_poles
            .iter()
            .chain(&cont_zeros)
            .find(|r| (c - *r).norm() == 0.0)
        {
            return Err(DiscretizeError::RootAtBilinearSingularity { s_rad_s: r.re });
        }
        let poles: Vec<Root> = cont_poles.iter().map(|&r| Root::from_continuous(r, c)).collect();
        let mut zeros: Vec<Root> = cont_zeros.iter().map(|&r| Root::from_continuous(r, c)).collect();
        zeros.resize(poles.len(), Root::at_nyquist());
        let specs = factor::sections(&poles, &zeros).ok_or(DiscretizeError::NonFinite)?;
        out.gain = gain.re;
        for (slot, spec) in out.sections.iter_mut().zip(&specs) {
            slot.c = SectionCoefficients {
                order: spec.den.order,
                a1: spec.den.c1,
                a0: spec.den.c0,
                b1: spec.num.c1,
                b0: spec.num.c0,
            };
        }
        out.len = specs.len();
        let finite = out.gain.is_finite()
            && out
                .active()
                .iter()
                .all(|s| [s.c.a1, s.c.a0, s.c.b1, s.c.b0].iter().all(|v| v.is_finite()));
        if finite {
            Ok(out)
        } else {
            Err(DiscretizeError::NonFinite)
        }
    }

    fn active(&self) -> &[Section] {
        self.sections.get(..self.len).unwrap_or(&[])
    }

    fn active_mut(&mut self) -> &mut [Section] {
        self.sections.get_mut(..self.len).unwrap_or(&mut [])
    }

    /// Sample period, s.
    #[must_use]
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Overall gain `g` applied at the output (output unit per input unit, A/rad for K_r). It is also the
    /// direct feedthrough: the change of output per unit step of the input within one sample.
    #[must_use]
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// The sections' coefficients, in cascade order (input first, slowest last).
    pub fn sections(&self) -> impl ExactSizeIterator<Item = SectionCoefficients> + '_ {
        self.active().iter().map(|s| s.c)
    }

    /// State dimension (sum of the section orders) = order of the transfer function.
    #[must_use]
    pub fn order(&self) -> usize {
        self.active().iter().map(|s| usize::from(s.c.order)).sum()
    }

    /// One controller cycle: input `error` (rad), returns the unsaturated output (A). No allocation.
    #[inline]
    pub fn step(&mut self, error: f64) -> f64 {
        let mut x = error;
        for s in self.active_mut() {
            let y = s.output(x);
            s.advance(x, y);
            x = y;
        }
        self.gain * x
    }

    /// One controller cycle with the output clamped to `±limit` (A) and conditional integration of the
    /// slowest (last) section while clamped (module docs). Returns the clamped output. A `limit` that is
    /// negative or NaN is treated as 0. No allocation.
    #[inline]
    pub fn step_limited(&mut self, error: f64, limit: f64) -> f64 {
        let limit = if limit >= 0.0 { limit } else { 0.0 };
        self.step_clamped(error, -limit, limit)
    }

    /// As [`DiscreteController::step_limited`] with an asymmetric range `[min, max]`: with a feedforward
    /// `i_ff` added after the controller, pass `[−limit − i_ff, limit − i_ff]` so that the sum stays within
    /// `±limit` and the anti-windup acts exactly when the sum saturates. If `min > max` (or either is NaN)
    /// the range is taken as `[0, 0]`: output 0, slow section held against further integration. No
    /// allocation.
    #[inline]
    pub fn step_clamped(&mut self, error: f64, min: f64, max: f64) -> f64 {
        let (min, max) = if min <= max { (min, max) } else { (0.0, 0.0) };
        let mut io = [(0.0_f64, 0.0_f64); MAX_ORDER];
        let mut x = error;
        for (s, slot) in self.active().iter().zip(io.iter_mut()) {
            let y = s.output(x);
            *slot = (x, y);
            x = y;
        }
        let raw = self.gain * x;
        let clamped = raw.clamp(min, max);
        // Direction in which the output is held (+1 above max, −1 below min, 0 inside).
        let excess = if raw > max {
            1.0
        } else if raw < min {
            -1.0
        } else {
            0.0
        };
        let gain = self.gain;
        let last = self.len.saturating_sub(1);
        for (i, (s, &(x, y))) in self.active_mut().iter_mut().zip(io.iter()).enumerate() {
            // Hold the slowest section if its update would drive the output further past the limit.
            if excess != 0.0 && i == last && gain * s.w1_increment(x, y) * excess > 0.0 {
                continue;
            }
            s.advance(x, y);
        }
        if raw.is_nan() { 0.0 } else { clamped }
    }

    /// Zero state: output 0 at zero error (bumpless start with setpoint = measured position).
    pub fn reset(&mut self) {
        for s in self.active_mut() {
            s.w1 = 0.0;
            s.w2 = 0.0;
        }
    }

    /// Loads the state that outputs `u0` (A) at zero error (module docs: exact only with a pole at `z = 1`,
    /// otherwise it relaxes with the last section's slowest pole).
    ///
    /// # Errors
    /// [`ResetError`] for a stateless controller, a zero gain or a non-finite `u0`; the state is then
    /// unchanged.
    pub fn reset_to_output(&mut self, u0: f64) -> Result<(), ResetError> {
        if !u0.is_finite() {
            return Err(ResetError::NonFinite);
        }
        if self.len == 0 {
            return if u0 == 0.0 {
                Ok(())
            } else {
                Err(ResetError::NoState)
            };
        }
        if self.gain == 0.0 {
            return Err(ResetError::ZeroGain);
        }
        self.reset();
        let y = u0 / self.gain;
        if let Some(s) = self.active_mut().last_mut() {
            // y = x + w1 with x = 0; order 2 also needs w1's increment −a1·y + w2 to vanish.
            s.w1 = y;
            s.w2 = if s.c.order == 2 { s.c.a1 * y } else { 0.0 };
        }
        Ok(())
    }

    /// The controller's steady-state gain `H(z = 1)`, or `None` if it has a pole at `z = 1`.
    #[must_use]
    pub fn dc_gain(&self) -> Option<f64> {
        let mut g = self.gain;
        for s in self.active() {
            if s.c.a0 == 0.0 {
                return None;
            }
            g *= s.c.b0 / s.c.a0;
        }
        Some(g)
    }

    /// `H(z)` of the realization at a complex `z`. Near `z = 1` prefer [`DiscreteController::freq_response`],
    /// which forms `δ = z − 1` without cancellation.
    #[must_use]
    pub fn eval_z(&self, z: Complex64) -> Complex64 {
        self.eval_delta(z - 1.0)
    }

    /// Frequency response `H(e^{jωT})` at `omega_rad_s`, with `δ = e^{jωT} − 1 = −2 sin²(ωT/2) + j sin(ωT)`.
    #[must_use]
    pub fn freq_response(&self, omega_rad_s: f64) -> Complex64 {
        let half = 0.5 * omega_rad_s * self.period_s;
        self.eval_delta(Complex64::new(-2.0 * half.sin().powi(2), (2.0 * half).sin()))
    }

    fn eval_delta(&self, d: Complex64) -> Complex64 {
        self.active()
            .iter()
            .fold(Complex64::new(self.gain, 0.0), |acc, s| acc * s.eval_delta(d))
    }
}
