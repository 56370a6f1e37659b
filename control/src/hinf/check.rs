//! The assumptions of the two-Riccati formulas, checked one by one (each failure its own
//! [`HinfError`] variant), and the scaling that brings `D₁₂` to `[0; I]` and `D₂₁` to `[0, I]`:
//! `z = Q₁₂ z̃`, `u = R₁₂ ũ`, `w = Q₂₁ w̃`, `ỹ = R₂₁ y` with `Q₁₂`, `Q₂₁` orthogonal (the norm from `w`
//! to `z` is unchanged) from the SVDs of `D₁₂` and `D₂₁`.

use nalgebra::{DMatrix, DMatrixView};
use num_complex::Complex64;

use super::{GeneralizedPlant, HinfError};
use crate::riccati::eigenvalues;

/// The plant after the checks, in scaled coordinates (`D₁₂ = [0; I]`, `D₂₁ = [0, I]`).
#[derive(Clone, Debug)]
pub(super) struct Scaled {
    pub a: DMatrix<f64>,
    pub b1: DMatrix<f64>,
    pub b2: DMatrix<f64>,
    pub c1: DMatrix<f64>,
    pub c2: DMatrix<f64>,
    pub d11: DMatrix<f64>,
    /// `D₂₂` in scaled coordinates (shifted out of the loop; put back on the controller).
    pub d22: DMatrix<f64>,
    /// `u = R₁₂ ũ` (m₂×m₂).
    pub r12: DMatrix<f64>,
    /// `ỹ = R₂₁ y` (p₂×p₂).
    pub r21: DMatrix<f64>,
}

/// Relative rank tolerance for D₁₂, D₂₁ and the PBH tests.
const RANK_TOL: f64 = 1e-10;
/// An eigenvalue with `Re λ ≥ −AXIS_TOL (1 + |λ|)` is tested as an unstable (or axis) mode.
const AXIS_TOL: f64 = 1e-9;

fn to_complex(m: &DMatrix<f64>) -> DMatrix<Complex64> {
    m.map(|v| Complex64::new(v, 0.0))
}

/// The smallest of the `min(rows, cols)` singular values, relative to the largest (1 if empty).
fn min_singular_relative(m: DMatrix<Complex64>) -> f64 {
    let s = m.singular_values();
    let max = s.max();
    if s.is_empty() || max == 0.0 {
        return 0.0;
    }
    s.min() / max
}

/// An orthonormal basis of the orthogonal complement of the columns of `u` (orthonormal, k×r).
fn complement(u: &DMatrix<f64>) -> DMatrix<f64> {
    let (k, r) = u.shape();
    let mut aug = DMatrix::zeros(k, r + k);
    aug.view_mut((0, 0), (k, r)).copy_from(u);
    aug.view_mut((0, r), (k, k)).copy_from(&DMatrix::identity(k, k));
    let q = aug.qr().q();
    q.columns(r, k - r).into_owned()
}

/// Modes λ of `a` with Re λ ≥ −tol that lose rank in `[A − λI, b]` (`rows = false`) or `[A − λI; c]`.
fn uncontrollable_unstable(
    a: &DMatrix<f64>,
    extra: &DMatrix<f64>,
    columns: bool,
) -> Result<Option<Complex64>, HinfError> {
    let n = a.nrows();
    let scale = a.norm() + extra.norm();
    for l in eigenvalues(a).map_err(|_| HinfError::Eigenvalues)? {
        if l.re < -AXIS_TOL * (1.0 + l.norm()) {
            continue;
        }
        let shifted = to_complex(a) - DMatrix::<Complex64>::identity(n, n) * l;
        let m = if columns {
            let mut m = DMatrix::zeros(n, n + extra.ncols());
            m.view_mut((0, 0), (n, n)).copy_from(&shifted);
            m.view_mut((0, n), (n, extra.ncols()))
                .copy_from(&to_complex(extra));
            m
        } else {
            let mut m = DMatrix::zeros(n + extra.nrows(), n);
            m.view_mut((0, 0), (n, n)).copy_from(&shifted);
            m.view_mut((n, 0), (extra.nrows(), n))
                .copy_from(&to_complex(extra));
            m
        };
        let s = m.singular_values();
        if s.min() <= RANK_TOL * scale.max(1.0) {
            return Ok(Some(l));
        }
    }
    Ok(None)
}

/// The smallest relative singular value of `[A − jωI, B; C, D]` over the candidate frequencies (the
/// imaginary parts of `candidates`' eigenvalues near the axis); the ω where it falls below the tolerance.
fn axis_zero(
    a: &DMatrix<f64>,
    b: DMatrixView<'_, f64>,
    c: DMatrixView<'_, f64>,
    d: DMatrixView<'_, f64>,
    candidates: &DMatrix<f64>,
) -> Result<Option<f64>, HinfError> {
    let n = a.nrows();
    let (p, m) = d.shape();
    for l in eigenvalues(candidates).map_err(|_| HinfError::Eigenvalues)? {
        if l.re.abs() > AXIS_TOL * (1.0 + l.norm()) * 1e3 {
            continue;
        }
        let omega = l.im.abs();
        let mut pencil = DMatrix::<Complex64>::zeros(n + p, n + m);
        pencil
            .view_mut((0, 0), (n, n))
            .copy_from(&(to_complex(a) - DMatrix::<Complex64>::identity(n, n) * Complex64::new(0.0, omega)));
        pencil
            .view_mut((0, n), (n, m))
            .copy_from(&to_complex(&b.into_owned()));
        pencil
            .view_mut((n, 0), (p, n))
            .copy_from(&to_complex(&c.into_owned()));
        pencil
            .view_mut((n, n), (p, m))
            .copy_from(&to_complex(&d.into_owned()));
        if min_singular_relative(pencil) <= RANK_TOL {
            return Ok(Some(omega));
        }
    }
    Ok(None)
}

/// A diagonal state scaling `x = T x̃` (powers of 2) that balances each state's row of `[A B]` against its
/// column of `[A; C]` (Osborne's iteration on the states only): a controllable canonical weight like
/// W_u = (1e4 s + 7.5e4)/(s + 7.5e5) has `C ≈ −7.5e9`, `B = 1`, which puts Riccati Hamiltonians' norms near
/// 1e20 and hides their small eigenvalues in rounding. The input–output map does not change.
fn balanced(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut t = vec![1.0f64; n];
    let (mut a, mut b, mut c) = (a.clone(), b.clone(), c.clone());
    for _ in 0..20 {
        let mut changed = false;
        for (i, ti) in t.iter_mut().enumerate() {
            let off = |v: f64, j: usize| if j == i { 0.0 } else { v * v };
            let row: f64 = a.row(i).iter().enumerate().map(|(j, v)| off(*v, j)).sum::<f64>()
                + b.row(i).iter().map(|v| v * v).sum::<f64>();
            let col: f64 = a
                .column(i)
                .iter()
                .enumerate()
                .map(|(j, v)| off(*v, j))
                .sum::<f64>()
                + c.column(i).iter().map(|v| v * v).sum::<f64>();
            if row == 0.0 || col == 0.0 {
                continue;
            }
            // x_i = f x̃_i: row i of [A B] divides by f, column i of [A; C] multiplies by f.
            let f = 2f64.powi(((row / col).sqrt().log2() / 2.0).round() as i32);
            if f != 1.0 {
                changed = true;
                *ti *= f;
                a.row_mut(i).scale_mut(1.0 / f);
                b.row_mut(i).scale_mut(1.0 / f);
                a.column_mut(i).scale_mut(f);
                c.column_mut(i).scale_mut(f);
            }
        }
        if !changed {
            break;
        }
    }
    (a, b, c)
}

/// The SVD of `d` if it has full rank (`shape_ok`: enough rows or columns for it), else its smallest
/// singular value (0 when the shape alone rules it out).
fn full_rank(
    d: DMatrixView<'_, f64>,
    shape_ok: bool,
) -> Result<nalgebra::linalg::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>, f64> {
    if !shape_ok {
        return Err(0.0);
    }
    let svd = d.into_owned().svd(true, true);
    let s = &svd.singular_values;
    if s.min() <= RANK_TOL * s.max().max(1.0) {
        return Err(s.min());
    }
    Ok(svd)
}

/// Checks every assumption and scales the plant.
///
/// # Errors
/// The first failed assumption, in the order of [`HinfError`]'s variants.
pub(super) fn checked_and_scaled(plant: &GeneralizedPlant) -> Result<Scaled, HinfError> {
    let sys = plant.sys();
    let (m2, p2) = (plant.controls(), plant.measurements());
    let (m1, p1) = (plant.exogenous(), plant.errors());
    let (a, b, c) = balanced(sys.a(), sys.b(), sys.c());
    let b1 = b.columns(0, m1);
    let b2 = b.columns(m1, m2);
    let c1 = c.rows(0, p1);
    let c2 = c.rows(p1, p2);
    let d11 = sys.d().view((0, 0), (p1, m1));
    let d12 = sys.d().view((0, m1), (p1, m2));
    let d21 = sys.d().view((p1, 0), (p2, m1));
    let d22 = sys.d().view((p1, m1), (p2, m2));
    if sys
        .a()
        .iter()
        .chain(sys.b().iter())
        .chain(sys.c().iter())
        .chain(sys.d().iter())
        .any(|v| !v.is_finite())
    {
        return Err(HinfError::Plant {
            what: "the generalized plant has a non-finite entry",
        });
    }
    if let Some(l) = uncontrollable_unstable(&a, &b2.into_owned(), true)? {
        return Err(HinfError::NotStabilizable { re: l.re, im: l.im });
    }
    if let Some(l) = uncontrollable_unstable(&a, &c2.into_owned(), false)? {
        return Err(HinfError::NotDetectable { re: l.re, im: l.im });
    }
    let svd12 = full_rank(d12, p1 >= m2).map_err(|sigma_min| HinfError::D12RankDeficient { sigma_min })?;
    let s12 = &svd12.singular_values;
    let svd21 = full_rank(d21, m1 >= p2).map_err(|sigma_min| HinfError::D21RankDeficient { sigma_min })?;
    let s21 = &svd21.singular_values;
    let (Some(u12), Some(vt12), Some(u21), Some(vt21)) = (&svd12.u, &svd12.v_t, &svd21.u, &svd21.v_t) else {
        return Err(HinfError::Eigenvalues);
    };
    // Candidates for axis zeros: the eigenvalues of A − B₂ D₁₂⁺ C₁ and A − B₁ D₂₁⁺ C₂.
    let d12_pinv = vt12.transpose() * DMatrix::from_diagonal(&s12.map(|s| 1.0 / s)) * u12.transpose();
    if let Some(omega) = axis_zero(&a, b2, c1, d12, &(&a - b2 * &d12_pinv * c1))? {
        return Err(HinfError::P12AxisZero { omega_rad_s: omega });
    }
    let d21_pinv = vt21.transpose() * DMatrix::from_diagonal(&s21.map(|s| 1.0 / s)) * u21.transpose();
    if let Some(omega) = axis_zero(&a, b1, c2, d21, &(&a - b1 * &d21_pinv * c2))? {
        return Err(HinfError::P21AxisZero { omega_rad_s: omega });
    }
    // D₁₂ = U Σ Vᵀ: Q₁₂ = [U⊥, U], R₁₂ = V Σ⁻¹. D₂₁ = U Σ Vᵀ: Q₂₁ = [V⊥, V], R₂₁ = Σ⁻¹ Uᵀ.
    let mut q12 = DMatrix::zeros(p1, p1);
    q12.view_mut((0, 0), (p1, p1 - m2)).copy_from(&complement(u12));
    q12.view_mut((0, p1 - m2), (p1, m2)).copy_from(u12);
    let r12 = vt12.transpose() * DMatrix::from_diagonal(&s12.map(|s| 1.0 / s));
    let v21 = vt21.transpose();
    let mut q21 = DMatrix::zeros(m1, m1);
    q21.view_mut((0, 0), (m1, m1 - p2)).copy_from(&complement(&v21));
    q21.view_mut((0, m1 - p2), (m1, p2)).copy_from(&v21);
    let r21 = DMatrix::from_diagonal(&s21.map(|s| 1.0 / s)) * u21.transpose();
    Ok(Scaled {
        b1: b1 * &q21,
        b2: b2 * &r12,
        c1: q12.transpose() * c1,
        c2: &r21 * c2,
        d11: q12.transpose() * d11 * &q21,
        d22: &r21 * d22 * &r12,
        a,
        r12,
        r21,
    })
}
