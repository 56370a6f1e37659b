//! μ-synthesis by D-K iteration on the joint's ±20 % parameter block and the paper's weights.
//!
//! - **K₀**: the plain H∞ mixed-sensitivity controller of the nominal joint (`hinf::mixsens`, D = I
//!   and no uncertainty channels), so iteration 0 is the controller D-K has to beat.
//! - **D step**: μ's upper bound of the loop over the frequency grid (`mu::analysis::sweep`, robust
//!   performance: the three real parameters, treated as complex, and the full performance block); each
//!   parameter's frequency-wise scaling `d_k(ω)` (the performance block's is 1) is fitted by a stable,
//!   minimum-phase `d_k(s)` of the configured order (`mu::dfit`), weighted by `(μ(ω)/μ_peak)²` so that
//!   the fit is good where the bound is high.
//! - **K step**: the H∞ controller of the scaled plant `diag(D(s), I) P(s) diag(D(s)⁻¹, I)` (`P` from
//!   `UncertainJoint::generalized_plant`, inputs `[w, r, d, u]`, outputs `[z, W_e e, W_u u, W_y θ, e]`),
//!   by `hinf::synthesize` (the achieved norm checked on the loop). Its order is P's 5 plus `2·3·order`.
//! - **Stopping rule**: after each K step the μ sweep of the new loop (on the unscaled `P`); the
//!   iteration stops when the RP peak is not below the best so far by the relative margin
//!   `min_improvement`, after `max_iterations` K steps past K₀, or when a K step's synthesis fails
//!   ([`DkStop`] says which). The best controller (lowest RP peak) is returned, so the result is never
//!   worse than K₀ on the grid.
//!
//! Every step's γ (the scaled problem's bound), RS and RP peaks and the fit's error are kept for the
//! report. The μ figures are upper bounds on the complex μ on a grid; `tools/joint-design/crosscheck/
//! check_mu.py` checks them independently. Not here: order reduction (`balred`), discretization.

use super::analysis::{MuPoint, log_grid, sweep};
use super::dfit::DScale;
pub use super::dk_error::DkError;
use super::dstep::{DStep, d_step};
use super::joint::{UNCERTAIN_PARAMETERS, UncertainJoint, Weights};
use crate::hinf::{GeneralizedPlant, HinfError, HinfOptions, mixsens, synthesize};
use crate::ss::{Domain, SsError, StateSpace};
use nalgebra::DMatrix;

/// Settings of the iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct DkOptions {
    /// Pole-zero pairs of each fitted D-scale (0: constant scalings). Default 1.
    pub d_order: usize,
    /// K steps after K₀ at most. Default 4.
    pub max_iterations: usize,
    /// Stop when the RP peak falls by less than this fraction of the best so far. Default 0.005.
    pub min_improvement: f64,
    /// The frequency grid of the μ sweeps and fits (rad/s). Default 31 points, 1e-2 to 1e3.
    pub omegas: Vec<f64>,
    /// The γ-iteration's settings.
    pub hinf: HinfOptions,
}

impl Default for DkOptions {
    fn default() -> Self {
        Self {
            d_order: 1,
            max_iterations: 4,
            min_improvement: 0.005,
            omegas: log_grid(1e-2, 1e3, 31),
            hinf: HinfOptions::default(),
        }
    }
}

/// One K step and the μ of its loop.
#[derive(Clone, Debug, PartialEq)]
pub struct DkStep {
    /// 0 for K₀ (plain H∞), then 1, 2, …
    pub iteration: usize,
    /// The D-scales this K was synthesized with, one per parameter (empty for K₀).
    pub scales: Vec<DScale>,
    /// Worst `|ln(d_fit(ω)/d(ω))|` of the log-magnitude fit where μ is above half its peak (0 for K₀).
    pub log_fit_error: f64,
    /// `max_ω σ̄(D M D⁻¹)` of the previous loop with the log fit, then with the refined scales that this
    /// K was synthesized with (`mu::dstep`; both 0 for K₀).
    pub scaled_peak: (f64, f64),
    /// γ of the K step (on the scaled plant; K₀: on the nominal mixed-sensitivity plant).
    pub gamma: f64,
    /// The controller's order.
    pub controller_order: usize,
    /// Peak of the RS upper bound and its frequency (μ, rad/s).
    pub rs_peak: (f64, f64),
    /// Peak of the RP upper bound and its frequency.
    pub rp_peak: (f64, f64),
    /// Peak of the RP lower bound (complex power iteration).
    pub rp_lower_peak: f64,
}

/// Why the iteration stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DkStop {
    /// The last K step did not lower the RP peak by `min_improvement`.
    NoImprovement,
    /// `max_iterations` K steps were taken.
    IterationLimit,
    /// A K step's synthesis failed (an assumption check or the γ-iteration on the scaled plant); the
    /// best controller before it is returned. Seen with D-scales of order ≥ 2 on the joint: their poles
    /// and zeros crowd the integrator and W_e's pole at −1e-3 rad/s, and the assumption checks (P₂₁'s
    /// rank at ω = 0, the integrator's stabilizability) fail under their tolerances.
    KStepFailed {
        /// The iteration whose K step failed.
        iteration: usize,
        /// Why.
        reason: HinfError,
    },
}

/// The result of [`dk_iteration`].
#[derive(Clone, Debug, PartialEq)]
pub struct DkResult {
    /// Every K step, K₀ first.
    pub steps: Vec<DkStep>,
    /// Index into `steps` of the best (lowest RP peak) controller.
    pub best: usize,
    /// The best controller `e ↦ u`.
    pub controller: StateSpace,
    /// Its μ sweep.
    pub sweep: Vec<MuPoint>,
    /// Why it stopped.
    pub stop: DkStop,
}

/// The block-diagonal system `diag(blocks)`.
///
/// # Errors
/// [`SsError`] never for continuous blocks (kept from [`StateSpace::new`]'s checks).
pub fn block_diagonal(blocks: &[StateSpace]) -> Result<StateSpace, SsError> {
    let sum = |f: fn(&StateSpace) -> usize| blocks.iter().map(f).sum::<usize>();
    let (n, m, p) = (
        sum(StateSpace::states),
        sum(StateSpace::inputs),
        sum(StateSpace::outputs),
    );
    let (mut a, mut b) = (DMatrix::zeros(n, n), DMatrix::zeros(n, m));
    let (mut c, mut d) = (DMatrix::zeros(p, n), DMatrix::zeros(p, m));
    let (mut x, mut u, mut y) = (0, 0, 0);
    for s in blocks {
        let (k, i, o) = (s.states(), s.inputs(), s.outputs());
        a.view_mut((x, x), (k, k)).copy_from(s.a());
        b.view_mut((x, u), (k, i)).copy_from(s.b());
        c.view_mut((y, x), (o, k)).copy_from(s.c());
        d.view_mut((y, u), (o, i)).copy_from(s.d());
        (x, u, y) = (x + k, u + i, y + o);
    }
    StateSpace::new(a, b, c, d, Domain::Continuous)
}

/// `diag(D(s), I) P diag(D(s)⁻¹, I)`: the first `scales.len()` outputs of `p` scaled by `d_k(s)`, its
/// first inputs by `1/d_k(s)`, the rest unscaled.
///
/// # Errors
/// [`SsError::Dimensions`] if `p` has fewer channels than scales.
pub fn scaled_plant(p: &StateSpace, scales: &[DScale]) -> Result<StateSpace, SsError> {
    let k = scales.len();
    if p.inputs() < k || p.outputs() < k {
        return Err(SsError::Dimensions {
            what: "scaled plant: more D-scales than channels",
        });
    }
    let side = |inverse: bool, rest: usize| -> Result<StateSpace, SsError> {
        let mut blocks = scales
            .iter()
            .map(|d| d.realization(inverse))
            .collect::<Result<Vec<_>, _>>()?;
        blocks.push(StateSpace::new(
            DMatrix::zeros(0, 0),
            DMatrix::zeros(0, rest),
            DMatrix::zeros(rest, 0),
            DMatrix::identity(rest, rest),
            Domain::Continuous,
        )?);
        block_diagonal(&blocks)
    };
    side(true, p.inputs() - k)?
        .series(p)?
        .series(&side(false, p.outputs() - k)?)
}

/// The nominal plant `u ↦ θ` of `joint` (its LFT at Δ = 0).
///
/// # Errors
/// [`SsError`] never (fixed dimensions).
pub fn nominal_plant(joint: &UncertainJoint) -> Result<StateSpace, SsError> {
    let g = joint.lft()?;
    let n = UNCERTAIN_PARAMETERS;
    StateSpace::new(
        g.a().clone(),
        g.b().columns(n, 1).into_owned(),
        g.c().rows(n, 1).into_owned(),
        g.d().view((n, n), (1, 1)).into_owned(),
        Domain::Continuous,
    )
}

fn peak(points: &[MuPoint], f: fn(&MuPoint) -> f64) -> (f64, f64) {
    points
        .iter()
        .map(|p| (f(p), p.omega_rad_s))
        .fold(
            (f64::NEG_INFINITY, f64::NAN),
            |a, b| if b.0 > a.0 { b } else { a },
        )
}

fn step(iteration: usize, d: Option<DStep>, gamma: f64, k: &StateSpace, pts: &[MuPoint]) -> DkStep {
    let (scales, log_fit_error, scaled_peak) = d.map_or((Vec::new(), 0.0, (0.0, 0.0)), |d| {
        (d.scales, d.log_fit_error, (d.log_fit_peak, d.peak))
    });
    DkStep {
        iteration,
        scales,
        log_fit_error,
        scaled_peak,
        gamma,
        controller_order: k.states(),
        rs_peak: peak(pts, |p| p.rs_upper),
        rp_peak: peak(pts, |p| p.rp_upper),
        rp_lower_peak: peak(pts, |p| p.rp_lower).0,
    }
}

/// D-K iteration for `joint` with `weights` (module docs).
///
/// # Errors
/// [`DkError`]: options out of range, a failed K step (its iteration and reason), sweep or fit.
pub fn dk_iteration(
    joint: &UncertainJoint,
    weights: &Weights,
    options: &DkOptions,
) -> Result<DkResult, DkError> {
    if options.omegas.len() < 2 || !(options.min_improvement >= 0.0 && options.min_improvement < 1.0) {
        return Err(DkError::Options {
            what: "need at least 2 frequencies and 0 ≤ min_improvement < 1",
        });
    }
    let hinf_err = |iteration| move |source| DkError::Hinf { iteration, source };
    let p = joint.generalized_plant(weights)?;
    let nominal = mixsens::generalized_plant(&nominal_plant(joint)?, weights, true).map_err(hinf_err(0))?;
    let k0 = synthesize(&nominal, &options.hinf).map_err(hinf_err(0))?;
    let mut pts = sweep(&p, &k0.controller, &options.omegas, 0)?;
    let mut steps = vec![step(0, None, k0.gamma, &k0.controller, &pts)];
    let mut current = k0.controller.clone();
    let (mut best, mut best_k, mut best_pts) = (0, k0.controller, pts.clone());
    let mut stop = DkStop::IterationLimit;
    for iteration in 1..=options.max_iterations {
        let d = d_step(&p, &current, &pts, options.d_order)?;
        let pd = GeneralizedPlant::new(scaled_plant(&p, &d.scales)?, 1, 1).map_err(hinf_err(iteration))?;
        let syn = match synthesize(&pd, &options.hinf) {
            Ok(syn) => syn,
            Err(reason) => {
                stop = DkStop::KStepFailed { iteration, reason };
                break;
            }
        };
        pts = sweep(&p, &syn.controller, &options.omegas, 0)?;
        let s = step(iteration, Some(d), syn.gamma, &syn.controller, &pts);
        let best_rp = steps.get(best).map_or(f64::INFINITY, |b| b.rp_peak.0);
        let improved = s.rp_peak.0 < best_rp * (1.0 - options.min_improvement);
        if s.rp_peak.0 < best_rp {
            (best, best_k, best_pts) = (steps.len(), syn.controller.clone(), pts.clone());
        }
        current = syn.controller;
        steps.push(s);
        if !improved {
            stop = DkStop::NoImprovement;
            break;
        }
    }
    Ok(DkResult {
        steps,
        best,
        controller: best_k,
        sweep: best_pts,
        stop,
    })
}
