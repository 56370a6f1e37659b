//! Linear least squares with a heteroskedasticity-and-autocorrelation-consistent covariance (Newey–West,
//! Bartlett weights), in nalgebra.
//!
//! The residuals of smoothed signals are correlated over the smoothing window, so the textbook covariance
//! `σ²(XᵀX)⁻¹` understates the spread by about the window's length; Newey–West's
//! `(XᵀX)⁻¹ S (XᵀX)⁻¹` with `S = Σ_{|l|≤L} (1 − |l|/(L+1)) Σ_t x_t e_t e_{t−l} x_{t−l}ᵀ` does not. What it does
//! not do: weight, regularize, or choose `L` (the caller knows its window).

use nalgebra::{DMatrix, DVector};

/// A solved least-squares problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// The coefficients.
    pub beta: DVector<f64>,
    /// Their Newey–West covariance.
    pub cov: DMatrix<f64>,
    /// Their textbook covariance `σ²(XᵀX)⁻¹` (for comparison).
    pub cov_ols: DMatrix<f64>,
    /// The residual `y − Xβ`.
    pub residual: DVector<f64>,
}

/// Solves `min |y − Xβ|` (columns scaled to unit RMS first, so the problem is well conditioned) and returns
/// the Newey–West covariance with `lags` lags.
///
/// # Errors
/// The regressors are rank-deficient or not finite.
pub fn least_squares(x: &DMatrix<f64>, y: &DVector<f64>, lags: usize) -> anyhow::Result<Fit> {
    let (n, p) = x.shape();
    anyhow::ensure!(n > p, "{n} samples for {p} parameters");
    let scale: Vec<f64> = (0..p)
        .map(|j| (x.column(j).norm_squared() / n as f64).sqrt())
        .collect();
    anyhow::ensure!(
        scale.iter().all(|s| s.is_finite() && *s > 0.0),
        "a regressor is zero or not finite (scales {scale:?})"
    );
    let mut xs = x.clone();
    for (j, s) in scale.iter().enumerate() {
        xs.column_mut(j).scale_mut(1.0 / s);
    }
    let xtx = xs.transpose() * &xs;
    let inv = xtx
        .clone()
        .try_inverse()
        .ok_or_else(|| anyhow::anyhow!("the regressors are linearly dependent"))?;
    let cond = {
        let ev = xtx.symmetric_eigenvalues();
        ev.max() / ev.min()
    };
    anyhow::ensure!(
        cond < 1e12,
        "the regressors are nearly dependent (condition {cond:.3e})"
    );
    let beta_s = &inv * (xs.transpose() * y);
    let residual = y - &xs * &beta_s;
    let sigma2 = residual.norm_squared() / (n - p) as f64;
    // Newey–West: the scores g_t = x_t e_t.
    let g = DMatrix::from_fn(n, p, |t, j| xs[(t, j)] * residual[t]);
    let mut s = g.transpose() * &g;
    for l in 1..=lags.min(n - 1) {
        let w = 1.0 - l as f64 / (lags as f64 + 1.0);
        let a = g.rows(l, n - l);
        let b = g.rows(0, n - l);
        let gamma = a.transpose() * b;
        s += (&gamma + gamma.transpose()) * w;
    }
    let cov_s = &inv * s * &inv;
    let unscale = |m: &DMatrix<f64>| DMatrix::from_fn(p, p, |i, j| m[(i, j)] / (scale[i] * scale[j]));
    Ok(Fit {
        beta: DVector::from_fn(p, |i, _| beta_s[i] / scale[i]),
        cov: unscale(&cov_s),
        cov_ols: unscale(&(inv * sigma2)),
        residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    /// y = 2 + 3x + e with e a moving average of white noise over 20 samples (correlated residuals): the
    /// 95 % interval from Newey–West covers the truth in about 95 % of 200 trials, the textbook one far less.
    #[test]
    fn newey_west_covers_the_truth_with_correlated_noise_and_ols_does_not() {
        let mut rng = Pcg64::seed_from_u64(3);
        let (mut nw, mut ols) = (0, 0);
        let trials = 200;
        for _ in 0..trials {
            let n = 2000;
            let white: Vec<f64> = (0..n + 20).map(|_| rng.random_range(-1.0..1.0)).collect();
            let xs: Vec<f64> = (0..n)
                .map(|t| (t as f64 * 0.01).sin() + rng.random_range(-0.5..0.5))
                .collect();
            let x = DMatrix::from_fn(n, 2, |t, j| if j == 0 { 1.0 } else { xs[t] });
            let y = DVector::from_fn(n, |t, _| 2.0 + 3.0 * xs[t] + white[t..t + 20].iter().sum::<f64>());
            let f = least_squares(&x, &y, 40).unwrap();
            let covers = |c: &DMatrix<f64>| (f.beta[1] - 3.0).abs() <= 1.96 * c[(1, 1)].sqrt();
            nw += usize::from(covers(&f.cov));
            ols += usize::from(covers(&f.cov_ols));
        }
        assert!(nw >= 175, "Newey-West covered {nw} of {trials}");
        assert!(ols < nw, "OLS covered {ols}, Newey-West {nw}");
    }

    #[test]
    fn exact_data_gives_the_coefficients_and_dependent_columns_are_refused() {
        let x = DMatrix::from_fn(50, 2, |t, j| if j == 0 { 1.0 } else { t as f64 });
        let y = DVector::from_fn(50, |t, _| 1.5 - 0.25 * t as f64);
        let f = least_squares(&x, &y, 3).unwrap();
        assert!((f.beta[0] - 1.5).abs() < 1e-12 && (f.beta[1] + 0.25).abs() < 1e-12);
        let x = DMatrix::from_fn(50, 2, |t, _| t as f64);
        assert!(least_squares(&x, &y, 3).is_err());
    }
}
