//! From the fits to the parameters: `J`, the viscous coefficients, friction and the current loop, each with its
//! 95 % interval (the delta method on the Newey–West covariance of the least squares plus the systematic terms
//! of [`super::systematic`]: the dead time, the lag and the smoothing).
//!
//! What it does not do: any fitting (that is [`super::current`] and [`super::mechanics`]).

use nalgebra::DVector;
use rtd_model::JointParams;

use super::current::{self, CurrentFit, CurrentModel};
use super::data::Series;
use super::mechanics::{self, MechanicsFit};
use super::snippet::{Estimate, Identified, Snippet};
use super::systematic::{self, Term};

/// What the data cannot tell and the caller gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Given {
    /// `k_t`, N·m/A (the motor's datasheet).
    pub torque_constant_nm_per_a: f64,
    /// `k_b`, N·m·s/rad (the motor's own damping, e.g. identified at the surface): `K_d = total − k_b·I`.
    pub viscous_damping_nms_per_rad: f64,
}

impl Default for Given {
    /// The paper's k_t and k_b.
    fn default() -> Self {
        let p = JointParams::paper_nominal();
        Self {
            torque_constant_nm_per_a: p.torque_constant_nm_per_a,
            viscous_damping_nms_per_rad: p.viscous_damping_nms_per_rad,
        }
    }
}

/// The whole identification of one series.
#[derive(Clone, Debug, PartialEq)]
pub struct Identification {
    /// The snippet (joint, current loop, intervals).
    pub snippet: Snippet,
    /// The current loop's fit.
    pub current: CurrentFit,
    /// The mechanics' fit (for the plot).
    pub mechanics: MechanicsFit,
    /// The systematic terms in the intervals.
    pub systematic: Vec<Term>,
}

/// At most this many samples go into the current loop's grid search (it is cheap per sample, but a grid).
pub const CURRENT_FIT_SAMPLES: usize = 20_000;

/// Identifies `series` (see [`crate::identify`]).
///
/// # Errors
/// The fits fail (too few samples, no motion, a constant current).
pub fn identify(series: &Series, given: Given) -> anyhow::Result<Identification> {
    let current = current::fit(&series.runs, series.period_s, CURRENT_FIT_SAMPLES)?;
    let (model, mech, curvature_sigma) = mechanics::fit_placing_delay(series, current.model)?;
    // The larger of the two estimates of the dead time's spread: the residual's curvature and the halves'.
    let delay_sigma = curvature_sigma.max(systematic::delay_sigma_from_halves(series, model)?);
    // With a lag the sampled current resolves the dead time within its period: a second placement. Without
    // one it only tells the period (its delay is that period's start), so it is no estimate to compare.
    let from_current = (current.model.lag_s > 0.0).then_some(current.model);
    let current = CurrentFit { model, ..current };
    let b = &mech.fit.beta;
    let systematic = systematic::terms(series, model, from_current, b, delay_sigma, current.lag_sigma_s)?;
    let cov = &(&mech.fit.cov + systematic::covariance(&systematic, b.len()));
    let kt = given.torque_constant_nm_per_a;
    let gear = series.gear_ratio;
    // β = [β_v, β_u, β_s, β_1]: θ̈ = β_v θ̇ + β_u i + β_s sign + β_1, so a = −β_v, b = β_u, torque/JI = −β.
    let est = |value: f64, grad: [f64; 4]| {
        let g = DVector::from_row_slice(&grad);
        Estimate::normal(value, (g.transpose() * cov * &g)[(0, 0)].max(0.0).sqrt())
    };
    let (bv, bu, bs, b1) = (b[0], b[1], b[2], b[3]);
    let inertia = est(kt / (gear * bu), [0.0, -kt / (gear * bu * bu), 0.0, 0.0]);
    let total = est(-bv * kt / bu, [-kt / bu, bv * kt / (bu * bu), 0.0, 0.0]);
    let kb_i = given.viscous_damping_nms_per_rad * gear;
    let oil = Estimate {
        value: total.value - kb_i,
        low: total.low - kb_i,
        high: total.high - kb_i,
    };
    let coulomb = est(-bs * kt / bu, [0.0, bs * kt / (bu * bu), -kt / bu, 0.0]);
    let offset = est(-b1 * kt / bu, [0.0, b1 * kt / (bu * bu), 0.0, -kt / bu]);
    let a = est(-bv, [-1.0, 0.0, 0.0, 0.0]);
    let bb = est(bu, [0.0, 1.0, 0.0, 0.0]);
    let n = mech.t_s.len();
    let identified = Identified {
        interval:
            "95 %: value ± 1.96 σ; σ from the Newey-West covariance of the least squares plus the refits with \
             the dead time and the lag moved by ± σ, the smoothing window doubled and the dead time from the \
             measured current (delta method); the dead time's σ the larger of its residual's curvature and its \
             placements in the record's halves, the lag's from the curvature of the current's residual"
                .into(),
        inertia_kgm2: inertia,
        viscous_total_nms_per_rad: total,
        oil_damping_nms_per_rad: oil,
        coulomb_nm: coulomb,
        offset_nm: offset,
        a_per_s: a,
        b_rad_s2_per_a: bb,
        current_delay_s: Estimate::normal(model.delay_s, delay_sigma),
        current_lag_s: Estimate::normal(model.lag_s, current.lag_sigma_s),
        samples: n as u64,
        residual_rms_rad_s2: (mech.rss / n.max(1) as f64).sqrt(),
    };
    let joint = JointParams {
        inertia_kgm2: inertia.value,
        torque_constant_nm_per_a: kt,
        viscous_damping_nms_per_rad: given.viscous_damping_nms_per_rad,
        gear_ratio: gear,
        oil_damping_nms_per_rad: oil.value.max(0.0),
    };
    let CurrentModel { delay_s, lag_s } = model;
    Ok(Identification {
        snippet: Snippet {
            joint,
            current_loop: Snippet::dominant_current_loop(delay_s, lag_s),
            identified,
        },
        current,
        mechanics: mech,
        systematic,
    })
}
