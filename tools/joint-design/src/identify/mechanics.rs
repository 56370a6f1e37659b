//! The equation of motion fitted to the samples: `θ̈ = −a·θ̇ + b·i − c'·sign(θ̇) − d'` (rtd-model's Eq. 38 with
//! a Coulomb term and a constant torque), `a = (k_b·I + K_d)/(J·I)`, `b = k_t/(J·I)`.
//!
//! Each sample's equation is weighted over its triangle `[t_{k−1}, t_{k+1}]`: the weighted acceleration is the
//! second difference of the position exactly, the weighted velocity the central difference (to `ω²T²/12`), and
//! the weighted current is integrated in closed form over the current loop's pieces ([`super::current`]). Then
//! every column is smoothed by one symmetric Hann window: a zero-phase filter applied to both sides of a linear
//! equation keeps it, so no filter delay needs correcting. The dead time is placed within its period by the
//! residual of this fit (a scan, refined by a parabola).
//!
//! What it does not do: fit the current loop's lag (that comes from the measured current), or friction that
//! depends on position or load.

use nalgebra::{DMatrix, DVector};

use super::current::{CurrentModel, Piece};
use super::data::Series;
use super::stats::{Fit, least_squares};

/// The smoothing window, s (Hann; its first zero is at 2/window = 200 Hz, far above an excitation's band).
pub const SMOOTHING_S: f64 = 0.01;

/// The regression's columns, in order: velocity, current, sign of velocity, one.
pub const COLUMNS: [&str; 4] = ["velocity", "current", "sign(velocity)", "1"];

/// What the fit gives, for one current model.
#[derive(Clone, Debug, PartialEq)]
pub struct MechanicsFit {
    /// The least squares of `θ̈` on [`COLUMNS`].
    pub fit: Fit,
    /// Time of each fitted sample, s.
    pub t_s: Vec<f64>,
    /// The weighted, smoothed acceleration fitted, rad/s².
    pub acc: Vec<f64>,
    /// The sum of squared residuals.
    pub rss: f64,
}

/// `∫ w(s)·i(s) ds` over a piece, `w(s) = α + β s`.
fn weighted(p: &Piece, lag_s: f64, alpha: f64, beta: f64) -> f64 {
    let h = p.s1 - p.s0;
    if h <= 0.0 {
        return 0.0;
    }
    let constant = p.c * (alpha * h + beta * 0.5 * (p.s1 * p.s1 - p.s0 * p.s0));
    if lag_s <= 0.0 {
        return constant;
    }
    let e = (-h / lag_s).exp();
    let d = p.i0 - p.c;
    constant
        + d * ((alpha + beta * p.s0) * lag_s * (1.0 - e) + beta * (lag_s * lag_s * (1.0 - e) - lag_s * h * e))
}

fn hann(len: usize) -> Vec<f64> {
    let w: Vec<f64> = (0..len)
        .map(|k| {
            (core::f64::consts::PI * (k as f64 + 1.0) / (len as f64 + 1.0))
                .sin()
                .powi(2)
        })
        .collect();
    let sum: f64 = w.iter().sum();
    w.into_iter().map(|x| x / sum).collect()
}

fn smooth(x: &[f64], w: &[f64]) -> Vec<f64> {
    let half = w.len() / 2;
    (half..x.len().saturating_sub(half))
        .map(|k| w.iter().enumerate().map(|(j, wj)| wj * x[k + j - half]).sum())
        .collect()
}

/// The smoothing window's length in samples (odd) for a window of `window_s`.
#[must_use]
pub fn window_len(period_s: f64, window_s: f64) -> usize {
    2 * ((0.5 * window_s / period_s).round() as usize).max(1) + 1
}

/// Fits the equation of motion with the current of `model`, smoothed over [`SMOOTHING_S`].
///
/// # Errors
/// Too few samples, or regressors that do not separate (no motion, a constant current).
pub fn fit(series: &Series, model: &CurrentModel) -> anyhow::Result<MechanicsFit> {
    fit_smoothed(series, model, SMOOTHING_S)
}

/// [`fit`] with a smoothing window of `window_s` (the systematic terms refit with another window).
///
/// # Errors
/// As [`fit`].
pub fn fit_smoothed(series: &Series, model: &CurrentModel, window_s: f64) -> anyhow::Result<MechanicsFit> {
    let t = series.period_s;
    let w = hann(window_len(t, window_s));
    let skip = model.warm_up(t).max(
        super::current::CurrentModel {
            delay_s: super::current::MAX_TIME_S,
            lag_s: super::current::MAX_TIME_S,
        }
        .warm_up(t),
    );
    let (mut rows, mut ys, mut ts) = (Vec::new(), Vec::new(), Vec::new());
    for run in &series.runs {
        let n = run.len();
        if n < skip + w.len() + 3 {
            continue;
        }
        let pieces = model.pieces(run, t);
        let th = &run.position_rad;
        let (mut acc, mut vel, mut cur, mut times) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for k in 1..n - 1 {
            acc.push((th[k + 1] - 2.0 * th[k] + th[k - 1]) / (t * t));
            vel.push((th[k + 1] - th[k - 1]) / (2.0 * t));
            // Triangle weight: rising s/T² over the period before t_k, falling (T − s)/T² over the one after.
            let before: f64 = pieces[k - 1]
                .iter()
                .map(|p| weighted(p, model.lag_s, 0.0, 1.0 / (t * t)))
                .sum();
            let after: f64 = pieces[k]
                .iter()
                .map(|p| weighted(p, model.lag_s, 1.0 / t, -1.0 / (t * t)))
                .sum();
            cur.push(before + after);
            times.push(run.t_s[k]);
        }
        let vel_s = smooth(&vel, &w);
        let sign: Vec<f64> = vel_s.iter().map(|v| v.signum()).collect();
        let half = w.len() / 2;
        // The sign column is smoothed like the others (it is the friction torque's shape in time).
        let sign_full: Vec<f64> = (0..vel.len())
            .map(|k| sign[k.saturating_sub(half).min(sign.len() - 1)])
            .collect();
        let (acc_s, cur_s, sign_s) = (smooth(&acc, &w), smooth(&cur, &w), smooth(&sign_full, &w));
        for k in skip..acc_s.len() {
            rows.push([vel_s[k], cur_s[k], sign_s[k], 1.0]);
            ys.push(acc_s[k]);
            ts.push(times[k + half]);
        }
    }
    anyhow::ensure!(
        rows.len() > 100,
        "too few samples after the warm-up ({})",
        rows.len()
    );
    let x = DMatrix::from_fn(rows.len(), 4, |i, j| rows[i][j]);
    let y = DVector::from_vec(ys.clone());
    let fit = least_squares(&x, &y, 2 * w.len())?;
    let rss = fit.residual.norm_squared();
    Ok(MechanicsFit {
        fit,
        t_s: ts,
        acc: ys,
        rss,
    })
}

/// Scans the dead time over `[around − period, around + period]` for the least residual of [`fit`], refines it
/// by a parabola through the best three, and returns the model, the fit and the dead time's standard deviation
/// (from the residual's curvature, inflated as the Newey–West variance of `b` is over the textbook one).
///
/// # Errors
/// As [`fit`].
pub fn fit_placing_delay(
    series: &Series,
    around: CurrentModel,
) -> anyhow::Result<(CurrentModel, MechanicsFit, f64)> {
    let t = series.period_s;
    let steps = 10;
    let h = t / f64::from(steps);
    let lo = (around.delay_s - t).max(0.0);
    let mut scan = Vec::new();
    for k in 0..=2 * steps {
        let m = CurrentModel {
            delay_s: lo + f64::from(k) * h,
            ..around
        };
        scan.push((m.delay_s, fit(series, &m)?.rss));
    }
    let (ib, _) = scan
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .ok_or_else(|| anyhow::anyhow!("empty scan"))?;
    let mut delay = scan[ib].0;
    let mut curvature = 0.0;
    if ib > 0 && ib + 1 < scan.len() {
        let (r0, r1, r2) = (scan[ib - 1].1, scan[ib].1, scan[ib + 1].1);
        curvature = (r0 - 2.0 * r1 + r2) / (h * h);
        if curvature > 0.0 {
            delay += 0.5 * h * (r0 - r2) / (r0 - 2.0 * r1 + r2);
        }
    }
    let model = CurrentModel {
        delay_s: delay.max(0.0),
        ..around
    };
    let best = fit(series, &model)?;
    let n = best.t_s.len() as f64;
    let sigma2 = best.rss / (n - 4.0);
    let inflation = best.fit.cov[(1, 1)] / best.fit.cov_ols[(1, 1)];
    let sigma = if curvature > 0.0 {
        (2.0 * sigma2 * inflation.max(1.0) / curvature).sqrt()
    } else {
        t
    };
    Ok((model, best, sigma))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_weighted_integral_matches_a_fine_quadrature() {
        let p = Piece {
            s0: 2e-4,
            s1: 1e-3,
            c: 0.7,
            i0: -0.3,
        };
        let (alpha, beta, lag) = (1e3, -1e6, 4e-4);
        let n = 200_000;
        let h = (p.s1 - p.s0) / f64::from(n);
        let q: f64 = (0..n)
            .map(|k| {
                let s = p.s0 + (f64::from(k) + 0.5) * h;
                (alpha + beta * s) * (p.c + (p.i0 - p.c) * (-(s - p.s0) / lag).exp()) * h
            })
            .sum();
        assert!(
            (weighted(&p, lag, alpha, beta) - q).abs() < 1e-9,
            "{} vs {q}",
            weighted(&p, lag, alpha, beta)
        );
        assert!((hann(21).iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
