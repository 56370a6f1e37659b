//! Real polynomials in descending powers: evaluation and roots.
//!
//! Roots come from the eigenvalues of the balanced companion matrix (nalgebra's real Schur form), each
//! polished by Newton's method on the original coefficients, then made exactly real or exactly
//! conjugate-paired. Polishing matters for K_r: the slow pole −9.93e-4 rad/s is 6 orders of magnitude smaller
//! than the companion matrix's norm, so the raw eigenvalue carries an absolute error of ~1e-13 (relative
//! ~1e-10); Newton brings it to full precision. Startup-time code: allocates.
//!
//! Every loop here is bounded. nalgebra 0.35's Parlett–Reinsch balancing loops forever once a row or column
//! norm overflows to infinity (it halves `inf` until it is small), which a coefficient ratio of about 1e154
//! or more does (`denominator = [1.0, 1e200, …]` hung `rtd --check-config`, issue 14). [`roots`] therefore
//! refuses a polynomial whose coefficients, divided by the leading one, exceed [`MAX_COEFFICIENT_RATIO`]
//! ([`check_dynamic_range`]) before it builds the companion matrix; below that bound every squared norm the
//! balancing forms is finite, and the Schur iteration is capped at 10 000 steps.

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

/// Why the roots of a polynomial could not be computed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RootsError {
    /// The real Schur decomposition of the companion matrix did not converge.
    #[error("eigenvalue iteration of the companion matrix did not converge")]
    NoConvergence,
    /// A complex root was found without its conjugate partner (should not happen for real coefficients).
    #[error("complex root without a conjugate partner")]
    UnpairedComplexRoot,
    /// A coefficient divided by the leading one is beyond [`MAX_COEFFICIENT_RATIO`] in magnitude.
    #[error(
        "coefficient {index} is {ratio:e} times the leading one, beyond the {MAX_COEFFICIENT_RATIO:e} the root \
         finder accepts"
    )]
    DynamicRange {
        /// Index in descending powers (0 = highest power).
        index: usize,
        /// `|c[index] / c[0]|`.
        ratio: f64,
    },
}

/// The largest `|c_k / c_0|` a polynomial may have. Past about 1e154 the balancing's squared norms overflow;
/// 1e100 keeps a wide margin and is still far beyond any controller (an 8th-order denominator with every
/// pole at 1e6 rad/s has ratios up to 7e49).
pub const MAX_COEFFICIENT_RATIO: f64 = 1e100;

/// Whether every coefficient of `coeffs`, divided by the first, is finite and at most
/// [`MAX_COEFFICIENT_RATIO`] in magnitude. Constant-time per coefficient; allocates nothing.
///
/// # Errors
/// [`RootsError::DynamicRange`] naming the first coefficient out of range (a zero or non-finite leading
/// coefficient makes every non-zero ratio out of range).
pub fn check_dynamic_range(coeffs: &[f64]) -> Result<(), RootsError> {
    let Some(&lead) = coeffs.first() else {
        return Ok(());
    };
    for (index, &c) in coeffs.iter().enumerate().skip(1) {
        if c == 0.0 {
            continue;
        }
        let ratio = (c / lead).abs();
        if !ratio.is_finite() || ratio > MAX_COEFFICIENT_RATIO {
            return Err(RootsError::DynamicRange { index, ratio });
        }
    }
    Ok(())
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
/// [`RootsError`] if the coefficients span too wide a range ([`check_dynamic_range`]) or the eigenvalue
/// iteration fails.
pub(crate) fn roots(coeffs: &[f64]) -> Result<Vec<Complex64>, RootsError> {
    let Some((&lead, rest)) = coeffs.split_first() else {
        return Ok(Vec::new());
    };
    check_dynamic_range(coeffs)?;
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

/// The monic polynomial with the given roots (descending powers; complex roots in conjugate pairs, so the
/// imaginary parts cancel and are dropped).
pub(crate) fn from_roots(roots: &[Complex64]) -> Vec<f64> {
    let mut c = vec![Complex64::new(1.0, 0.0)];
    for r in roots {
        let mut next = c.clone();
        next.push(Complex64::new(0.0, 0.0));
        for (k, v) in c.iter().enumerate() {
            if let Some(slot) = next.get_mut(k + 1) {
                *slot -= r * v;
            }
        }
        c = next;
    }
    c.iter().map(|v| v.re).collect()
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
    use std::sync::mpsc;
    use std::time::Duration;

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

    /// `roots` on another thread, with a generous bound that only a hang exceeds (not a speed target).
    fn roots_within_bound(coeffs: &'static [f64]) -> Result<Vec<Complex64>, RootsError> {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || tx.send(roots(coeffs)));
        rx.recv_timeout(Duration::from_secs(30))
            .unwrap_or_else(|_| panic!("roots({coeffs:?}) did not return within 30 s: a hang"))
    }

    #[test]
    fn a_coefficient_ratio_that_overflows_the_balancing_is_refused_not_a_hang() {
        // Issue 14, defect 4: both hung nalgebra's balancing (an infinite squared norm halved forever).
        for (coeffs, index) in [
            (&[1.0, 1e200, 2430.0, 2.414][..], 1),
            (&[1e-200, 61.22, 2430.0, 2.414][..], 1),
            (&[1.0, 61.22, 2430.0, 1e300][..], 3),
        ] {
            match roots_within_bound(coeffs) {
                Err(RootsError::DynamicRange { index: i, ratio }) => {
                    assert_eq!(i, index, "{coeffs:?}");
                    assert!(ratio > MAX_COEFFICIENT_RATIO, "{coeffs:?}: {ratio}");
                }
                other => panic!("{coeffs:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn ratios_up_to_the_bound_still_terminate() {
        // Just inside the bound the squared norms stay finite: the balancing and the Schur iteration end,
        // with roots or with NoConvergence, never a hang.
        for coeffs in [
            &[1.0, 1e100, 1.0][..],
            &[1e-40, 1e50, 1.0, 1.0][..],
            &[1.0, 0.0, 0.0, 1e100][..],
        ] {
            match roots_within_bound(coeffs) {
                Ok(r) => assert_eq!(r.len(), coeffs.len() - 1, "{coeffs:?}"),
                Err(e) => assert_eq!(e, RootsError::NoConvergence, "{coeffs:?}"),
            }
        }
        assert_eq!(check_dynamic_range(&[1.0, -1e100, 0.0]), Ok(()));
        assert!(
            check_dynamic_range(&[0.0, 1.0]).is_err(),
            "a zero lead makes every ratio infinite"
        );
    }
}
