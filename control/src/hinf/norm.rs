//! The H∞ norm of a stable continuous system, computed independently of any synthesis: a logarithmic
//! frequency sweep for a first lower bound, then the level-set iteration of Boyd & Balakrishnan (1990) and
//! Bruinsma & Steinbuch (1990): at `γ` slightly above the bound, the imaginary eigenvalues `jω` of the
//! Hamiltonian `H(γ)` are the frequencies where `σ̄(G(jω)) = γ`; the midpoints between them raise the
//! bound, and a Hamiltonian without imaginary eigenvalues proves `‖G‖∞ < γ`. Every reported value is
//! an evaluated `σ̄(G(jω))`, so the result is never above the true norm, and the last Hamiltonian puts
//! the true norm within [`REL_TOL`] above it.

use nalgebra::DMatrix;
use num_complex::Complex64;

use super::HinfError;
use crate::riccati::eigenvalues;
use crate::ss::{Domain, StateSpace};

/// Relative accuracy of [`hinf_norm`].
pub const REL_TOL: f64 = 1e-6;

/// An H∞ norm and the frequency of the peak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HinfNorm {
    /// `max_ω σ̄(G(jω))`.
    pub value: f64,
    /// Where it is reached, rad/s (`f64::INFINITY` when the peak is `σ̄(D)` at infinite frequency).
    pub frequency_rad_s: f64,
}

/// `σ̄(G(jω))`, the largest singular value of `C (jωI − A)⁻¹ B + D`.
///
/// # Errors
/// [`HinfError::Ss`] when `jω` is a pole.
pub fn sigma_max(sys: &StateSpace, omega_rad_s: f64) -> Result<f64, HinfError> {
    let n = sys.states();
    let d = sys.d().map(|v| Complex64::new(v, 0.0));
    if n == 0 {
        return Ok(d.singular_values().max());
    }
    let s = Complex64::new(0.0, omega_rad_s);
    let m = DMatrix::<Complex64>::identity(n, n) * s - sys.a().map(|v| Complex64::new(v, 0.0));
    let rhs = sys.b().map(|v| Complex64::new(v, 0.0));
    let sol = m
        .lu()
        .solve(&rhs)
        .ok_or(HinfError::Ss(crate::ss::SsError::IllPosed))?;
    let g = sys.c().map(|v| Complex64::new(v, 0.0)) * sol + d;
    Ok(g.singular_values().max())
}

/// The peak of `σ̄(G(jω))` over the given frequencies (a lower bound of the norm).
///
/// # Errors
/// As [`sigma_max`].
pub fn sweep_peak(sys: &StateSpace, omegas: &[f64]) -> Result<HinfNorm, HinfError> {
    let mut best = HinfNorm {
        value: 0.0,
        frequency_rad_s: 0.0,
    };
    for &w in omegas {
        let v = sigma_max(sys, w)?;
        if v > best.value {
            best = HinfNorm {
                value: v,
                frequency_rad_s: w,
            };
        }
    }
    Ok(best)
}

/// `n` frequencies spaced logarithmically from `lo` to `hi` rad/s.
#[must_use]
pub fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let (a, b) = (lo.log10(), hi.log10());
    (0..n)
        .map(|i| 10f64.powf(a + (b - a) * i as f64 / (n.max(2) - 1) as f64))
        .collect()
}

/// The H∞ norm of a stable continuous system.
///
/// # Errors
/// [`HinfError::Unstable`] (a pole with Re ≥ 0), [`HinfError::Plant`] for a discrete system,
/// [`HinfError::Eigenvalues`].
pub fn hinf_norm(sys: &StateSpace) -> Result<HinfNorm, HinfError> {
    if sys.domain() != Domain::Continuous {
        return Err(HinfError::Plant {
            what: "the H∞ norm here is for continuous systems",
        });
    }
    let poles = eigenvalues(sys.a()).map_err(|_| HinfError::Eigenvalues)?;
    if let Some(p) = poles.iter().find(|p| p.re >= 0.0) {
        return Err(HinfError::Unstable { re: p.re, im: p.im });
    }
    let d_norm = if sys.d().is_empty() {
        0.0
    } else {
        sys.d().clone().singular_values().max()
    };
    let mut best = HinfNorm {
        value: d_norm,
        frequency_rad_s: f64::INFINITY,
    };
    if sys.states() == 0 {
        return Ok(best);
    }
    let mags: Vec<f64> = poles.iter().map(|p| p.norm()).filter(|m| *m > 0.0).collect();
    let lo = mags.iter().copied().fold(f64::INFINITY, f64::min).min(1.0) * 1e-3;
    let hi = mags.iter().copied().fold(0.0, f64::max).max(1.0) * 1e3;
    let mut grid = log_space(lo, hi, 400);
    grid.push(0.0);
    grid.extend(poles.iter().map(|p| p.im.abs()).filter(|w| *w > 0.0));
    let peak = sweep_peak(sys, &grid)?;
    if peak.value > best.value {
        best = peak;
    }
    let (n, m, p) = (sys.states(), sys.inputs(), sys.outputs());
    let (a, b, c, d) = (sys.a(), sys.b(), sys.c(), sys.d());
    for _ in 0..50 {
        let gamma = best.value * (1.0 + 2.0 * REL_TOL);
        if gamma == 0.0 {
            break;
        }
        // H(γ) = [[A + B R⁻¹ Dᵀ C, B R⁻¹ Bᵀ], [−Cᵀ (I + D R⁻¹ Dᵀ) C, −(A + B R⁻¹ Dᵀ C)ᵀ]], R = γ² I − DᵀD.
        let r = DMatrix::identity(m, m) * (gamma * gamma) - d.transpose() * d;
        let Some(ri) = r.try_inverse() else { break };
        let ah = a + b * &ri * d.transpose() * c;
        let mut h = DMatrix::zeros(2 * n, 2 * n);
        h.view_mut((0, 0), (n, n)).copy_from(&ah);
        h.view_mut((0, n), (n, n)).copy_from(&(b * &ri * b.transpose()));
        h.view_mut((n, 0), (n, n))
            .copy_from(&(-(c.transpose() * (DMatrix::identity(p, p) + d * &ri * d.transpose()) * c)));
        h.view_mut((n, n), (n, n)).copy_from(&(-ah.transpose()));
        let scale = h.norm();
        let mut crossings: Vec<f64> = eigenvalues(&h)
            .map_err(|_| HinfError::Eigenvalues)?
            .into_iter()
            .filter(|l| l.im >= 0.0 && l.re.abs() <= 1e-9 * scale.max(1.0) + 1e-7 * l.im.abs())
            .map(|l| l.im)
            .collect();
        crossings.sort_by(f64::total_cmp);
        if crossings.is_empty() {
            break;
        }
        let mut candidates: Vec<f64> = crossings
            .windows(2)
            .filter_map(|w| Some(0.5 * (w.first()? + w.last()?)))
            .collect();
        candidates.extend(crossings.iter().copied());
        let next = sweep_peak(sys, &candidates)?;
        if next.value <= best.value * (1.0 + REL_TOL * 1e-3) {
            break;
        }
        best = next;
    }
    Ok(best)
}
