//! The matrix sign function by Newton's iteration with determinant scaling, and the Lyapunov equation
//! solved by the same iteration: the one dense kernel under the Riccati solver ([`crate::riccati`]) and
//! the Gramians of balanced truncation ([`crate::balred`]).
//!
//! `sign(M)` for a matrix without eigenvalues on the imaginary axis is the limit of
//! `Z₀ = M, Z_{k+1} = (c_k Z_k + Z_k⁻¹ / c_k) / 2`, with `c_k = |det Z_k|^(−1/n)` (Byers' determinant
//! scaling, which brings eigenvalues of any magnitude to ±1 in a few steps instead of ~log₂ of the
//! spread). `(I − sign M)/2` projects onto the stable invariant subspace; no eigenvalue ordering is needed,
//! which is why it stands in for an ordered real Schur form here (nalgebra's Schur is unordered).
//!
//! For `A` stable, the Lyapunov equation `A X + X Aᵀ + Q = 0` comes from the sign of the block-triangular
//! `[[A, Q], [0, −Aᵀ]]`, written as the coupled iteration `A_{k+1} = (c A_k + A_k⁻¹/c)/2`,
//! `Q_{k+1} = (c Q_k + A_k⁻¹ Q_k A_k⁻ᵀ / c)/2`, `X = Q_∞ / 2` (Roberts 1971; Benner & Quintana-Ortí 1999).
//!
//! What it does not do: eigenvalues on or within rounding of the imaginary axis make the iteration
//! stall; it reports [`SignError::NoConvergence`] and leaves the diagnosis (which eigenvalue) to the caller.

use nalgebra::DMatrix;

/// Why the sign iteration failed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SignError {
    /// An iterate is singular (an eigenvalue at or next to zero).
    #[error("matrix sign iteration: an iterate is singular (eigenvalue on or near the imaginary axis)")]
    Singular,
    /// No convergence within the iteration limit (eigenvalues near the imaginary axis).
    #[error(
        "matrix sign iteration did not converge in {iterations} steps (eigenvalues near the imaginary axis)"
    )]
    NoConvergence {
        /// Steps taken.
        iterations: usize,
    },
    /// The matrix is not square, or `A` and `Q` differ in size.
    #[error("matrix sign iteration: dimensions do not fit")]
    Dimensions,
    /// A non-finite entry.
    #[error("matrix sign iteration: non-finite entry")]
    NonFinite,
}

const MAX_STEPS: usize = 100;
const TOL: f64 = 1e-13;

/// `|det Z|^(−1/n)`, from the LU factors' diagonal in logarithms (no over- or underflow).
fn det_scale(lu_diag: impl Iterator<Item = f64>, n: usize) -> f64 {
    let log_det: f64 = lu_diag.map(|u| u.abs().ln()).sum();
    let c = (-log_det / n as f64).exp();
    if c.is_finite() && c > 0.0 { c } else { 1.0 }
}

fn one_norm(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// One scaled Newton step's inverse and scale: `(Z⁻¹, c)`, scaling only while far from convergence.
fn inverse_and_scale(z: &DMatrix<f64>, scale: bool) -> Result<(DMatrix<f64>, f64), SignError> {
    let n = z.nrows();
    let lu = z.clone().lu();
    let inv = lu.try_inverse().ok_or(SignError::Singular)?;
    if inv.iter().any(|v| !v.is_finite()) {
        return Err(SignError::Singular);
    }
    let c = if scale {
        det_scale(lu.u().diagonal().iter().copied(), n)
    } else {
        1.0
    };
    Ok((inv, c))
}

/// `sign(M)`: the matrix with M's eigenvectors and eigenvalues ±1 by the sign of their real parts.
///
/// # Errors
/// [`SignError`]: not square, non-finite, or eigenvalues on (or numerically at) the imaginary axis.
pub fn sign(m: &DMatrix<f64>) -> Result<DMatrix<f64>, SignError> {
    if !m.is_square() {
        return Err(SignError::Dimensions);
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(SignError::NonFinite);
    }
    let mut z = m.clone();
    let mut scale = true;
    for step in 0..MAX_STEPS {
        let (inv, c) = inverse_and_scale(&z, scale)?;
        let next = (&z * c + inv / c) * 0.5;
        let change = one_norm(&(&next - &z));
        let size = one_norm(&next);
        z = next;
        if change <= TOL.sqrt() * size {
            scale = false; // quadratic convergence from here: scaling would only perturb it
        }
        if change <= TOL * size * 10.0 || (step > 3 && change <= TOL.sqrt() * 1e-4 * size) {
            return Ok(z);
        }
    }
    Err(SignError::NoConvergence {
        iterations: MAX_STEPS,
    })
}

/// Solves `A X + X Aᵀ + Q = 0` for a stable `A` (every eigenvalue in the open left half plane); `X` is
/// symmetric when `Q` is. For `Q = B Bᵀ` it is the controllability Gramian.
///
/// # Errors
/// [`SignError`]: dimensions, non-finite input, or `A` with eigenvalues on or near the imaginary axis
/// (the caller checks that `A` is stable: an unstable `A` converges to the wrong equation's solution).
pub fn lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, SignError> {
    if !a.is_square() || q.shape() != a.shape() {
        return Err(SignError::Dimensions);
    }
    if a.iter().chain(q.iter()).any(|v| !v.is_finite()) {
        return Err(SignError::NonFinite);
    }
    let mut ak = a.clone();
    let mut qk = q.clone();
    let mut scale = true;
    for step in 0..MAX_STEPS {
        let (inv, c) = inverse_and_scale(&ak, scale)?;
        let next_q = (&qk * c + &inv * &qk * inv.transpose() / c) * 0.5;
        let next_a = (&ak * c + &inv / c) * 0.5;
        // A_k → −I: its distance from −I measures convergence.
        let n = a.nrows();
        let err = one_norm(&(&next_a + DMatrix::<f64>::identity(n, n)));
        ak = next_a;
        qk = next_q;
        if err <= TOL.sqrt() {
            scale = false;
        }
        if err <= TOL * 10.0 || (step > 3 && err <= TOL.sqrt() * 1e-4) {
            let x = qk * 0.5;
            return Ok((&x + x.transpose()) * 0.5);
        }
    }
    Err(SignError::NoConvergence {
        iterations: MAX_STEPS,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_of_a_diagonalizable_matrix_has_the_signs_of_its_eigenvalues() {
        // M = V diag(−3, 2, −1e-3, 1e4) V⁻¹.
        let v = DMatrix::from_row_slice(
            4,
            4,
            &[1., 2., 0., 1., 0., 1., 1., 0., 1., 0., 1., 1., 0., 1., 0., 2.],
        );
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[-3.0, 2.0, -1e-3, 1e4]));
        let vi = v.clone().try_inverse().unwrap();
        let m = &v * d * &vi;
        let s = sign(&m).unwrap();
        let expected =
            &v * DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[-1.0, 1.0, -1.0, 1.0])) * &vi;
        assert!((&s - &expected).norm() < 1e-9, "{s}");
        assert!((&s * &s - DMatrix::identity(4, 4)).norm() < 1e-9);
    }

    #[test]
    fn an_eigenvalue_on_the_imaginary_axis_is_an_error() {
        let m = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]); // ±j
        assert!(sign(&m).is_err());
    }

    #[test]
    fn lyapunov_matches_the_scalar_closed_form_and_the_residual_vanishes() {
        let x = lyapunov(
            &DMatrix::from_element(1, 1, -2.0),
            &DMatrix::from_element(1, 1, 3.0),
        )
        .unwrap();
        assert!((x[(0, 0)] - 0.75).abs() < 1e-14);
        let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.0, 0.0, -3.0, 1.0, 0.0, 0.0, -1e-3]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 1.0, 1.0]);
        let q = &b * b.transpose();
        let x = lyapunov(&a, &q).unwrap();
        let res = &a * &x + &x * a.transpose() + &q;
        assert!(res.norm() < 1e-9 * x.norm(), "residual {}", res.norm());
    }
}
