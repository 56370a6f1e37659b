//! The μ upper bound at one frequency: `min over D of σ̄(D_L M D_R⁻¹)`.
//!
//! `D_L = diag(d_k I_{outputs_k})`, `D_R = diag(d_k I_{inputs_k})`, one positive scalar per block (the
//! D-scalings that commute with Δ for scalar and full blocks). Real scalar blocks get the same scalings
//! as complex ones, so the figure is the complex-μ upper bound and hence a conservative upper bound on
//! the real (mixed) μ too: no G-scalings here. `σ̄(D_L M D_R⁻¹)` is a convex function of `x = log d`
//! (Safonov), so a local minimum is the minimum; the last block's `d` is fixed at 1 (only ratios matter).
//!
//! How: Osborne's balancing first (each `d_k` in closed form minimizes the Frobenius norm of the scaled
//! matrix, swept until it settles), then descent on `σ̄` itself: the maximum singular value is not smooth
//! where the largest two meet, so each stage minimizes the smooth `(1/t) log Σ_i σ_i^t` (which lies
//! between `log σ̄` and `log σ̄ + (log n)/t`) with gradient `Σ_i w_i (‖u_i,k‖² − ‖v_i,k‖²)` (the
//! singular vectors' shares in block `k`, `w` the softmax weights), with t growing stage by stage. Every
//! `D` tried is a valid bound; the least `σ̄` seen is returned with its `d`. It does not compute the lower
//! bound (`mu::lower`) or fit the scalings over frequency (`mu::dfit`).

use nalgebra::DVector;
use num_complex::Complex64;

use super::structure::{CMatrix, MuError, Structure};

/// The upper bound at one frequency and the scalings that give it.
#[derive(Clone, Debug, PartialEq)]
pub struct UpperBound {
    /// `σ̄(D_L M D_R⁻¹)` at the scalings below.
    pub mu: f64,
    /// `d_k` per block (the last is 1).
    pub d: Vec<f64>,
    /// `σ̄(M)` (no scaling): the bound the scalings improved on.
    pub unscaled: f64,
}

/// `D_L M D_R⁻¹` for per-block log-scalings `x`.
#[must_use]
pub fn scaled(m: &CMatrix, s: &Structure, x: &[f64]) -> CMatrix {
    let ranges = s.ranges();
    let mut out = m.clone();
    for (i, &(r0, rows, _, _)) in ranges.iter().enumerate() {
        for (j, &(_, _, c0, cols)) in ranges.iter().enumerate() {
            let f = (x.get(i).copied().unwrap_or(0.0) - x.get(j).copied().unwrap_or(0.0)).exp();
            out.view_mut((r0, c0), (rows, cols)).scale_mut(f);
        }
    }
    out
}

fn singular_values(m: &CMatrix) -> Result<DVector<f64>, MuError> {
    m.clone()
        .try_svd(false, false, f64::EPSILON, 10_000)
        .map(|svd| svd.singular_values)
        .ok_or(MuError::NoConvergence)
}

/// `σ̄(M)`.
///
/// # Errors
/// [`MuError::NoConvergence`].
pub fn sigma_max(m: &CMatrix) -> Result<f64, MuError> {
    Ok(singular_values(m)?.iter().copied().fold(0.0, f64::max))
}

/// Osborne's balancing: sweeps of the closed-form `d_k` that minimize `‖D_L M D_R⁻¹‖_F`.
fn osborne(m: &CMatrix, s: &Structure) -> Vec<f64> {
    let ranges = s.ranges();
    let k = ranges.len();
    // a[i][j] = ‖M_ij‖_F² for block row i, block column j.
    let a: Vec<Vec<f64>> = ranges
        .iter()
        .map(|&(r0, rows, _, _)| {
            ranges
                .iter()
                .map(|&(_, _, c0, cols)| m.view((r0, c0), (rows, cols)).norm_squared())
                .collect()
        })
        .collect();
    let at = |i: usize, j: usize| a.get(i).and_then(|r| r.get(j)).copied().unwrap_or(0.0);
    let mut x = vec![0.0_f64; k];
    for _ in 0..50 {
        let mut moved = 0.0_f64;
        for kk in 0..k.saturating_sub(1) {
            // Terms with d_k: Σ_{j≠k} t·a_kj/d_j² + d_j²·a_jk/t, t = d_k²  ⇒  t = sqrt(Q/P).
            let (mut p, mut q) = (0.0, 0.0);
            for j in (0..k).filter(|&j| j != kk) {
                let dj2 = (2.0 * x.get(j).copied().unwrap_or(0.0)).exp();
                p += at(kk, j) / dj2;
                q += at(j, kk) * dj2;
            }
            if p > 0.0 && q > 0.0 {
                let new = 0.25 * (q / p).ln();
                if let Some(xk) = x.get_mut(kk) {
                    moved = moved.max((new - *xk).abs());
                    *xk = new;
                }
            }
        }
        if moved < 1e-9 {
            break;
        }
    }
    // Osborne fixes nothing; renormalize so the last block's d is 1.
    let last = x.last().copied().unwrap_or(0.0);
    x.iter_mut().for_each(|v| *v -= last);
    x
}

/// The smoothed objective `(1/t) log Σ σ_i^t` (in log σ) and its gradient in `x`.
pub(super) fn smooth(m: &CMatrix, s: &Structure, x: &[f64], t: f64) -> Result<(f64, f64, Vec<f64>), MuError> {
    let a = scaled(m, s, x);
    let svd = a
        .try_svd(true, true, f64::EPSILON, 10_000)
        .ok_or(MuError::NoConvergence)?;
    let (Some(u), Some(v_t)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return Err(MuError::NoConvergence);
    };
    let sv = &svd.singular_values;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    if smax <= 0.0 {
        return Ok((f64::NEG_INFINITY, 0.0, vec![0.0; x.len()]));
    }
    let logs: Vec<f64> = sv.iter().map(|&v| (v / smax).max(1e-300).ln()).collect();
    let w: Vec<f64> = logs.iter().map(|l| (t * l).exp()).collect();
    let sum: f64 = w.iter().sum();
    let value = smax.ln() + sum.ln() / t;
    let mut grad = vec![0.0; x.len()];
    for (i, wi) in w.iter().enumerate() {
        let wi = wi / sum;
        if wi < 1e-12 {
            continue;
        }
        for (k, &(r0, rows, c0, cols)) in s.ranges().iter().enumerate() {
            let uk: f64 = (r0..r0 + rows)
                .map(|r| u.get((r, i)).map_or(0.0, Complex64::norm_sqr))
                .sum();
            let vk: f64 = (c0..c0 + cols)
                .map(|c| v_t.get((i, c)).map_or(0.0, Complex64::norm_sqr))
                .sum();
            if let Some(g) = grad.get_mut(k) {
                *g += wi * (uk - vk);
            }
        }
    }
    // The last block's scaling is fixed.
    if let Some(g) = grad.last_mut() {
        *g = 0.0;
    }
    Ok((value, smax, grad))
}

/// The upper bound of μ_Δ(M) by D-scalings (see the module's docs for the method).
///
/// # Errors
/// [`MuError::Shape`], [`MuError::NotFinite`], [`MuError::NoConvergence`].
pub fn upper_bound(m: &CMatrix, s: &Structure) -> Result<UpperBound, MuError> {
    upper_bound_from(m, s, None)
}

/// As [`upper_bound`], starting from the log-scalings `start` (the previous frequency's, in a sweep)
/// when given; Osborne's balancing is always tried too and the better start is kept.
///
/// # Errors
/// As [`upper_bound`].
pub fn upper_bound_from(m: &CMatrix, s: &Structure, start: Option<&[f64]>) -> Result<UpperBound, MuError> {
    s.check(m)?;
    let k = s.blocks().len();
    let unscaled = sigma_max(m)?;
    let mut best_x = vec![0.0; k];
    let mut best = unscaled;
    let consider = |x: Vec<f64>, best: &mut f64, best_x: &mut Vec<f64>| -> Result<(), MuError> {
        let v = sigma_max(&scaled(m, s, &x))?;
        if v < *best {
            *best = v;
            *best_x = x;
        }
        Ok(())
    };
    consider(osborne(m, s), &mut best, &mut best_x)?;
    if let Some(x0) = start.filter(|x0| x0.len() == k) {
        consider(x0.to_vec(), &mut best, &mut best_x)?;
    }
    if k > 1 && best > 0.0 {
        let mut x = best_x.clone();
        for t in [8.0, 32.0, 128.0, 512.0, 2048.0, 8192.0] {
            let (mut f, _, mut g) = smooth(m, s, &x, t)?;
            let mut step = 1.0;
            for _ in 0..200 {
                let gn: f64 = g.iter().map(|v| v * v).sum::<f64>();
                if gn < 1e-18 {
                    break;
                }
                // Backtracking (Armijo) along −g.
                let mut accepted = false;
                while step > 1e-12 {
                    let trial: Vec<f64> = x.iter().zip(&g).map(|(xi, gi)| xi - step * gi).collect();
                    let (ft, smax, gt) = smooth(m, s, &trial, t)?;
                    if ft <= f - 1e-4 * step * gn {
                        if smax < best {
                            best = smax;
                            best_x.clone_from(&trial);
                        }
                        x = trial;
                        f = ft;
                        g = gt;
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
    }
    Ok(UpperBound {
        mu: best,
        d: best_x.iter().map(|v| v.exp()).collect(),
        unscaled,
    })
}
