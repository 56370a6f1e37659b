//! Fitting a D-scale: a stable, minimum-phase transfer function whose magnitude follows the
//! frequency-wise scalings `d(ω)` of the μ upper bound (`mu::upper`), for D-K iteration (`mu::dk`).
//!
//! The form is `d(s) = k Π (s + zᵢ)/(s + pᵢ)` with real `zᵢ, pᵢ > 0` and `k > 0`, `n` pairs (the order):
//! stable and minimum phase by construction, so `d` and `1/d` are both stable and biproper and can scale
//! a generalized plant's inputs and outputs. Only `|d(jω)|` matters for the bound (a scalar block's phase
//! cancels in `D M D⁻¹`), so the fit is on the log-magnitude,
//! `ln|d(jω)| = ln k + ½ Σ ln(ω² + zᵢ²) − ln(ω² + pᵢ²)`, by Levenberg–Marquardt in the parameters
//! `(ln k, ln zᵢ, ln pᵢ)` with the analytic Jacobian, each frequency weighted (D-K weights by μ, so the
//! fit is good where the bound is high). Starting points: the order `n − 1` fit with one more pair placed
//! at each of several frequencies of the band (zero above or below the pole), the best kept. Poles and
//! zeros stay within a decade beyond the band (outside it a pair is a constant and only hurts the
//! plant's conditioning).
//!
//! Real poles and zeros only: a D-scale of a real-parameter block is smooth in ω, and complex pairs would
//! need a second parametrization for little gain at the orders D-K uses (0–3). Not here: the iteration.

use nalgebra::{DMatrix, DVector};

use crate::ss::{Domain, SsError, StateSpace};

/// A fitted D-scale `k Π (s + zᵢ)/(s + pᵢ)`.
#[derive(Clone, Debug, PartialEq)]
pub struct DScale {
    /// `k > 0`.
    pub gain: f64,
    /// `zᵢ > 0`: the zeros are at `−zᵢ` (rad/s).
    pub zeros: Vec<f64>,
    /// `pᵢ > 0`: the poles are at `−pᵢ` (rad/s).
    pub poles: Vec<f64>,
}

/// Why a fit was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// The data are empty, of different lengths, not positive and finite, or the frequencies not
    /// positive and increasing.
    #[error("D-scale fit: {what}")]
    Data {
        /// What is wrong.
        what: &'static str,
    },
}

impl DScale {
    /// The constant scale `k`.
    #[must_use]
    pub fn constant(gain: f64) -> Self {
        Self {
            gain,
            zeros: Vec::new(),
            poles: Vec::new(),
        }
    }

    /// Its order (number of pole-zero pairs).
    #[must_use]
    pub fn order(&self) -> usize {
        self.poles.len()
    }

    /// `|d(jω)|`.
    #[must_use]
    pub fn magnitude(&self, omega_rad_s: f64) -> f64 {
        let w2 = omega_rad_s * omega_rad_s;
        self.zeros.iter().zip(&self.poles).fold(self.gain, |acc, (z, p)| {
            acc * ((w2 + z * z) / (w2 + p * p)).sqrt()
        })
    }

    /// `∂ ln|d(jω)| / ∂` [`DScale::params`].
    pub(super) fn log_magnitude_gradient(&self, omega_rad_s: f64) -> Vec<f64> {
        let w2 = omega_rad_s * omega_rad_s;
        let mut g = vec![1.0];
        g.extend(self.zeros.iter().map(|z| z * z / (w2 + z * z)));
        g.extend(self.poles.iter().map(|p| -p * p / (w2 + p * p)));
        g
    }

    /// A realization of `d(s)` (`inverse = false`) or `1/d(s)`: first-order sections in series, each
    /// `(s + a)/(s + b) = 1 + (a − b)/(s + b)`.
    ///
    /// # Errors
    /// [`SsError`] never for a valid scale (kept from the interconnection's checks).
    pub fn realization(&self, inverse: bool) -> Result<StateSpace, SsError> {
        let k = if inverse { 1.0 / self.gain } else { self.gain };
        let mut sys = StateSpace::gain_matrix(k, Domain::Continuous);
        for (&z, &p) in self.zeros.iter().zip(&self.poles) {
            let (a, b) = if inverse { (p, z) } else { (z, p) };
            let section = StateSpace::new(
                DMatrix::from_element(1, 1, -b),
                DMatrix::from_element(1, 1, 1.0),
                DMatrix::from_element(1, 1, a - b),
                DMatrix::from_element(1, 1, 1.0),
                Domain::Continuous,
            )?;
            sys = sys.series(&section)?;
        }
        Ok(sys)
    }

    /// The parameters `(ln k, ln zᵢ, ln pᵢ)`.
    pub(super) fn params(&self) -> Vec<f64> {
        let mut x = vec![self.gain.ln()];
        x.extend(self.zeros.iter().map(|z| z.ln()));
        x.extend(self.poles.iter().map(|p| p.ln()));
        x
    }

    /// The scale of [`DScale::params`]' vector.
    pub(super) fn from_params(x: &[f64]) -> Self {
        let n = (x.len().saturating_sub(1)) / 2;
        Self {
            gain: x.first().copied().unwrap_or(0.0).exp(),
            zeros: x.iter().skip(1).take(n).map(|v| v.exp()).collect(),
            poles: x.iter().skip(1 + n).take(n).map(|v| v.exp()).collect(),
        }
    }
}

/// The weighted sum of squared log-magnitude errors of `d` on the data.
fn cost(d: &DScale, omegas: &[f64], log_d: &[f64], weights: &[f64]) -> f64 {
    omegas
        .iter()
        .zip(log_d)
        .zip(weights)
        .map(|((&w, &l), &q)| q * (d.magnitude(w).ln() - l).powi(2))
        .sum()
}

/// Levenberg–Marquardt from `start`, the log-parameters kept in `[lo, hi]` (the gain free).
fn refine(start: &DScale, omegas: &[f64], log_d: &[f64], weights: &[f64], lo: f64, hi: f64) -> DScale {
    let clamp = |x: &mut [f64]| x.iter_mut().skip(1).for_each(|v| *v = v.clamp(lo, hi));
    let mut x = start.params();
    clamp(&mut x);
    let mut best = cost(&DScale::from_params(&x), omegas, log_d, weights);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let d = DScale::from_params(&x);
        let data: Vec<(f64, f64, f64)> = omegas
            .iter()
            .zip(log_d)
            .zip(weights)
            .map(|((&w, &l), &q)| (w, l, q.sqrt()))
            .collect();
        let r = DVector::from_iterator(
            data.len(),
            data.iter().map(|&(w, l, sq)| sq * (d.magnitude(w).ln() - l)),
        );
        let grads: Vec<Vec<f64>> = data
            .iter()
            .map(|&(w, _, sq)| d.log_magnitude_gradient(w).iter().map(|g| sq * g).collect())
            .collect();
        let jac = DMatrix::from_fn(data.len(), x.len(), |i, j| {
            grads.get(i).and_then(|g| g.get(j)).copied().unwrap_or(0.0)
        });
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let mut improved = false;
        while lambda < 1e12 {
            let a = &jtj + DMatrix::from_diagonal(&jtj.diagonal().map(|v| lambda * (v + 1e-12)));
            let Some(step) = a.lu().solve(&g) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial: Vec<f64> = x.iter().zip(step.iter()).map(|(xi, si)| xi - si).collect();
            clamp(&mut trial);
            let c = cost(&DScale::from_params(&trial), omegas, log_d, weights);
            if c < best {
                let gain = best - c;
                x = trial;
                best = c;
                lambda = (lambda / 10.0).max(1e-12);
                improved = gain > 1e-14 * (1.0 + best);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    DScale::from_params(&x)
}

/// Fits a D-scale of `order` pole-zero pairs to the scalings `d` at `omegas` (rad/s, increasing), each
/// frequency weighted by `weights` (non-negative, not all zero), in log-magnitude (module docs).
///
/// # Errors
/// [`FitError::Data`] for empty or mismatched data, a scaling that is not positive and finite, or
/// frequencies that are not positive and increasing.
pub fn fit(omegas: &[f64], d: &[f64], weights: &[f64], order: usize) -> Result<DScale, FitError> {
    if omegas.is_empty() || omegas.len() != d.len() || omegas.len() != weights.len() {
        return Err(FitError::Data {
            what: "frequencies, scalings and weights must be non-empty and of one length",
        });
    }
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(FitError::Data {
            what: "every scaling must be positive and finite",
        });
    }
    let increasing = omegas.iter().zip(omegas.iter().skip(1)).all(|(a, b)| b > a);
    if omegas.first().is_none_or(|&w| w <= 0.0 || w.is_nan()) || !increasing {
        return Err(FitError::Data {
            what: "frequencies must be positive and increasing",
        });
    }
    let total: f64 = weights.iter().sum();
    if weights.iter().any(|q| !(q.is_finite() && *q >= 0.0)) || total <= 0.0 {
        return Err(FitError::Data {
            what: "weights must be non-negative, finite and not all zero",
        });
    }
    let log_d: Vec<f64> = d.iter().map(|v| v.ln()).collect();
    let (Some(&w_lo), Some(&w_hi)) = (omegas.first(), omegas.last()) else {
        return Err(FitError::Data {
            what: "no frequencies",
        });
    };
    let (lo, hi) = ((w_lo / 10.0).ln(), (w_hi * 10.0).ln());
    // Order 0: the weighted mean of ln d.
    let mean = log_d.iter().zip(weights).map(|(l, q)| l * q).sum::<f64>() / total;
    let mut best = DScale::constant(mean.exp());
    for _ in 0..order {
        let base = best.clone();
        let mut best_cost = f64::INFINITY;
        let places = 9;
        for i in 0..places {
            let c = (w_lo.ln() + (w_hi / w_lo).ln() * (i as f64 + 0.5) / places as f64).exp();
            for ratio in [4.0_f64, 0.25] {
                let mut start = base.clone();
                start.zeros.push(c * ratio.sqrt());
                start.poles.push(c / ratio.sqrt());
                let cand = refine(&start, omegas, &log_d, weights, lo, hi);
                let cc = cost(&cand, omegas, &log_d, weights);
                if cc < best_cost {
                    best_cost = cc;
                    best = cand;
                }
            }
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mu::analysis::log_grid;
    use num_complex::Complex64;

    #[test]
    fn a_first_order_scale_is_recovered_from_its_own_magnitude() {
        let truth = DScale {
            gain: 3.0,
            zeros: vec![2.0],
            poles: vec![40.0],
        };
        let w = log_grid(1e-2, 1e3, 41);
        let d: Vec<f64> = w.iter().map(|&x| truth.magnitude(x)).collect();
        let f = fit(&w, &d, &vec![1.0; w.len()], 1).unwrap();
        assert!((f.gain - 3.0).abs() < 1e-6 * 3.0, "{f:?}");
        assert!((f.zeros[0] - 2.0).abs() < 1e-6 * 2.0, "{f:?}");
        assert!((f.poles[0] - 40.0).abs() < 1e-6 * 40.0, "{f:?}");
        // Order 0 is the weighted geometric mean.
        let f0 = fit(&w, &d, &vec![1.0; w.len()], 0).unwrap();
        let mean = (d.iter().map(|v| v.ln()).sum::<f64>() / d.len() as f64).exp();
        assert!((f0.gain - mean).abs() < 1e-12 * mean);
    }

    #[test]
    fn a_second_order_bump_is_fitted_and_the_realization_matches_the_magnitude() {
        // A lead then a lag: up a decade between 1 and 10 rad/s, back down between 100 and 1000.
        let truth = DScale {
            gain: 0.5,
            zeros: vec![1.0, 1000.0],
            poles: vec![10.0, 100.0],
        };
        let w = log_grid(1e-1, 1e4, 51);
        let d: Vec<f64> = w.iter().map(|&x| truth.magnitude(x)).collect();
        let f = fit(&w, &d, &vec![1.0; w.len()], 2).unwrap();
        for &x in &w {
            let rel = f.magnitude(x) / truth.magnitude(x) - 1.0;
            assert!(rel.abs() < 1e-4, "ω {x}: {rel:e} ({f:?})");
        }
        // A first-order fit of a second-order shape is worse: the fit is not exact by construction.
        let f1 = fit(&w, &d, &vec![1.0; w.len()], 1).unwrap();
        let worst = w
            .iter()
            .map(|&x| (f1.magnitude(x) / truth.magnitude(x)).ln().abs())
            .fold(0.0, f64::max);
        assert!(worst > 0.1, "order 1 fits a bump to {worst}");
        // Stable and minimum phase, and the realization (and its inverse) has the fitted magnitude.
        assert!(f.zeros.iter().chain(&f.poles).all(|&v| v > 0.0));
        let (sys, inv) = (f.realization(false).unwrap(), f.realization(true).unwrap());
        for &x in &[0.3, 7.0, 300.0] {
            let s = Complex64::new(0.0, x);
            let g = sys.response(s).unwrap()[(0, 0)];
            let gi = inv.response(s).unwrap()[(0, 0)];
            assert!((g.norm() / f.magnitude(x) - 1.0).abs() < 1e-12);
            assert!(((g * gi) - Complex64::new(1.0, 0.0)).norm() < 1e-12);
        }
    }

    #[test]
    fn bad_data_is_refused() {
        let w = [1.0, 2.0];
        assert!(fit(&w, &[1.0], &[1.0, 1.0], 1).is_err());
        assert!(fit(&w, &[1.0, 0.0], &[1.0, 1.0], 1).is_err());
        assert!(fit(&[2.0, 1.0], &[1.0, 1.0], &[1.0, 1.0], 1).is_err());
        assert!(fit(&w, &[1.0, 1.0], &[0.0, 0.0], 1).is_err());
    }
}
