//! The systematic terms of the mechanics' intervals: what the Newey–West covariance of one fit cannot see,
//! because it holds the fit's inputs fixed. Each term refits the equation of motion with one input moved and
//! adds the change of the coefficients `δβ` as a covariance `δβ·δβᵀ`:
//!
//! - the dead time, moved by ± its standard deviation (where it falls within its period is itself estimated);
//! - the current loop's lag, moved by ± its standard deviation (fitted from the measured current);
//! - the smoothing: the fit with the window doubled. A zero-phase filter keeps a linear equation, so on exact
//!   signals the two fits agree; what differs is the smoothing's bias on the velocity and acceleration columns
//!   where the equation is not linear in the samples (the sign column, the current between samples, the
//!   velocity's `ω²T²/12`), and that difference is taken whole.
//!
//! What it does not do: terms the data cannot show (a wrong `k_t`, friction that depends on position).

use nalgebra::{DMatrix, DVector};

use super::current::{CurrentModel, MAX_TIME_S};
use super::data::Series;
use super::mechanics::{self, SMOOTHING_S};

/// One systematic term: what moved and the coefficients' change.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// What was moved.
    pub name: &'static str,
    /// The change of the coefficients (one standard deviation of the term).
    pub delta: DVector<f64>,
}

/// The terms for the fit of `beta` with `model`, whose dead time and lag have standard deviations
/// `delay_sigma_s` and `lag_sigma_s`.
///
/// # Errors
/// A refit fails (as [`mechanics::fit`]).
pub fn terms(
    series: &Series,
    model: CurrentModel,
    beta: &DVector<f64>,
    delay_sigma_s: f64,
    lag_sigma_s: f64,
) -> anyhow::Result<Vec<Term>> {
    let refit = |m: CurrentModel, window_s: f64| -> anyhow::Result<DVector<f64>> {
        Ok(mechanics::fit_smoothed(series, &m, window_s)?.fit.beta)
    };
    let symmetric = |lo: CurrentModel, hi: CurrentModel| -> anyhow::Result<DVector<f64>> {
        Ok((refit(hi, SMOOTHING_S)? - refit(lo, SMOOTHING_S)?) * 0.5)
    };
    let delay = symmetric(
        CurrentModel {
            delay_s: (model.delay_s - delay_sigma_s.min(MAX_TIME_S)).max(0.0),
            ..model
        },
        CurrentModel {
            delay_s: (model.delay_s + delay_sigma_s.min(MAX_TIME_S)).min(MAX_TIME_S),
            ..model
        },
    )?;
    // An unbounded lag (no curvature) is moved over the whole searched range.
    let lag_step = if lag_sigma_s.is_finite() {
        lag_sigma_s
    } else {
        MAX_TIME_S
    };
    let lag = symmetric(
        CurrentModel {
            lag_s: (model.lag_s - lag_step).max(0.0),
            ..model
        },
        CurrentModel {
            lag_s: (model.lag_s + lag_step).min(MAX_TIME_S),
            ..model
        },
    )?;
    let smoothing = refit(model, 2.0 * SMOOTHING_S)? - beta;
    Ok(vec![
        Term {
            name: "dead time ± σ",
            delta: delay,
        },
        Term {
            name: "lag ± σ",
            delta: lag,
        },
        Term {
            name: "smoothing window doubled",
            delta: smoothing,
        },
    ])
}

/// The covariance the terms add: `Σ δβ·δβᵀ`.
#[must_use]
pub fn covariance(terms: &[Term], p: usize) -> DMatrix<f64> {
    terms.iter().fold(DMatrix::zeros(p, p), |acc, t| {
        acc + &t.delta * t.delta.transpose()
    })
}
