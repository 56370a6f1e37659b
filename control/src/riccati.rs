//! The continuous algebraic Riccati equation `Aᵀ X + X A − X G X + Q = 0` (G, Q symmetric), its
//! stabilizing solution from the Hamiltonian `H = [[A, −G], [−Q, −Aᵀ]]`.
//!
//! Method: the stable invariant subspace of `H` is the null space of `sign(H) + I` ([`crate::sign`],
//! Newton with determinant scaling: no eigenvalue ordering needed, where nalgebra's real Schur form is
//! unordered), so with `W = sign(H)` the solution solves the overdetermined
//! `[W₁₂; W₂₂ + I] X = −[W₁₁ + I; W₂₁]` (least squares by SVD; Roberts 1971, Byers 1987). Up to two Newton
//! steps on the equation itself (each a Lyapunov solve with `A − G X`) then refine it while they lower the
//! residual. Every solution is checked: the Hamiltonian must have no eigenvalue on the imaginary axis
//! ([`RiccatiError::ImaginaryAxis`] names the one found), `A − G X` must be stable
//! ([`RiccatiError::NotStabilizing`]), and the relative residual must be small ([`RiccatiError::Residual`]).
//!
//! `G` may be indefinite: the H∞ Riccati equations of [`crate::hinf`] are solved by the same function.
//! What it does not do: no generalized (descriptor) form, no solutions other than the stabilizing one.

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

use crate::sign::{SignError, lyapunov, sign};

/// Why no stabilizing solution was found.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RiccatiError {
    /// Matrix dimensions do not fit (`A` n×n, `G`, `Q` n×n; `B` n×m, `R` m×m).
    #[error("Riccati: matrix dimensions do not fit ({what})")]
    Dimensions {
        /// Which check failed.
        what: &'static str,
    },
    /// A non-finite entry.
    #[error("Riccati: non-finite entry in {what}")]
    NonFinite {
        /// Which matrix.
        what: &'static str,
    },
    /// The Hamiltonian has an eigenvalue on (within rounding of) the imaginary axis: no stabilizing
    /// solution exists (an unobservable or uncontrollable mode on the axis, or γ too small in H∞).
    #[error(
        "Riccati: the Hamiltonian has the eigenvalue {re:.3e} {im:+.3e}j on the imaginary axis: no stabilizing solution"
    )]
    ImaginaryAxis {
        /// Real part.
        re: f64,
        /// Imaginary part (rad/s).
        im: f64,
    },
    /// The sign iteration failed.
    #[error("Riccati: {0}")]
    Sign(#[from] SignError),
    /// The stable subspace is not the graph of a matrix (`[W₁₂; W₂₂ + I]` rank deficient).
    #[error("Riccati: the Hamiltonian's stable subspace has no graph form (rank deficient)")]
    NoGraphForm,
    /// `A − G X` has an eigenvalue with a non-negative real part.
    #[error("Riccati: the solution is not stabilizing (A − G X has the eigenvalue {re:.3e} {im:+.3e}j)")]
    NotStabilizing {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
    /// The residual stayed too large.
    #[error("Riccati: relative residual {relative:.2e} is above {limit:.0e}")]
    Residual {
        /// ‖residual‖ / (‖Q‖ + 2‖A‖‖X‖ + ‖G‖‖X‖²), Frobenius norms.
        relative: f64,
        /// The limit.
        limit: f64,
    },
    /// An eigenvalue computation did not converge.
    #[error("Riccati: eigenvalue iteration did not converge")]
    Eigenvalues,
    /// `R` is singular.
    #[error("Riccati: R is singular")]
    SingularR,
}

/// The stabilizing solution and its checks.
#[derive(Clone, Debug, PartialEq)]
pub struct CareSolution {
    /// X (n×n, symmetric).
    pub x: DMatrix<f64>,
    /// Relative residual ‖Aᵀ X + X A − X G X + Q‖ / (‖Q‖ + 2‖A‖‖X‖ + ‖G‖‖X‖²) (Frobenius).
    pub residual: f64,
    /// The largest real part among the eigenvalues of `A − G X` (< 0).
    pub closed_loop_max_real: f64,
}

/// Largest relative residual accepted.
pub const RESIDUAL_LIMIT: f64 = 1e-8;

/// An eigenvalue with `|Re λ| ≤ AXIS_REL · ‖H‖ + AXIS_IM_REL · |Im λ|` counts as on the imaginary axis.
const AXIS_REL: f64 = 1e-14;
const AXIS_IM_REL: f64 = 1e-8;

/// Eigenvalues of a real square matrix (nalgebra's real Schur form).
///
/// # Errors
/// [`RiccatiError::Eigenvalues`].
pub(crate) fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex64>, RiccatiError> {
    if m.nrows() == 0 {
        return Ok(Vec::new());
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, 10_000).ok_or(RiccatiError::Eigenvalues)?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}

fn check(m: &DMatrix<f64>, n: usize, what: &'static str) -> Result<(), RiccatiError> {
    if m.shape() != (n, n) {
        return Err(RiccatiError::Dimensions { what });
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(RiccatiError::NonFinite { what });
    }
    Ok(())
}

fn residual(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>, x: &DMatrix<f64>) -> f64 {
    let r = a.transpose() * x + x * a - x * g * x + q;
    let scale = q.norm() + 2.0 * a.norm() * x.norm() + g.norm() * x.norm() * x.norm();
    r.norm() / scale.max(f64::MIN_POSITIVE)
}

/// The stabilizing solution of `Aᵀ X + X A − X G X + Q = 0` (`G`, `Q` symmetric n×n; `G` may be
/// indefinite).
///
/// # Errors
/// [`RiccatiError`]: dimensions, non-finite input, a Hamiltonian eigenvalue on the imaginary axis, no
/// stabilizing solution, or a residual above [`RESIDUAL_LIMIT`].
pub fn solve(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<CareSolution, RiccatiError> {
    let n = a.nrows();
    check(a, n, "A")?;
    check(g, n, "G")?;
    check(q, n, "Q")?;
    if n == 0 {
        return Ok(CareSolution {
            x: DMatrix::zeros(0, 0),
            residual: 0.0,
            closed_loop_max_real: f64::NEG_INFINITY,
        });
    }
    let g = (g + g.transpose()) * 0.5;
    let q = (q + q.transpose()) * 0.5;
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let h_norm = h.norm();
    if let Some(l) = eigenvalues(&h)?
        .into_iter()
        .filter(|l| l.re.abs() <= AXIS_REL * h_norm + AXIS_IM_REL * l.im.abs())
        .min_by(|x, y| x.re.abs().total_cmp(&y.re.abs()))
    {
        return Err(RiccatiError::ImaginaryAxis { re: l.re, im: l.im });
    }
    let w = sign(&h)?;
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(w.view((n, n), (n, n)) + &eye));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(w.view((0, 0), (n, n)) + &eye)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-w.view((n, 0), (n, n))));
    let svd = lhs.svd(true, true);
    let smax = svd.singular_values.max();
    if svd.singular_values.min() <= 1e-12 * smax.max(f64::MIN_POSITIVE) {
        return Err(RiccatiError::NoGraphForm);
    }
    let x = svd.solve(&rhs, 0.0).map_err(|_| RiccatiError::NoGraphForm)?;
    let mut x = (&x + x.transpose()) * 0.5;
    let mut res = residual(a, &g, &q, &x);
    for _ in 0..2 {
        // Newton: (A − G X)ᵀ X⁺ + X⁺ (A − G X) + Q + X G X = 0.
        let ac = a - &g * &x;
        let Ok(next) = lyapunov(&ac.transpose(), &(&q + &x * &g * &x)) else {
            break;
        };
        let next_res = residual(a, &g, &q, &next);
        if next_res.is_nan() || next_res >= res {
            break;
        }
        x = next;
        res = next_res;
    }
    let worst = eigenvalues(&(a - &g * &x))?
        .into_iter()
        .max_by(|x, y| x.re.total_cmp(&y.re))
        .unwrap_or(Complex64::new(-1.0, 0.0));
    if worst.re >= 0.0 {
        return Err(RiccatiError::NotStabilizing {
            re: worst.re,
            im: worst.im,
        });
    }
    if res.is_nan() || res > RESIDUAL_LIMIT {
        return Err(RiccatiError::Residual {
            relative: res,
            limit: RESIDUAL_LIMIT,
        });
    }
    Ok(CareSolution {
        x,
        residual: res,
        closed_loop_max_real: worst.re,
    })
}

/// The LQR form `Aᵀ X + X A − X B R⁻¹ Bᵀ X + Q = 0` (scipy's `solve_continuous_are(A, B, Q, R)`).
///
/// # Errors
/// As [`solve`], plus [`RiccatiError::SingularR`] and dimension errors for `B`, `R`.
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<CareSolution, RiccatiError> {
    if b.nrows() != a.nrows() {
        return Err(RiccatiError::Dimensions { what: "B" });
    }
    check(r, b.ncols(), "R")?;
    let ri = r.clone().try_inverse().ok_or(RiccatiError::SingularR)?;
    solve(a, &(b * ri * b.transpose()), q)
}

#[cfg(test)]
mod tests;
