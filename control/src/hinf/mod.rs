//! H∞ output-feedback synthesis: the γ-iteration on the two-Riccati (Glover–Doyle) formulas, and the
//! H∞ norm that checks what it achieved.
//!
//! - [`GeneralizedPlant`]: `P` with inputs `[w; u]` (exogenous, control) and outputs `[z; y]` (errors,
//!   measurements); [`mixsens`] builds it from a SISO plant and the mixed-sensitivity weights (the
//!   paper's W_e, W_u, W_y by default).
//! - [`synthesize`]: bisection on γ; at each γ the X∞ and Y∞ Riccati equations of Glover & Doyle (1988)
//!   for a general `D₁₁` (Zhou, Doyle & Glover, *Robust and Optimal Control*, Thm. 17.13), after scaling
//!   `D₁₂` to `[0; I]` and `D₂₁` to `[0, I]` by SVDs and shifting `D₂₂` out of the loop. Returns the
//!   central controller at the smallest feasible γ found, the closed loop, and its H∞ norm computed
//!   anew ([`norm::hinf_norm`]: a frequency sweep refined by the Hamiltonian level-set iteration of
//!   Boyd–Balakrishnan / Bruinsma–Steinbuch), never only the γ the bisection reports.
//! - [`central_controller`]: the central controller at a given γ (for D-K iteration).
//!
//! Every assumption of the formulas is checked before the iteration, and a failure names it
//! ([`HinfError`]): (A, B₂) stabilizable, (C₂, A) detectable, D₁₂ full column rank, D₂₁ full row rank,
//! and no zero of `[A − jωI, B₂; C₁, D₁₂]` or `[A − jωI, B₁; C₂, D₂₁]` on the imaginary axis.
//!
//! What it does not do: discrete-time synthesis, the free parameter Q of the controller
//! parametrization (the central controller only), order reduction ([`crate::balred`]).

mod central;
mod check;
pub mod mixsens;
pub mod norm;

use crate::riccati::RiccatiError;
use crate::ss::{Domain, SsError, StateSpace};

pub use central::central_controller;
pub use norm::{HinfNorm, hinf_norm};

/// Why a synthesis (or a norm) could not be computed. Each failed assumption has its own variant.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HinfError {
    /// The plant is discrete, or the channel counts do not fit.
    #[error("H∞: {what}")]
    Plant {
        /// What is wrong.
        what: &'static str,
    },
    /// (A, B₂) is not stabilizable: a mode with Re λ ≥ 0 that the control input cannot move.
    #[error(
        "H∞ assumption failed: (A, B2) is not stabilizable (mode {re:.4e} {im:+.4e}j is uncontrollable from u)"
    )]
    NotStabilizable {
        /// Real part of the mode.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
    /// (C₂, A) is not detectable: a mode with Re λ ≥ 0 that the measurement does not see.
    #[error(
        "H∞ assumption failed: (C2, A) is not detectable (mode {re:.4e} {im:+.4e}j is unobservable from y)"
    )]
    NotDetectable {
        /// Real part of the mode.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
    /// D₁₂ does not have full column rank (some control direction costs nothing at high frequency:
    /// weight the control with a biproper weight).
    #[error("H∞ assumption failed: D12 is not of full column rank (smallest singular value {sigma_min:.2e})")]
    D12RankDeficient {
        /// Its smallest singular value.
        sigma_min: f64,
    },
    /// D₂₁ does not have full row rank (a measurement without noise at high frequency).
    #[error("H∞ assumption failed: D21 is not of full row rank (smallest singular value {sigma_min:.2e})")]
    D21RankDeficient {
        /// Its smallest singular value.
        sigma_min: f64,
    },
    /// `[A − jωI, B₂; C₁, D₁₂]` loses column rank at ω: P₁₂ has a zero on the imaginary axis.
    #[error(
        "H∞ assumption failed: [A − jωI, B2; C1, D12] loses rank at ω = {omega_rad_s:.4e} rad/s (P12 has a zero on the imaginary axis)"
    )]
    P12AxisZero {
        /// The frequency, rad/s.
        omega_rad_s: f64,
    },
    /// `[A − jωI, B₁; C₂, D₂₁]` loses row rank at ω: P₂₁ has a zero on the imaginary axis (e.g. a plant
    /// integrator that no exogenous input drives).
    #[error(
        "H∞ assumption failed: [A − jωI, B1; C2, D21] loses rank at ω = {omega_rad_s:.4e} rad/s (P21 has a zero on the imaginary axis)"
    )]
    P21AxisZero {
        /// The frequency, rad/s.
        omega_rad_s: f64,
    },
    /// No γ up to the search limit is feasible.
    #[error("H∞: no controller achieves γ ≤ {gamma_max:.3e}; last failure: {last}")]
    Infeasible {
        /// The largest γ tried.
        gamma_max: f64,
        /// Why the largest γ failed.
        last: Infeasibility,
    },
    /// The closed loop of the computed controller is unstable or misses γ: a numerical failure.
    #[error("H∞: the computed controller fails its check ({what}: {value:.6e} against γ = {gamma:.6e})")]
    Verification {
        /// What failed.
        what: &'static str,
        /// The measured value (closed-loop norm, or the largest pole real part).
        value: f64,
        /// The γ of the controller.
        gamma: f64,
    },
    /// A state-space operation failed.
    #[error("H∞: {0}")]
    Ss(#[from] SsError),
    /// An eigenvalue or singular-value computation did not converge.
    #[error("H∞: eigenvalue iteration did not converge")]
    Eigenvalues,
    /// The system whose norm was asked is unstable (infinite norm).
    #[error("H∞ norm: the system is unstable (pole {re:.4e} {im:+.4e}j)")]
    Unstable {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
}

/// Why a given γ is not achievable.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Infeasibility {
    /// γ is not above the bound that D₁₁ sets.
    #[error("γ is not above the D11 bound {bound:.4e}")]
    D11Bound {
        /// max(σ̄[D₁₁₁₁ D₁₁₁₂], σ̄[D₁₁₁₁ᵀ D₁₁₂₁ᵀ]).
        bound: f64,
    },
    /// The X∞ Riccati equation has no stabilizing solution.
    #[error("X∞: {0}")]
    X(RiccatiError),
    /// The Y∞ Riccati equation has no stabilizing solution.
    #[error("Y∞: {0}")]
    Y(RiccatiError),
    /// X∞ is not positive semidefinite.
    #[error("X∞ is not positive semidefinite (eigenvalue {min_eig:.3e})")]
    XIndefinite {
        /// Its smallest eigenvalue.
        min_eig: f64,
    },
    /// Y∞ is not positive semidefinite.
    #[error("Y∞ is not positive semidefinite (eigenvalue {min_eig:.3e})")]
    YIndefinite {
        /// Its smallest eigenvalue.
        min_eig: f64,
    },
    /// ρ(X∞ Y∞) ≥ γ².
    #[error("spectral radius ρ(X∞Y∞) = {rho:.4e} is not below γ² = {gamma_sq:.4e}")]
    Coupling {
        /// ρ(X∞ Y∞).
        rho: f64,
        /// γ².
        gamma_sq: f64,
    },
    /// A matrix the formulas invert is singular at this γ.
    #[error("a matrix of the controller formulas is singular at this γ")]
    Singular,
}

/// A generalized plant: inputs `[w; u]`, outputs `[z; y]`, continuous time.
#[derive(Clone, Debug, PartialEq)]
pub struct GeneralizedPlant {
    sys: StateSpace,
    measurements: usize,
    controls: usize,
}

impl GeneralizedPlant {
    /// `sys` whose last `measurements` outputs are `y` and last `controls` inputs are `u`.
    ///
    /// # Errors
    /// [`HinfError::Plant`]: discrete, no exogenous input or error output, or more channels than `sys` has.
    pub fn new(sys: StateSpace, measurements: usize, controls: usize) -> Result<Self, HinfError> {
        if sys.domain() != Domain::Continuous {
            return Err(HinfError::Plant {
                what: "the generalized plant must be continuous",
            });
        }
        if measurements == 0 || controls == 0 || measurements >= sys.outputs() || controls >= sys.inputs() {
            return Err(HinfError::Plant {
                what: "need at least one exogenous input, one error output, one measurement and one control",
            });
        }
        Ok(Self {
            sys,
            measurements,
            controls,
        })
    }
    /// The whole plant `[z; y] = P [w; u]`.
    #[must_use]
    pub fn sys(&self) -> &StateSpace {
        &self.sys
    }
    /// Number of measurements `y` (the controller's inputs).
    #[must_use]
    pub fn measurements(&self) -> usize {
        self.measurements
    }
    /// Number of controls `u` (the controller's outputs).
    #[must_use]
    pub fn controls(&self) -> usize {
        self.controls
    }
    /// Number of exogenous inputs `w`.
    #[must_use]
    pub fn exogenous(&self) -> usize {
        self.sys.inputs() - self.controls
    }
    /// Number of error outputs `z`.
    #[must_use]
    pub fn errors(&self) -> usize {
        self.sys.outputs() - self.measurements
    }
}

/// Settings of the γ-iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HinfOptions {
    /// Stop when `(γ_hi − γ_lo)/γ_hi` is below this. Default 1e-4.
    pub gamma_rel_tol: f64,
    /// Give up above this γ. Default 1e8.
    pub gamma_max: f64,
}

impl Default for HinfOptions {
    fn default() -> Self {
        Self {
            gamma_rel_tol: 1e-4,
            gamma_max: 1e8,
        }
    }
}

/// The result of [`synthesize`].
#[derive(Clone, Debug, PartialEq)]
pub struct HinfSynthesis {
    /// The central controller `u = K y` at [`HinfSynthesis::gamma`] (order = the plant's).
    pub controller: StateSpace,
    /// The smallest γ found feasible (the controller's bound).
    pub gamma: f64,
    /// The largest γ found infeasible (the optimum lies in `(gamma_infeasible, gamma]`).
    pub gamma_infeasible: f64,
    /// The closed loop `F_l(P, K)` from `w` to `z`.
    pub closed_loop: StateSpace,
    /// Its H∞ norm, computed from the closed loop (≤ γ).
    pub achieved: HinfNorm,
    /// Bisection steps taken.
    pub iterations: usize,
}

/// The γ-iteration: the central H∞ controller at the smallest feasible γ (within
/// [`HinfOptions::gamma_rel_tol`]), its closed loop and the closed loop's norm, checked.
///
/// # Errors
/// A failed assumption (its own [`HinfError`] variant), [`HinfError::Infeasible`], or
/// [`HinfError::Verification`] when the closed loop is unstable or its norm exceeds γ.
pub fn synthesize(plant: &GeneralizedPlant, options: &HinfOptions) -> Result<HinfSynthesis, HinfError> {
    let scaled = check::checked_and_scaled(plant)?;
    let mut lo = scaled.d11_bound();
    let mut hi = (2.0 * lo).max(1.0);
    let mut iterations = 0;
    let mut best = loop {
        iterations += 1;
        match scaled.controller(hi) {
            Ok(k) => break k,
            Err(why) if hi >= options.gamma_max => {
                return Err(HinfError::Infeasible {
                    gamma_max: hi,
                    last: why,
                });
            }
            Err(_) => {
                lo = hi;
                hi = (hi * 4.0).min(options.gamma_max);
            }
        }
    };
    while (hi - lo) > options.gamma_rel_tol * hi {
        iterations += 1;
        // Geometric mean while the bracket spans decades, arithmetic once it is narrow.
        let mid = if lo > 0.0 && hi / lo > 4.0 {
            (hi * lo).sqrt()
        } else {
            0.5 * (hi + lo)
        };
        match scaled.controller(mid) {
            Ok(k) => {
                best = k;
                hi = mid;
            }
            Err(_) => lo = mid,
        }
    }
    let closed_loop = plant.sys.lower_lft(&best)?;
    let worst = crate::riccati::eigenvalues(closed_loop.a())
        .map_err(|_| HinfError::Eigenvalues)?
        .into_iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if worst >= 0.0 {
        return Err(HinfError::Verification {
            what: "closed-loop pole real part",
            value: worst,
            gamma: hi,
        });
    }
    let achieved = hinf_norm(&closed_loop)?;
    if achieved.value > hi * (1.0 + 1e-6) {
        return Err(HinfError::Verification {
            what: "closed-loop H∞ norm",
            value: achieved.value,
            gamma: hi,
        });
    }
    Ok(HinfSynthesis {
        controller: best,
        gamma: hi,
        gamma_infeasible: lo,
        closed_loop,
        achieved,
        iterations,
    })
}

#[cfg(test)]
mod tests;
