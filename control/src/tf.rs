//! Continuous-time transfer functions `N(s)/D(s)`, coefficients in descending powers of `s`.
//!
//! A [`TransferFunction`] is validated once ([`TransferFunction::new`]): finite coefficients, a non-zero
//! leading denominator coefficient, proper (numerator degree ≤ denominator degree), of degree at most
//! [`MAX_DEGREE`], and no coefficient beyond [`crate::poly::MAX_COEFFICIENT_RATIO`] times its polynomial's
//! leading one (the bounds that keep every later root finding and discretization finite). It is the controller
//! description the config, the daemon and the design tool exchange;
//! [`crate::discrete::DiscreteController::tustin`] turns it into the realization that runs per cycle. This
//! module allocates and is meant for startup and analysis, never per cycle.

use num_complex::Complex64;

use crate::poly::{self, RootsError};

/// Why a transfer function was rejected by [`TransferFunction::new`].
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TfError {
    /// The denominator has no coefficients.
    #[error("the denominator is empty")]
    EmptyDenominator,
    /// The numerator has no coefficients.
    #[error("the numerator is empty")]
    EmptyNumerator,
    /// A coefficient is NaN or infinite.
    #[error("coefficient {index} of the {part} is not finite ({value})")]
    NonFinite {
        /// Which polynomial holds the bad coefficient.
        part: Part,
        /// Index in descending powers (0 = highest power).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The leading denominator coefficient is zero (the degree would be ambiguous).
    #[error("the leading denominator coefficient is zero")]
    LeadingDenominatorZero,
    /// The denominator's degree is above [`MAX_DEGREE`].
    #[error("the denominator's degree {degree} is above the {MAX_DEGREE} a transfer function may have")]
    DegreeTooHigh {
        /// Degree of the denominator.
        degree: usize,
    },
    /// A coefficient, divided by its polynomial's leading (non-zero) coefficient, is too large: the
    /// polynomial's roots would span a range no double-precision root finder handles (and the one here
    /// refuses rather than hang).
    #[error(
        "coefficient {index} of the {part} is {ratio:e} times its leading coefficient (at most {:e}): rescale \
         the polynomial or check for a typo",
        poly::MAX_COEFFICIENT_RATIO
    )]
    DynamicRange {
        /// Which polynomial.
        part: Part,
        /// Index in descending powers, counted in the coefficients as given (leading zeros included).
        index: usize,
        /// `|c[index] / leading|`.
        ratio: f64,
    },
    /// The numerator degree exceeds the denominator degree (not realizable).
    #[error("improper transfer function: numerator degree {num_degree} > denominator degree {den_degree}")]
    Improper {
        /// Degree of the numerator (after dropping leading zeros).
        num_degree: usize,
        /// Degree of the denominator.
        den_degree: usize,
    },
}

/// The highest denominator degree a [`TransferFunction`] may have: far above any controller (the daemon
/// realizes at most [`crate::MAX_ORDER`]) or analysed loop, and small enough that root finding stays
/// instant (a 64×64 companion matrix) whatever a configuration file holds.
pub const MAX_DEGREE: usize = 64;

/// Names the polynomial in a [`TfError`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The numerator `N(s)`.
    Numerator,
    /// The denominator `D(s)`.
    Denominator,
}

impl core::fmt::Display for Part {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Numerator => "numerator",
            Self::Denominator => "denominator",
        })
    }
}

/// A proper continuous-time transfer function `H(s) = N(s)/D(s)`.
///
/// Units are the caller's: for the position controller the input is the position error in rad (joint side)
/// and the output the q-axis current in A, so `H` is in A/rad.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    /// Numerator, descending powers, leading zeros removed (a zero numerator is `[0.0]`).
    num: Vec<f64>,
    /// Denominator, descending powers, `den[0] != 0`.
    den: Vec<f64>,
}

impl TransferFunction {
    /// Validates and builds `num(s)/den(s)` (descending powers of `s`). Leading zeros of the numerator are
    /// dropped.
    ///
    /// # Errors
    /// [`TfError`] for empty or non-finite coefficients, a zero leading denominator coefficient, or an
    /// improper transfer function.
    pub fn new(num: &[f64], den: &[f64]) -> Result<Self, TfError> {
        if den.is_empty() {
            return Err(TfError::EmptyDenominator);
        }
        if num.is_empty() {
            return Err(TfError::EmptyNumerator);
        }
        for (part, coeffs) in [(Part::Numerator, num), (Part::Denominator, den)] {
            if let Some((index, &value)) = coeffs.iter().enumerate().find(|(_, c)| !c.is_finite()) {
                return Err(TfError::NonFinite { part, index, value });
            }
        }
        if den.first().is_some_and(|&c| c == 0.0) {
            return Err(TfError::LeadingDenominatorZero);
        }
        let first_nonzero = num.iter().position(|&c| c != 0.0).unwrap_or(num.len() - 1);
        let num: Vec<f64> = num.iter().skip(first_nonzero).copied().collect();
        let (num_degree, den_degree) = (num.len() - 1, den.len() - 1);
        if num_degree > den_degree {
            return Err(TfError::Improper {
                num_degree,
                den_degree,
            });
        }
        if den_degree > MAX_DEGREE {
            return Err(TfError::DegreeTooHigh { degree: den_degree });
        }
        for (part, coeffs, offset) in [
            (Part::Numerator, &num[..], first_nonzero),
            (Part::Denominator, den, 0),
        ] {
            if let Err(RootsError::DynamicRange { index, ratio }) = poly::check_dynamic_range(coeffs) {
                return Err(TfError::DynamicRange {
                    part,
                    index: index + offset,
                    ratio,
                });
            }
        }
        Ok(Self {
            num,
            den: den.to_vec(),
        })
    }

    /// The paper's μ-synthesis position controller (Section 4), error in rad → i_q in A:
    ///
    /// `K_r(s) = (173.7 s² + 362.6 s + 95.88) / (s³ + 61.22 s² + 2430 s + 2.414)`.
    ///
    /// Poles: −9.934e-4 and −30.61 ± 38.64j rad/s; zeros: −1.776 and −0.3107 rad/s; DC gain 95.88/2.414 ≈
    /// 39.72 A/rad.
    #[must_use]
    pub fn paper_kr() -> Self {
        Self {
            num: vec![173.7, 362.6, 95.88],
            den: vec![1.0, 61.22, 2430.0, 2.414],
        }
    }

    /// The paper's performance weight on the tracking error (Section 4), a low-pass with DC gain 100:
    /// `W_e(s) = (0.1 s + 9.95e-2)/(s + 9.95e-4)`.
    #[must_use]
    pub fn paper_w_e() -> Self {
        Self {
            num: vec![0.1, 9.95e-2],
            den: vec![1.0, 9.95e-4],
        }
    }

    /// The paper's weight on the control i_q, a high-pass from 0.1 at DC to 1e4:
    /// `W_u(s) = (1e4 s + 7.538e4)/(s + 7.538e5)`.
    #[must_use]
    pub fn paper_w_u() -> Self {
        Self {
            num: vec![1e4, 7.538e4],
            den: vec![1.0, 7.538e5],
        }
    }

    /// The paper's weight on the joint position (against overshoot), from 0.1 at DC to 10:
    /// `W_y(s) = (10 s + 5)/(s + 50)`.
    #[must_use]
    pub fn paper_w_y() -> Self {
        Self {
            num: vec![10.0, 5.0],
            den: vec![1.0, 50.0],
        }
    }

    /// A static gain `H(s) = k` (e.g. a pure proportional controller).
    ///
    /// # Errors
    /// [`TfError::NonFinite`] if `k` is not finite.
    pub fn gain(k: f64) -> Result<Self, TfError> {
        Self::new(&[k], &[1.0])
    }

    /// Numerator coefficients, descending powers of `s`, no leading zeros (except the zero numerator
    /// `[0.0]`).
    #[must_use]
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Denominator coefficients, descending powers of `s`, non-zero leading coefficient.
    #[must_use]
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Order of the system (degree of the denominator).
    #[must_use]
    pub fn order(&self) -> usize {
        self.den.len() - 1
    }

    /// Relative degree: denominator degree minus numerator degree (0 = biproper, direct feedthrough).
    #[must_use]
    pub fn relative_degree(&self) -> usize {
        self.den.len() - self.num.len()
    }

    /// `true` if the numerator is identically zero.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.num.iter().all(|&c| c == 0.0)
    }

    /// `H(s)` at a complex `s` (rad/s). Returns a non-finite value at a pole.
    #[must_use]
    pub fn eval(&self, s: Complex64) -> Complex64 {
        poly::eval(&self.num, s) / poly::eval(&self.den, s)
    }

    /// Frequency response `H(jω)` at `omega_rad_s`.
    #[must_use]
    pub fn freq_response(&self, omega_rad_s: f64) -> Complex64 {
        self.eval(Complex64::new(0.0, omega_rad_s))
    }

    /// Steady-state gain `H(0) = N(0)/D(0)`, or `None` if `H` has a pole at `s = 0` (an integrator).
    #[must_use]
    pub fn dc_gain(&self) -> Option<f64> {
        let n0 = self.num.last().copied().unwrap_or(0.0);
        let d0 = self.den.last().copied().unwrap_or(0.0);
        (d0 != 0.0).then(|| n0 / d0)
    }

    /// High-frequency gain `lim_{s→∞} H(s)`: non-zero only if biproper.
    #[must_use]
    pub fn high_frequency_gain(&self) -> f64 {
        match (self.relative_degree(), self.num.first(), self.den.first()) {
            (0, Some(&n), Some(&d)) => n / d,
            _ => 0.0,
        }
    }

    /// Poles (roots of `D`), rad/s; real ones exactly real, complex ones as exact conjugate pairs.
    ///
    /// # Errors
    /// [`RootsError`] if the root finder fails.
    pub fn poles(&self) -> Result<Vec<Complex64>, RootsError> {
        poly::roots(&self.den)
    }

    /// Finite zeros (roots of `N`), rad/s; empty for a constant (or zero) numerator.
    ///
    /// # Errors
    /// [`RootsError`] if the root finder fails.
    pub fn zeros(&self) -> Result<Vec<Complex64>, RootsError> {
        if self.is_zero() {
            Ok(Vec::new())
        } else {
            poly::roots(&self.num)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_invalid_coefficients() {
        assert_eq!(TransferFunction::new(&[1.0], &[]), Err(TfError::EmptyDenominator));
        assert_eq!(TransferFunction::new(&[], &[1.0]), Err(TfError::EmptyNumerator));
        assert_eq!(
            TransferFunction::new(&[1.0], &[0.0, 1.0]),
            Err(TfError::LeadingDenominatorZero)
        );
        assert_eq!(
            TransferFunction::new(&[1.0, 0.0, 0.0], &[1.0, 1.0]),
            Err(TfError::Improper {
                num_degree: 2,
                den_degree: 1
            })
        );
        assert!(matches!(
            TransferFunction::new(&[1.0, f64::NAN], &[1.0, 1.0]),
            Err(TfError::NonFinite {
                part: Part::Numerator,
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            TransferFunction::new(&[1.0], &[1.0, f64::INFINITY]),
            Err(TfError::NonFinite {
                part: Part::Denominator,
                index: 1,
                ..
            })
        ));
    }

    #[test]
    fn rejects_coefficients_no_root_finder_can_handle() {
        // Issue 14, defect 4: these hung `rtd --check-config` inside nalgebra's balancing.
        let kr_num = [173.7, 362.6, 95.88];
        let e = TransferFunction::new(&kr_num, &[1.0, 1e200, 2430.0, 2.414]).unwrap_err();
        assert!(
            matches!(e, TfError::DynamicRange { part: Part::Denominator, index: 1, ratio } if ratio == 1e200)
        );
        let e = TransferFunction::new(&kr_num, &[1e-200, 61.22, 2430.0, 2.414]).unwrap_err();
        assert!(
            matches!(
                e,
                TfError::DynamicRange {
                    part: Part::Denominator,
                    index: 1,
                    ..
                }
            ),
            "{e}"
        );
        // The numerator is measured against its own leading non-zero coefficient; the index is as given.
        let e = TransferFunction::new(&[0.0, 1e-200, 1.0], &[1.0, 61.22, 2430.0, 2.414]).unwrap_err();
        assert!(
            matches!(
                e,
                TfError::DynamicRange {
                    part: Part::Numerator,
                    index: 2,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("coefficient 2 of the numerator"), "{e}");
        let den = vec![1.0; MAX_DEGREE + 2];
        assert_eq!(
            TransferFunction::new(&[1.0], &den),
            Err(TfError::DegreeTooHigh {
                degree: MAX_DEGREE + 1
            })
        );
        assert!(TransferFunction::new(&[1.0], &den[..=MAX_DEGREE]).is_ok());
    }

    #[test]
    fn leading_numerator_zeros_are_dropped() {
        let tf = TransferFunction::new(&[0.0, 0.0, 2.0], &[1.0, 3.0]).unwrap();
        assert_eq!(tf.num(), &[2.0]);
        assert_eq!(tf.relative_degree(), 1);
        let zero = TransferFunction::new(&[0.0, 0.0], &[1.0, 3.0]).unwrap();
        assert!(zero.is_zero());
        assert!(zero.zeros().unwrap().is_empty());
    }

    #[test]
    fn paper_kr_dc_gain_poles_and_zeros() {
        let kr = TransferFunction::paper_kr();
        assert_eq!(kr.dc_gain(), Some(95.88 / 2.414));
        assert_eq!(kr.order(), 3);
        let poles = kr.poles().unwrap();
        assert_eq!(poles.len(), 3);
        let slow = poles.iter().find(|p| p.im == 0.0).unwrap();
        assert!((slow.re - (-9.934e-4)).abs() < 1e-6, "slow pole {slow}");
        // Every pole is a root of D to full precision, including the tiny one.
        for p in &poles {
            let d = poly::eval(kr.den(), *p);
            let scale = kr.den().iter().map(|c| c.abs()).sum::<f64>() * p.norm().max(1.0).powi(3);
            assert!(d.norm() < 1e-14 * scale, "|D({p})| = {}", d.norm());
        }
        assert!((slow.re * -2430.0 / 2.414 - 1.0).abs() < 1e-3);
        let complex: Vec<_> = poles.iter().filter(|p| p.im != 0.0).collect();
        assert_eq!(complex.len(), 2);
        assert!((complex[0].re - (-30.61)).abs() < 0.01 && (complex[0].im.abs() - 38.64).abs() < 0.01);
        let mut zeros: Vec<f64> = kr.zeros().unwrap().iter().map(|z| z.re).collect();
        zeros.sort_by(f64::total_cmp);
        assert!(
            (zeros[0] - (-1.776)).abs() < 1e-3 && (zeros[1] - (-0.3107)).abs() < 1e-3,
            "{zeros:?}"
        );
    }

    #[test]
    fn eval_matches_hand_computation() {
        // (s+2)/((s+1)(s+2)) = 1/(s+1)
        let tf = TransferFunction::new(&[1.0, 2.0], &[1.0, 3.0, 2.0]).unwrap();
        let s = Complex64::new(0.0, 1.0);
        let want = Complex64::new(1.0, 0.0) / (s + 1.0);
        assert!((tf.eval(s) - want).norm() < 1e-15);
        assert_eq!(tf.dc_gain(), Some(1.0));
        assert_eq!(tf.high_frequency_gain(), 0.0);
        let integrator = TransferFunction::new(&[1.0], &[1.0, 0.0]).unwrap();
        assert_eq!(integrator.dc_gain(), None);
        assert_eq!(TransferFunction::gain(2.5).unwrap().high_frequency_gain(), 2.5);
    }
}
