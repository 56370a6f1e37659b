//! The systematic terms of the mechanics' intervals: what the Newey–West covariance of one fit cannot see,
//! because it holds the fit's inputs fixed. Each term refits the equation of motion with one input moved and
//! adds the change of the coefficients `δβ` as a covariance `δβ·δβᵀ`:
//!
//! - the dead time, moved by ± its standard deviation (where it falls within its period is itself estimated);
//! - the current loop's lag, moved by ± its standard deviation (fitted from the measured current);
//! - the dead time from the measured current instead of the mechanics' residual, when the current can place it
//!   (a lag; two estimators of one quantity, their difference taken whole);
//! - the smoothing: the fit with the window doubled. A zero-phase filter keeps a linear equation, so on exact
//!   signals the two fits agree; what differs is the smoothing's bias on the velocity and acceleration columns
//!   where the equation is not linear in the samples (the sign column, the current between samples, the
//!   velocity's `ω²T²/12`), and that difference is taken whole.
//!
//! What it does not do: terms the data cannot show (a wrong `k_t`, friction that depends on position).

use nalgebra::{DMatrix, DVector};

use super::current::{CurrentModel, MAX_TIME_S};
use super::data::{Run, Series};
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
/// `delay_sigma_s` and `lag_sigma_s`; `from_current` is the current loop fitted to the measured current when
/// it places the dead time itself (a lag was found).
///
/// # Errors
/// A refit fails (as [`mechanics::fit`]).
pub fn terms(
    series: &Series,
    model: CurrentModel,
    from_current: Option<CurrentModel>,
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

    let mut terms = vec![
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
    ];
    if let Some(m) = from_current {
        terms.push(Term {
            name: "dead time from the measured current",
            delta: refit(m, SMOOTHING_S)? - beta,
        });
    }
    Ok(terms)
}

/// The covariance the terms add: `Σ δβ·δβᵀ`.
#[must_use]
pub fn covariance(terms: &[Term], p: usize) -> DMatrix<f64> {
    terms.iter().fold(DMatrix::zeros(p, p), |acc, t| {
        acc + &t.delta * t.delta.transpose()
    })
}

/// The series cut into its first and second halves (each run at its middle).
#[must_use]
pub fn halves(series: &Series) -> [Series; 2] {
    let cut = |first: bool| Series {
        runs: series
            .runs
            .iter()
            .map(|r| {
                let m = r.len() / 2;
                let pick = |v: &Vec<f64>| if first { v[..m].to_vec() } else { v[m..].to_vec() };
                Run {
                    t_s: pick(&r.t_s),
                    position_rad: pick(&r.position_rad),
                    iq_command_a: pick(&r.iq_command_a),
                    iq_measured_a: pick(&r.iq_measured_a),
                }
            })
            .collect(),
        ..series.clone()
    };
    [cut(true), cut(false)]
}

/// The dead time's standard deviation from its placement in each half of the record: `|d₁ − d₂|/2` (two
/// halves' estimates differ by `2σ` of the whole's in the mean square), which holds what the residual's
/// curvature does not: a placement that moves with the data.
///
/// # Errors
/// A half is too short to fit (as [`mechanics::fit`]).
pub fn delay_sigma_from_halves(series: &Series, model: CurrentModel) -> anyhow::Result<f64> {
    let [a, b] = halves(series);
    let (ma, _, _) = mechanics::fit_placing_delay(&a, model)?;
    let (mb, _, _) = mechanics::fit_placing_delay(&b, model)?;
    Ok(0.5 * (ma.delay_s - mb.delay_s).abs())
}
