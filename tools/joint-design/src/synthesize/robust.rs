//! `synthesize`'s μ part: the D-K design (`--method dk`, rtd-control's `mu::dk`) and the μ of every
//! controller the report compares (the full one, the reduced one that rtd runs, K_r), so the effect of
//! the reduction on robustness is a μ figure and not only a norm.
//!
//! A loop that the controller does not stabilize on the nominal uncertain plant has no μ (its frequency
//! response says nothing about it): it is reported as unstable. Not here: the H∞ design, reduction,
//! the text form (`report.rs`).

use rtd_control::mu::analysis::{MuPoint, log_grid, sweep};
use rtd_control::mu::dk::{DkOptions, DkResult, DkStop, dk_iteration};
use rtd_control::mu::joint::{UncertainJoint, Weights};
use rtd_control::ss::StateSpace;
use serde::{Deserialize, Serialize};

/// Settings of the μ figures and of `--method dk` (`[mu]` in the parameter file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MuSettings {
    /// Band of the μ sweeps and the D-scale fits (rad/s). Default 1e-2 to 1e3.
    pub band_rad_s: (f64, f64),
    /// Log-spaced frequencies in the band. Default 31.
    pub points: usize,
    /// D-K: pole-zero pairs of each fitted D-scale. Default 1 (orders ≥ 2 stop at a failed K step on
    /// the paper's joint, see docs/design.md).
    pub d_order: usize,
    /// D-K: K steps after the plain H∞ controller at most. Default 4.
    pub max_iterations: usize,
    /// D-K: stop when the RP peak falls by less than this fraction. Default 0.005.
    pub min_improvement: f64,
}

impl Default for MuSettings {
    fn default() -> Self {
        let d = DkOptions::default();
        Self {
            band_rad_s: (1e-2, 1e3),
            points: 31,
            d_order: d.d_order,
            max_iterations: d.max_iterations,
            min_improvement: d.min_improvement,
        }
    }
}

impl MuSettings {
    /// The frequency grid.
    ///
    /// # Errors
    /// A band that is not `0 < lo < hi` or fewer than 2 points.
    pub fn omegas(&self) -> anyhow::Result<Vec<f64>> {
        let (lo, hi) = self.band_rad_s;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) || self.points < 2 {
            anyhow::bail!(
                "mu.band_rad_s = ({lo}, {hi}), mu.points = {}: need 0 < lo < hi and at least 2 points",
                self.points
            );
        }
        Ok(log_grid(lo, hi, self.points))
    }
}

/// One controller's μ peaks over the grid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopMu {
    /// Which controller.
    pub controller: String,
    /// Its order.
    pub order: usize,
    /// Robust stability upper bound's peak and its frequency (`None`: the loop is unstable).
    pub rs: Option<(f64, f64)>,
    /// Robust performance upper bound's peak and its frequency.
    pub rp: Option<(f64, f64)>,
    /// The RP lower bound's peak.
    pub rp_lower: Option<f64>,
}

/// One D-K step as reported.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DkStepReport {
    /// 0: the plain H∞ controller.
    pub iteration: usize,
    /// γ of the K step.
    pub gamma: f64,
    /// The controller's order.
    pub order: usize,
    /// RS upper bound's peak (μ, rad/s).
    pub rs: (f64, f64),
    /// RP upper bound's peak (μ, rad/s).
    pub rp: (f64, f64),
    /// RP lower bound's peak.
    pub rp_lower: f64,
    /// The log-magnitude fit's worst error where μ is above half its peak.
    pub log_fit_error: f64,
    /// The previous loop's scaled peak with the log fit, then with the refined D-scales.
    pub scaled_peak: (f64, f64),
    /// The D-scales, one per parameter: (gain, zeros, poles).
    pub scales: Vec<(f64, Vec<f64>, Vec<f64>)>,
}

/// The D-K design's summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DkReport {
    /// Every step, the plain H∞ controller first.
    pub steps: Vec<DkStepReport>,
    /// The step whose controller is used.
    pub best: usize,
    /// Why it stopped.
    pub stop: String,
}

/// Runs D-K for `joint` and returns the best controller, its γ and the summary.
///
/// # Errors
/// Invalid settings or a failed D-K iteration (named by rtd-control).
pub fn design(
    joint: &UncertainJoint,
    weights: &Weights,
    settings: &MuSettings,
    hinf: rtd_control::hinf::HinfOptions,
) -> anyhow::Result<(StateSpace, f64, DkReport)> {
    let options = DkOptions {
        d_order: settings.d_order,
        max_iterations: settings.max_iterations,
        min_improvement: settings.min_improvement,
        omegas: settings.omegas()?,
        hinf,
    };
    let r: DkResult = dk_iteration(joint, weights, &options)?;
    let steps: Vec<DkStepReport> = r
        .steps
        .iter()
        .map(|s| DkStepReport {
            iteration: s.iteration,
            gamma: s.gamma,
            order: s.controller_order,
            rs: s.rs_peak,
            rp: s.rp_peak,
            rp_lower: s.rp_lower_peak,
            log_fit_error: s.log_fit_error,
            scaled_peak: s.scaled_peak,
            scales: s
                .scales
                .iter()
                .map(|d| (d.gain, d.zeros.clone(), d.poles.clone()))
                .collect(),
        })
        .collect();
    let gamma = steps.get(r.best).map_or(f64::NAN, |s| s.gamma);
    let stop = match r.stop {
        DkStop::NoImprovement => format!(
            "the RP peak fell by less than {} % of the best",
            settings.min_improvement * 100.0
        ),
        DkStop::IterationLimit => format!("{} K steps (max_iterations)", settings.max_iterations),
        DkStop::KStepFailed { iteration, reason } => {
            format!("the K step of iteration {iteration} failed: {reason}")
        }
    };
    Ok((
        r.controller,
        gamma,
        DkReport {
            steps,
            best: r.best,
            stop,
        },
    ))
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

/// μ of `k`'s loop on `joint` with `weights` over `omegas`, or `None`s if the loop is unstable.
///
/// # Errors
/// A failed interconnection or bound.
pub fn loop_mu(
    joint: &UncertainJoint,
    weights: &Weights,
    k: &StateSpace,
    name: &str,
    omegas: &[f64],
) -> anyhow::Result<LoopMu> {
    let p = joint.generalized_plant(weights)?;
    let cl = p.lower_lft(k)?;
    let stable = cl.poles()?.iter().all(|l| l.re < 0.0);
    let (rs, rp, rp_lower) = if stable {
        let pts = sweep(&p, k, omegas, 0)?;
        (
            Some(peak(&pts, |p| p.rs_upper)),
            Some(peak(&pts, |p| p.rp_upper)),
            Some(peak(&pts, |p| p.rp_lower).0),
        )
    } else {
        (None, None, None)
    };
    Ok(LoopMu {
        controller: name.to_string(),
        order: k.states(),
        rs,
        rp,
        rp_lower,
    })
}
