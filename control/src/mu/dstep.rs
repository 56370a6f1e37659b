//! The D step of D-K iteration: rational D-scales for the next K step, from the current loop.
//!
//! First each parameter's frequency-wise scaling `d_k(ω)` of the RP upper bound is fitted in
//! log-magnitude (`mu::dfit`, weighted by `(μ(ω)/μ_peak)²`). That fit is only a start: what the K step
//! will be asked to make small is `sup_ω σ̄(D(jω) M(jω) D(jω)⁻¹)` with the *fitted* D, and a fit that
//! is off by a factor 3 where the scalings are loosely determined can raise it far above μ (measured on
//! the joint: the order-1 log fit raised the scaled peak from μ's 3.34 to 3.40). So the fit's parameters
//! are then refined against that peak directly: the smooth maximum `(1/t) ln Σ_ω exp(t · s_ω)` of the
//! smoothed log-σ̄ `s_ω` of each frequency (`mu::upper`'s smoothing, whose gradient in the block
//! log-scalings is the singular vectors' shares) by gradient descent with backtracking, `t` growing stage
//! by stage; the best peak seen is kept. Poles and zeros stay within a decade beyond the band.
//!
//! Not here: the K step and the iteration (`mu::dk`).

use super::analysis::AnalysisError;
use super::analysis::{MuPoint, closed_loop_at, rp_structure};
use super::dfit::{DScale, FitError, fit};
use super::dk_error::DkError;
use super::joint::UNCERTAIN_PARAMETERS;
use super::structure::{CMatrix, MuError};
use super::upper::{scaled, sigma_max, smooth};
use crate::ss::StateSpace;

/// Fitted scales, their log fit's worst error and the peak of `σ̄(D M D⁻¹)` they give on the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct DStep {
    /// One scale per uncertain parameter.
    pub scales: Vec<DScale>,
    /// Worst `|ln(d_fit(ω)/d(ω))|` of the log-magnitude fit where μ is above half its peak.
    pub log_fit_error: f64,
    /// `max_ω σ̄(D M D⁻¹)` with the log fit.
    pub log_fit_peak: f64,
    /// `max_ω σ̄(D M D⁻¹)` with the refined scales (what the K step starts from).
    pub peak: f64,
}

fn peak_of(points: &[MuPoint]) -> f64 {
    points.iter().map(|p| p.rp_upper).fold(0.0, f64::max)
}

/// The log-magnitude fits of the RP sweep's scalings and their worst error where μ is above half its
/// peak.
///
/// # Errors
/// [`FitError`] for scalings that are not positive.
pub fn log_fit(points: &[MuPoint], order: usize) -> Result<(Vec<DScale>, f64), FitError> {
    let omegas: Vec<f64> = points.iter().map(|p| p.omega_rad_s).collect();
    let top = peak_of(points);
    let weights: Vec<f64> = points.iter().map(|p| (p.rp_upper / top).powi(2)).collect();
    let mut scales = Vec::with_capacity(UNCERTAIN_PARAMETERS);
    let mut worst = 0.0_f64;
    for k in 0..UNCERTAIN_PARAMETERS {
        let d: Vec<f64> = points
            .iter()
            .map(|p| p.rp_d.get(k).copied().unwrap_or(1.0).clamp(1e-8, 1e8))
            .collect();
        let s = fit(&omegas, &d, &weights, order)?;
        for ((&w, &dk), p) in omegas.iter().zip(&d).zip(points) {
            if p.rp_upper >= 0.5 * top {
                worst = worst.max((s.magnitude(w) / dk).ln().abs());
            }
        }
        scales.push(s);
    }
    Ok((scales, worst))
}

/// The block log-scalings `x` of `scales` at ω (the performance block's is 0).
fn log_scalings(scales: &[DScale], omega_rad_s: f64) -> Vec<f64> {
    let mut x: Vec<f64> = scales.iter().map(|d| d.magnitude(omega_rad_s).ln()).collect();
    x.push(0.0);
    x
}

/// `max_ω σ̄(D M D⁻¹)` on the grid.
fn true_peak(ms: &[(f64, CMatrix)], scales: &[DScale], perf: (usize, usize)) -> Result<f64, MuError> {
    let s = rp_structure(perf.0, perf.1)?;
    ms.iter().try_fold(0.0_f64, |acc, (w, m)| {
        Ok(acc.max(sigma_max(&scaled(m, &s, &log_scalings(scales, *w)))?))
    })
}

/// The smooth maximum over frequency at stage `t`, and its gradient in the concatenated parameters.
fn objective(
    ms: &[(f64, CMatrix)],
    scales: &[DScale],
    perf: (usize, usize),
    t: f64,
) -> Result<(f64, Vec<f64>), MuError> {
    let s = rp_structure(perf.0, perf.1)?;
    let mut values = Vec::with_capacity(ms.len());
    let mut grads = Vec::with_capacity(ms.len());
    for (w, m) in ms {
        let (v, _, g) = smooth(m, &s, &log_scalings(scales, *w), t)?;
        let mut gp = Vec::new();
        for (k, d) in scales.iter().enumerate() {
            let gk = g.get(k).copied().unwrap_or(0.0);
            gp.extend(d.log_magnitude_gradient(*w).iter().map(|v| gk * v));
        }
        values.push(v);
        grads.push(gp);
    }
    let top = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let weights: Vec<f64> = values.iter().map(|v| (t * (v - top)).exp()).collect();
    let sum: f64 = weights.iter().sum();
    let value = top + sum.ln() / t;
    let n = grads.first().map_or(0, Vec::len);
    let mut grad = vec![0.0; n];
    for (q, g) in weights.iter().zip(&grads) {
        for (acc, gi) in grad.iter_mut().zip(g) {
            *acc += q / sum * gi;
        }
    }
    Ok((value, grad))
}

fn split(scales: &[DScale]) -> Vec<usize> {
    scales.iter().map(|d| d.params().len()).collect()
}

fn flatten(scales: &[DScale]) -> Vec<f64> {
    scales.iter().flat_map(DScale::params).collect()
}

fn unflatten(x: &[f64], sizes: &[usize], lo: f64, hi: f64) -> Vec<DScale> {
    let mut out = Vec::with_capacity(sizes.len());
    let mut at = 0;
    for &n in sizes {
        let mut p: Vec<f64> = x.iter().skip(at).take(n).copied().collect();
        p.iter_mut().skip(1).for_each(|v| *v = v.clamp(lo, hi));
        out.push(DScale::from_params(&p));
        at += n;
    }
    out
}

/// Refines `start` against the scaled peak on the loop matrices `ms` (module docs).
fn refine(
    ms: &[(f64, CMatrix)],
    start: Vec<DScale>,
    perf: (usize, usize),
    band: (f64, f64),
) -> Result<(Vec<DScale>, f64), MuError> {
    let (lo, hi) = ((band.0 / 10.0).ln(), (band.1 * 10.0).ln());
    let sizes = split(&start);
    let mut best_peak = true_peak(ms, &start, perf)?;
    let mut best = start;
    let mut x = flatten(&best);
    for t in [8.0, 32.0, 128.0, 512.0] {
        let (mut f, mut g) = objective(ms, &unflatten(&x, &sizes, lo, hi), perf, t)?;
        let mut step = 1.0;
        for _ in 0..100 {
            let gn: f64 = g.iter().map(|v| v * v).sum();
            if gn < 1e-16 {
                break;
            }
            let mut accepted = false;
            while step > 1e-10 {
                let trial: Vec<f64> = x.iter().zip(&g).map(|(xi, gi)| xi - step * gi).collect();
                let cand = unflatten(&trial, &sizes, lo, hi);
                let (ft, gt) = objective(ms, &cand, perf, t)?;
                if ft <= f - 1e-4 * step * gn {
                    let pk = true_peak(ms, &cand, perf)?;
                    if pk < best_peak {
                        best_peak = pk;
                        best = cand;
                    }
                    (x, f, g) = (flatten(&unflatten(&trial, &sizes, lo, hi)), ft, gt);
                    step *= 2.0;
                    accepted = true;
                    break;
                }
                step *= 0.5;
            }
            if !accepted {
                break;
            }
        }
    }
    Ok((best, best_peak))
}

/// The D step for the loop of `p` and `k` whose RP sweep is `points`: the log fit of `order`, refined
/// against the scaled peak (module docs).
///
/// # Errors
/// [`DkError::Fit`] for scalings that are not positive, [`DkError::Analysis`] for a loop matrix or
/// bound that fails.
pub fn d_step(p: &StateSpace, k: &StateSpace, points: &[MuPoint], order: usize) -> Result<DStep, DkError> {
    let (scales, log_fit_error) = log_fit(points, order)?;
    let ms = points
        .iter()
        .map(|pt| closed_loop_at(p, k, pt.omega_rad_s).map(|m| (pt.omega_rad_s, m)))
        .collect::<Result<Vec<_>, _>>()?;
    let Some((_, m0)) = ms.first() else {
        return Err(AnalysisError::Mu(MuError::EmptyStructure).into());
    };
    let perf = (
        m0.nrows() - UNCERTAIN_PARAMETERS,
        m0.ncols() - UNCERTAIN_PARAMETERS,
    );
    let log_fit_peak = true_peak(&ms, &scales, perf).map_err(AnalysisError::Mu)?;
    let band = (
        points.first().map_or(1.0, |p| p.omega_rad_s),
        points.last().map_or(1.0, |p| p.omega_rad_s),
    );
    let (scales, peak) = refine(&ms, scales, perf, band).map_err(AnalysisError::Mu)?;
    Ok(DStep {
        scales,
        log_fit_error,
        log_fit_peak,
        peak,
    })
}
