//! Real polynomials in descending powers: evaluation and roots.
//!
//! Roots come from the eigenvalues of the balanced companion matrix (nalgebra's real Schur form), each
//! polished by Newton's method on the original coefficients, then made exactly real or exactly
//! conjugate-paired. Polishing matters for K_r: the slow pole −9.93e-4 rad/s is 6 orders of magnitude smaller
//! than the companion matrix's norm, so the raw eigenvalue carries an absolute error of ~1e-13 (relative
//! ~1e-10); Newton brings it to full precision. Startup-time code: allocates.

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

/// Why the roots of a polynomial could not be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RootsError {
    /// The real Schur decomposition of the companion matrix did not converge.
    #[error("eigenvalue iteration of the companion matrix did not converge")]
    NoConvergence,
    /// A complex root was found without its conjugate partner (should not happen for real coefficients).
    #[error("complex root without a conjugate partner")]
    UnpairedComplexRoot,
}

/// Evaluates `p(x)` (coefficients in descending powers) by Horner's rule.
pub(crate) fn eval(coeffs: &[f64], x: Complex64) -> Complex64 {
    coeffs
        .iter()
        .fold(Complex64::new(0.0, 0.0), |acc, &c| acc * x + c)
}

/// Evaluates `p(x)` and `p'(x)` together (Horner).
fn eval_with_derivative(coeffs: &[f64], x: Complex64) -> (Complex64, Complex64) {
    let zero = Complex64::new(0.0, 0.0);
    coeffs
        .iter()
        .fold((zero, zero), |(p, dp), &c| (p * x + c, dp * x + p))
}

/// Relative tolerance below which a root's imaginary part is treated as rounding noise.
const REAL_ROOT_REL_TOL: f64 = 1e-9;

/// All roots of `coeffs` (descending powers, `coeffs[0] != 0`), real ones with an exactly zero imaginary part
/// and complex ones as exact conjugate pairs (positive imaginary part first).
///
/// # Errors
/// [`RootsError`] if the eigenvalue iteration fails.
pub(crate) fn roots(coeffs: &[f64]) -> Result<Vec<Complex64>, RootsError> {
    let Some((&lead, rest)) = coeffs.split_first() else {
        return Ok(Vec::new());
    };
    // Exact roots at zero: trailing zero coefficients (integrators, differentiators).
    let trailing_zeros = rest.iter().rev().take_while(|&&c| c == 0.0).count();
    let reduced = coeffs.get(..coeffs.len() - trailing_zeros).unwrap_or(coeffs);
    let n = reduced.len() - 1;
    let mut out = vec![Complex64::new(0.0, 0.0); trailing_zeros];
    if n == 0 {
        return Ok(out);
    }
    // Companion matrix: first row −a_k/a_0, ones on the subdiagonal.
    let mut companion = DMatrix::<f64>::from_fn(n, n, |i, j| match i {
        0 => reduced.get(j + 1).map_or(0.0, |&c| -c / lead),
        _ if j + 1 == i => 1.0,
        _ => 0.0,
    });
    nalgebra::linalg::balancing::balance_parlett_reinsch(&mut companion);
    let schur = Schur::try_new(companion, f64::EPSILON, 10_000).ok_or(RootsError::NoConvergence)?;
    let raw = schur.complex_eigenvalues();

    let mut polished: Vec<Complex64> = raw.iter().map(|&r| polish(reduced, r)).collect();
    let mut reals = Vec::new();
    let mut complex = Vec::new();
    for r in polished.drain(..) {
        if r.im.abs() <= REAL_ROOT_REL_TOL * r.norm() {
            reals.push(polish(reduced, Complex64::new(r.re, 0.0)).re);
        } else {
            complex.push(r);
        }
    }
    out.extend(reals.into_iter().map(|r| Complex64::new(r, 0.0)));
    // Pair each upper-half-plane root with the nearest lower-half-plane one.
    let (mut upper, mut lower): (Vec<_>, Vec<_>) = complex.into_iter().partition(|r| r.im > 0.0);
    if upper.len() != lower.len() {
        return Err(RootsError::UnpairedComplexRoot);
    }
    for u in upper.drain(..) {
        let (idx, _) = lower
            .iter()
            .enumerate()
            .map(|(i, l)| (i, (u - l.conj()).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .ok_or(RootsError::UnpairedComplexRoot)?;
        let l = lower.swap_remove(idx);
        let re = 0.5 * (u.re + l.re);
        let im = 0.5 * (u.im - l.im);
        out.push(Complex64::new(re, im));
        out.push(Complex64::new(re, -im));
    }
    Ok(out)
}

/// Newton's method on the original coefficients, accepting a step only while it reduces |p|.
fn polish(coeffs: &[f64], mut x: Complex64) -> Complex64 {
    let (mut p, _) = eval_with_derivative(coeffs, x);
    for _ in 0..50 {
        let (_, dp) = eval_with_derivative(coeffs, x);
        if dp.norm() == 0.0 || p.norm() == 0.0 {
            break;
        }
        let next = x - p / dp;
        let (p_next, _) = eval_with_derivative(coeffs, next);
        if p_next.norm().is_nan() || p_next.norm() >= p.norm() {
            break;
        }
        x = next;
        p = p_next;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted_by_re(mut v: Vec<Complex64>) -> Vec<Complex64> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    #[test]
    fn roots_of_known_real_polynomial() {
        // (x - 1)(x + 2)(x - 3e-4) = x^3 + (1 - 3e-4) x^2 + (-2 - 3e-4 * 1 + ... ) expanded numerically
        let r = [1.0, -2.0, 3e-4];
        let c = [
            1.0,
            -(r[0] + r[1] + r[2]),
            r[0] * r[1] + r[0] * r[2] + r[1] * r[2],
            -(r[0] * r[1] * r[2]),
        ];
        let got = sorted_by_re(roots(&c).unwrap());
        let want = [-2.0, 3e-4, 1.0];
        for (g, w) in got.iter().zip(want) {
            assert_eq!(g.im, 0.0);
            assert!((g.re - w).abs() <= 1e-14 * w.abs(), "{g} vs {w}");
        }
    }

    #[test]
    fn complex_roots_come_as_exact_conjugates() {
        // x^2 + 2x + 5 = (x + 1 - 2j)(x + 1 + 2j)
        let got = roots(&[1.0, 2.0, 5.0]).unwrap();
        assert_eq!(got.len(), 2);
        assert_eq!(got[0], got[1].conj());
        assert!((got[0] - Complex64::new(-1.0, 2.0)).norm() < 1e-14);
    }

    #[test]
    fn trailing_zero_coefficients_give_exact_zero_roots() {
        let got = sorted_by_re(roots(&[1.0, 3.0, 0.0]).unwrap());
        assert_eq!(got, vec![Complex64::new(-3.0, 0.0), Complex64::new(0.0, 0.0)]);
    }

    #[test]
    fn constant_polynomial_has_no_roots() {
        assert!(roots(&[4.0]).unwrap().is_empty());
    }
}
