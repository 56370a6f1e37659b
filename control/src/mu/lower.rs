//! μ lower bounds at one frequency: a structured Δ that makes `I − M Δ` singular, as small as found.
//!
//! - [`lower_bound`]: the power iteration of Packard and Doyle for complex blocks (every block, real ones
//!   included, taken as complex: it bounds the complex μ that `mu::upper` bounds from above, so the two
//!   show that bound's gap). From its vectors it builds a rank-one `Δ_k = b_k a_kᴴ/(‖b_k‖‖a_k‖)` per block
//!   (σ̄ = 1) and returns `ρ(M Δ)`: for complex structures `μ(M) = max ρ(M Δ)` over `σ̄(Δ) ≤ 1`, so the
//!   figure is a lower bound whether or not the iteration converged.
//! - [`real_lower_bound`]: for a structure of real scalars only (robust stability against parameters), a
//!   search over real `δ`: `det(I − M diag(δ))` is affine in each `δ_i`, so along a line where the other
//!   `δ`s are fixed the `δ_i` that makes it zero is `−f(0)/(f(1) − f(0))`, real where that ratio's
//!   imaginary part changes sign; the smallest `‖δ‖_∞` found gives `μ_real ≥ 1/‖δ‖_∞`.
//!
//! It does not compute the upper bound (`mu::upper`).

use nalgebra::{DVector, Schur};
use num_complex::Complex64;

use super::structure::{CMatrix, MuError, Structure};

/// The lower bound and the perturbation that attains it.
#[derive(Clone, Debug, PartialEq)]
pub struct LowerBound {
    /// `ρ(M Δ)` with `σ̄(Δ) = 1`: μ ≥ this.
    pub mu: f64,
    /// The perturbation (block diagonal, σ̄ = 1); `Δ/mu` makes `I − M Δ/mu` singular.
    pub delta: CMatrix,
}

fn spectral_radius(a: &CMatrix) -> Result<f64, MuError> {
    if a.nrows() == 0 {
        return Ok(0.0);
    }
    let schur = Schur::try_new(a.clone(), f64::EPSILON, 10_000).ok_or(MuError::NoConvergence)?;
    let eig = schur.eigenvalues().ok_or(MuError::NoConvergence)?;
    Ok(eig.iter().map(|v| v.norm()).fold(0.0, f64::max))
}

fn normalize(v: &mut DVector<Complex64>) {
    let n = v.norm();
    if n > 0.0 {
        v.unscale_mut(n);
    }
}

/// The block-diagonal Δ (σ̄ = 1 per block) aligned with `b_k a_kᴴ`.
fn delta_from(s: &Structure, a: &DVector<Complex64>, b: &DVector<Complex64>) -> CMatrix {
    let (rows, cols) = s.shape();
    let mut delta = CMatrix::zeros(cols, rows);
    for &(r0, nr, c0, nc) in &s.ranges() {
        let ak = a.rows(r0, nr);
        let bk = b.rows(c0, nc);
        let (na, nb) = (ak.norm(), bk.norm());
        if na > 0.0 && nb > 0.0 {
            let blk = bk * ak.adjoint() / Complex64::new(na * nb, 0.0);
            delta.view_mut((c0, r0), (nc, nr)).copy_from(&blk);
        } else if nr == 1
            && nc == 1
            && let Some(v) = delta.get_mut((c0, r0))
        {
            *v = Complex64::new(1.0, 0.0);
        }
    }
    delta
}

/// Each block of `v` rescaled to the norm of the same block of `by`: blocks of `v` are the rows of `M`
/// (`on_rows`) or its columns, those of `by` the other side.
fn rescale(
    v: &DVector<Complex64>,
    by: &DVector<Complex64>,
    ranges: &[(usize, usize, usize, usize)],
    on_rows: bool,
) -> DVector<Complex64> {
    let mut out = DVector::zeros(v.len());
    for &(r0, nr, c0, nc) in ranges {
        let ((v0, vn), (b0, bn)) = if on_rows {
            ((r0, nr), (c0, nc))
        } else {
            ((c0, nc), (r0, nr))
        };
        let (nv, nb) = (v.rows(v0, vn).norm(), by.rows(b0, bn).norm());
        if nv > 0.0 {
            out.rows_mut(v0, vn)
                .copy_from(&(v.rows(v0, vn) * Complex64::new(nb / nv, 0.0)));
        }
    }
    out
}

/// The Packard–Doyle power iteration from one start vector `b`; returns `ρ(M Δ)` and `Δ`.
fn power_from(m: &CMatrix, s: &Structure, mut b: DVector<Complex64>) -> Result<LowerBound, MuError> {
    let ranges = s.ranges();
    let mut w = DVector::from_element(m.ncols(), Complex64::new(1.0, 0.0));
    let mut best = LowerBound {
        mu: 0.0,
        delta: CMatrix::zeros(m.ncols(), m.nrows()),
    };
    normalize(&mut b);
    for it in 0..200 {
        let a = m * &b;
        // z_k = (‖w_k‖/‖a_k‖) a_k, then w = Mᴴ z, then b_k = (‖a_k‖/‖w_k‖) w_k.
        let mut z = rescale(&a, &w, &ranges, true);
        normalize(&mut z);
        w = m.adjoint() * &z;
        let mut next = rescale(&w, &a, &ranges, false);
        normalize(&mut next);
        if next.norm() == 0.0 {
            break;
        }
        let moved = (&next - &b).norm();
        b = next;
        if it % 10 == 9 || moved < 1e-10 {
            let a = m * &b;
            let delta = delta_from(s, &a, &b);
            let rho = spectral_radius(&(m * &delta))?;
            if rho > best.mu {
                best = LowerBound { mu: rho, delta };
            }
            if moved < 1e-10 {
                break;
            }
        }
    }
    Ok(best)
}

/// The complex μ lower bound by power iteration, from a few start vectors (the right singular vector of
/// `M` and fixed pseudo-random ones, so results are deterministic); the best is returned.
///
/// # Errors
/// [`MuError::Shape`], [`MuError::NotFinite`], [`MuError::NoConvergence`].
pub fn lower_bound(m: &CMatrix, s: &Structure) -> Result<LowerBound, MuError> {
    s.check(m)?;
    let n = m.ncols();
    let mut starts = Vec::new();
    if let Some(v_t) = m
        .clone()
        .try_svd(false, true, f64::EPSILON, 10_000)
        .and_then(|svd| svd.v_t)
    {
        starts.push(v_t.row(0).adjoint());
    }
    for seed in 1..=4_u32 {
        starts.push(DVector::from_fn(n, |i, _| {
            let phase = f64::from(seed) * 2.399_963 * (i as f64 + 1.0);
            Complex64::from_polar(1.0 + 0.1 * f64::from(seed) * i as f64, phase)
        }));
    }
    let mut best = LowerBound {
        mu: 0.0,
        delta: CMatrix::zeros(n, m.nrows()),
    };
    for b in starts {
        let lb = power_from(m, s, b)?;
        if lb.mu > best.mu {
            best = lb;
        }
    }
    Ok(best)
}

fn set(v: &mut [f64], i: usize, x: f64) {
    if let Some(e) = v.get_mut(i) {
        *e = x;
    }
}

/// The real μ lower bound for a structure of real scalars (see the module's docs): `1/‖δ‖_∞` of the
/// smallest real `δ` found with `det(I − M diag(δ)) = 0`, searched on a grid of `grid` points per
/// coordinate over `[−r, r]` for each line direction and refined by secant steps; 0 when none is found.
///
/// # Errors
/// [`MuError::Shape`], [`MuError::NotFinite`]; a structure with a block that is not a real scalar is a
/// [`MuError::Shape`] too (this search is for parameter-only structures).
pub fn real_lower_bound(m: &CMatrix, s: &Structure, r: f64, grid: usize) -> Result<f64, MuError> {
    s.check(m)?;
    let n = m.nrows();
    if !s.all_real() || m.ncols() != n {
        let (rows, cols) = s.shape();
        return Err(MuError::Shape {
            rows: m.nrows(),
            cols: m.ncols(),
            want_rows: rows,
            want_cols: cols,
        });
    }
    let det = |d: &[f64]| -> Complex64 {
        let scale = CMatrix::from_diagonal(&DVector::from_iterator(
            n,
            d.iter().map(|&v| Complex64::new(v, 0.0)),
        ));
        (CMatrix::identity(n, n) - m * scale).determinant()
    };
    // The δ_i that zeroes the determinant with the other coordinates fixed (affine in δ_i).
    let solve = |d: &[f64], i: usize| -> Complex64 {
        let mut d0 = d.to_vec();
        set(&mut d0, i, 0.0);
        let f0 = det(&d0);
        set(&mut d0, i, 1.0);
        let f1 = det(&d0);
        let slope = f1 - f0;
        if slope.norm() == 0.0 {
            Complex64::new(f64::INFINITY, 0.0)
        } else {
            -f0 / slope
        }
    };
    let mut best = f64::INFINITY;
    let tol = 1e-9;
    // Records δ with δ_i solved, if that δ_i is real.
    let record = |d: &[f64], i: usize, best: &mut f64| {
        let di = solve(d, i);
        if di.re.is_finite() && di.im.abs() <= tol * di.re.abs().max(1.0) {
            let norm = d
                .iter()
                .enumerate()
                .map(|(j, v)| if j == i { di.re.abs() } else { v.abs() })
                .fold(0.0, f64::max);
            *best = best.min(norm);
        }
    };
    let g = grid.max(2);
    for i in 0..n {
        let rest: Vec<usize> = (0..n).filter(|&j| j != i).collect();
        if rest.is_empty() {
            record(&vec![0.0; n], i, &mut best);
            continue;
        }
        // Walk a line in coordinate `line` (one of the others) for every grid point of the rest.
        for (li, &line) in rest.iter().enumerate() {
            let fixed: Vec<usize> = rest
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != li)
                .map(|(_, &j)| j)
                .collect();
            let points = g.pow(u32::try_from(fixed.len()).unwrap_or(0));
            for p in 0..points {
                let mut d = vec![0.0; n];
                let mut q = p;
                for &j in &fixed {
                    set(&mut d, j, -r + 2.0 * r * (q % g) as f64 / (g - 1) as f64);
                    q /= g;
                }
                let im_at = |t: f64, d: &mut Vec<f64>| {
                    set(d, line, t);
                    solve(d, i).im
                };
                let steps = g * 4;
                let mut prev_t = -r;
                let mut prev = im_at(prev_t, &mut d);
                record(&d, i, &mut best);
                for k in 1..=steps {
                    let t = -r + 2.0 * r * k as f64 / steps as f64;
                    let cur = im_at(t, &mut d);
                    record(&d, i, &mut best);
                    if prev.is_finite() && cur.is_finite() && (prev < 0.0) != (cur < 0.0) {
                        // Secant on Im(δ_i(t)) = 0 within [prev_t, t].
                        let (mut t0, mut f0, mut t1, mut f1) = (prev_t, prev, t, cur);
                        for _ in 0..60 {
                            if f1 == f0 || f1 == 0.0 {
                                break;
                            }
                            let t2 = (t1 - f1 * (t1 - t0) / (f1 - f0)).clamp(prev_t, t);
                            (t0, f0) = (t1, f1);
                            t1 = t2;
                            f1 = im_at(t1, &mut d);
                        }
                        set(&mut d, line, t1);
                        record(&d, i, &mut best);
                    }
                    prev_t = t;
                    prev = cur;
                }
            }
        }
    }
    Ok(if best.is_finite() && best > 0.0 {
        1.0 / best
    } else {
        0.0
    })
}
