//! A stiff, adaptive implicit integrator: TR-BDF2 with an embedded error estimate.
//!
//! Why it exists: the compensator of the paper (Eqs. 5–6) has a fast, lightly damped mode
//! (−1300 ± 9098j rad/s) and is driven over a 1250 s dive, a stiffness ratio of about 10⁷.
//! An explicit method would need ~10⁷ steps; an L-stable implicit method with step-size control
//! resolves the transient with small steps and then strides through the quasi-static ramp.
//!
//! Method: TR-BDF2 written as the three-stage ESDIRK of Hosea & Shampine (1996, "Analysis and
//! implementation of TR-BDF2", Appl. Numer. Math. 20), γ = 2 − √2:
//!
//! ```text
//! c = [0, γ, 1]      A = [[0, 0, 0], [d, d, 0], [w, w, d]]    b = [w, w, d]     (order 2, L-stable, stiffly accurate)
//! d = γ/2, w = √2/4  b̂ = [(1 − w)/3, (3w + 1)/3, d/3]                         (order 3, for the error estimate)
//! ```
//!
//! The local error estimate `h Σ (b̂ᵢ − bᵢ) Kᵢ` is filtered through `(I − h d J)⁻¹` (as in
//! MATLAB's `ode23tb`) so it stays bounded on stiff components. Each implicit stage is solved by
//! Newton's method with the system's Jacobian; for a linear system one iteration is exact.
//!
//! What it deliberately does not do: dense output, events, or DAEs.

use nalgebra::{DMatrix, DVector};

/// A system `ẏ = f(t, y)` with its Jacobian `∂f/∂y`.
pub trait StiffSystem {
    /// The right-hand side `f(t, y)`.
    fn rhs(&self, t: f64, y: &DVector<f64>) -> DVector<f64>;
    /// The Jacobian `∂f/∂y` at `(t, y)`.
    fn jacobian(&self, t: f64, y: &DVector<f64>) -> DMatrix<f64>;
}

/// Step-size control settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Tolerance {
    /// Relative tolerance (dimensionless), e.g. 1e-6.
    pub rtol: f64,
    /// Absolute tolerance per component, in the component's unit.
    pub atol: DVector<f64>,
    /// Largest step allowed (s); also bounds the spacing of the recorded trajectory.
    pub max_step: f64,
    /// First trial step (s).
    pub initial_step: f64,
}

/// Counters of one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps (error too large or Newton did not converge).
    pub rejected: u64,
    /// LU factorizations of the iteration matrix.
    pub factorizations: u64,
}

/// Why an integration stopped early.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IntegrateError {
    /// The step size fell below the floor at time `t` (s).
    #[error("step size underflow at t = {t} s (h = {h} s)")]
    StepUnderflow {
        /// Time reached (s).
        t: f64,
        /// The step size that was too small (s).
        h: f64,
    },
    /// The iteration matrix `I − h d J` is singular at time `t` (s).
    #[error("singular iteration matrix at t = {t} s")]
    Singular {
        /// Time reached (s).
        t: f64,
    },
    /// The step budget ran out at time `t` (s).
    #[error("more than {max_steps} steps needed (stopped at t = {t} s)")]
    TooManySteps {
        /// Time reached (s).
        t: f64,
        /// The budget.
        max_steps: u64,
    },
    /// Invalid settings (non-positive tolerances or steps, `t_end <= t0`).
    #[error("invalid integrator settings")]
    InvalidSettings,
}

/// One recorded point of a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// State at `t`.
    pub y: DVector<f64>,
}

/// The result of [`integrate`].
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Every accepted step, starting with the initial condition.
    pub samples: Vec<Sample>,
    /// Step counters.
    pub stats: Stats,
}

const GAMMA: f64 = 2.0 - std::f64::consts::SQRT_2;
const D: f64 = GAMMA / 2.0;
const W: f64 = std::f64::consts::SQRT_2 / 4.0;
const MAX_STEPS: u64 = 10_000_000;
const MAX_NEWTON: usize = 8;

/// Integrates `sys` from `(t0, y0)` to `t_end` with TR-BDF2 and error control.
///
/// # Errors
/// [`IntegrateError`] when the settings are invalid, the step size underflows, the iteration
/// matrix is singular, or more than 10⁷ steps are needed.
pub fn integrate<S: StiffSystem>(
    sys: &S,
    t0: f64,
    y0: DVector<f64>,
    t_end: f64,
    tol: &Tolerance,
) -> Result<Trajectory, IntegrateError> {
    let n = y0.len();
    let valid = tol.rtol > 0.0
        && tol.atol.len() == n
        && tol.atol.iter().all(|a| *a > 0.0)
        && tol.max_step > 0.0
        && tol.initial_step > 0.0
        && t_end > t0;
    if !valid {
        return Err(IntegrateError::InvalidSettings);
    }
    let mut stats = Stats::default();
    let mut samples = vec![Sample { t: t0, y: y0.clone() }];
    let mut t = t0;
    let mut y = y0;
    let mut h = tol.initial_step.min(tol.max_step);
    let h_floor = 1e-14 * (t_end - t0).abs().max(1.0);
    let err_weight = |y_old: &DVector<f64>, y_new: &DVector<f64>, e: &DVector<f64>| {
        let mut sum = 0.0;
        for i in 0..n {
            let scale = tol.atol[i] + tol.rtol * y_old[i].abs().max(y_new[i].abs());
            sum += (e[i] / scale).powi(2);
        }
        (sum / n as f64).sqrt()
    };
    while t < t_end {
        if stats.accepted + stats.rejected >= MAX_STEPS {
            return Err(IntegrateError::TooManySteps {
                t,
                max_steps: MAX_STEPS,
            });
        }
        let last = t + h >= t_end;
        if last {
            h = t_end - t;
        }
        if h < h_floor {
            return Err(IntegrateError::StepUnderflow { t, h });
        }
        let jac = sys.jacobian(t, &y);
        let iter = DMatrix::<f64>::identity(n, n) - jac * (h * D);
        let lu = iter.lu();
        stats.factorizations += 1;
        if !lu.is_invertible() {
            return Err(IntegrateError::Singular { t });
        }
        let k1 = sys.rhs(t, &y);
        // Stage 2 (trapezoidal rule to t + γh): Y2 = y + h d (K1 + K2).
        let base2 = &y + &k1 * (h * D);
        let stage2 = newton(sys, &lu, t + GAMMA * h, base2, &y + &k1 * (h * GAMMA), h);
        // Stage 3 (BDF2 to t + h): Y3 = y + h (w K1 + w K2 + d K3).
        let step = stage2.and_then(|(_y2, k2)| {
            let base3 = &y + (&k1 + &k2) * (h * W);
            let guess = &y + (&k1 + &k2) * (h * 0.5);
            newton(sys, &lu, t + h, base3, guess, h).map(|(y3, k3)| (y3, k2, k3))
        });
        let Some((y_new, k2, k3)) = step else {
            stats.rejected += 1;
            h *= 0.25;
            continue;
        };
        let raw = (&k1 * ((1.0 - W) / 3.0 - W) + &k2 * ((3.0 * W + 1.0) / 3.0 - W) + &k3 * (D / 3.0 - D)) * h;
        let filtered = lu.solve(&raw).unwrap_or(raw);
        let err = err_weight(&y, &y_new, &filtered);
        // Order-3 estimator for an order-2 method: exponent 1/3.
        let factor = if err == 0.0 {
            5.0
        } else {
            (0.9 * err.powf(-1.0 / 3.0)).clamp(0.2, 5.0)
        };
        if err <= 1.0 {
            t = if last { t_end } else { t + h };
            y = y_new;
            stats.accepted += 1;
            samples.push(Sample { t, y: y.clone() });
            h = (h * factor).min(tol.max_step);
        } else {
            stats.rejected += 1;
            h *= factor.min(0.9);
        }
    }
    Ok(Trajectory { samples, stats })
}

/// Solves `Y = base + h d f(t, Y)` by a simplified Newton iteration with the factored
/// `I − h d J`; returns `(Y, f(t, Y))`, or `None` when it does not converge.
fn newton<S: StiffSystem>(
    sys: &S,
    lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
    t: f64,
    base: DVector<f64>,
    guess: DVector<f64>,
    h: f64,
) -> Option<(DVector<f64>, DVector<f64>)> {
    let mut y = guess;
    for _ in 0..MAX_NEWTON {
        let f = sys.rhs(t, &y);
        let residual = &base + f * (h * D) - &y;
        let delta = lu.solve(&residual)?;
        y += &delta;
        let size = delta.norm();
        if size <= 1e-12 * y.norm().max(1e-300) || size == 0.0 {
            let f = sys.rhs(t, &y);
            return Some((y, f));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    fn dv(v: Vector2<f64>) -> DVector<f64> {
        DVector::from_column_slice(v.as_slice())
    }

    /// A stiff linear test problem with a known solution: ẏ = A y, eigenvalues −1 and −1e5.
    struct Linear(Matrix2<f64>);
    impl StiffSystem for Linear {
        fn rhs(&self, _t: f64, y: &DVector<f64>) -> DVector<f64> {
            dv(self.0 * Vector2::new(y[0], y[1]))
        }
        fn jacobian(&self, _t: f64, _y: &DVector<f64>) -> DMatrix<f64> {
            DMatrix::from_column_slice(2, 2, self.0.as_slice())
        }
    }

    fn tol(rtol: f64) -> Tolerance {
        Tolerance {
            rtol,
            atol: DVector::from_element(2, rtol * 1e-3),
            max_step: 1.0,
            initial_step: 1e-6,
        }
    }

    #[test]
    fn stiff_linear_system_matches_matrix_exponential() {
        let a = Matrix2::new(-1.0, 0.0, 1e5, -1e5);
        let y0 = Vector2::new(1.0, 0.0);
        let traj = integrate(&Linear(a), 0.0, dv(y0), 10.0, &tol(1e-7)).unwrap();
        let exact = (a * 10.0).exp() * y0;
        let last = traj.samples.last().unwrap();
        assert_eq!(last.t, 10.0);
        // Global error relative to the initial state (|y0| = 1), which has decayed by e^-10.
        assert!((&last.y - dv(exact)).norm() < 1e-7, "{} vs {}", last.y, exact);
        // Stiffness ratio 1e5 over 10 s: an explicit method would need ~5e5 steps.
        assert!(traj.stats.accepted < 5_000, "{:?}", traj.stats);
    }

    #[test]
    fn error_shrinks_with_tolerance() {
        let a = Matrix2::new(0.0, 1.0, -100.0, -2.0);
        let y0 = Vector2::new(1.0, 0.0);
        let exact = (a * 3.0).exp() * y0;
        let err = |rtol| {
            let t = integrate(&Linear(a), 0.0, dv(y0), 3.0, &tol(rtol)).unwrap();
            (&t.samples.last().unwrap().y - dv(exact)).norm()
        };
        let coarse = err(1e-4);
        let fine = err(1e-8);
        assert!(fine < coarse / 100.0, "coarse {coarse}, fine {fine}");
        assert!(fine < 1e-5);
    }

    #[test]
    fn rejects_invalid_settings() {
        let a = Matrix2::identity();
        let mut t = tol(1e-6);
        t.rtol = 0.0;
        let r = integrate(&Linear(a), 0.0, dv(Vector2::new(1.0, 0.0)), 1.0, &t);
        assert_eq!(r.unwrap_err(), IntegrateError::InvalidSettings);
        let r = integrate(&Linear(a), 1.0, dv(Vector2::new(1.0, 0.0)), 1.0, &tol(1e-6));
        assert_eq!(r.unwrap_err(), IntegrateError::InvalidSettings);
    }
}
