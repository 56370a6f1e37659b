//! `synthesize`: a robust position controller for a joint, from its model and the mixed-sensitivity
//! weights, ready for rtd.
//!
//! The steps, each from rtd-control: the generalized plant of the joint `b/(s(s + a))` with W_e on the
//! error, W_u on i_q, W_y on the position and the disturbance at the plant input
//! (`hinf::mixsens`, the paper's weights by default); the H∞ γ-iteration (`hinf::synthesize`, the
//! closed loop's norm recomputed); balanced truncation to a low order (`balred`, default 3 like K_r) with the
//! reduced loop's norm; the reduced controller's coefficients; then `discretize`'s check and
//! `[joint.controller]` snippet at rtd's period, and `analyze`'s full report of the controller beside
//! K_r's (margins, step, T_ur, the random-plant table).
//!
//! The joint comes from `[joint]` in the parameter file, or from identify's `[joint]` snippet
//! (`--joint FILE`: the keys of rtd-model's `JointParams` are read, other keys such as confidence
//! intervals are listed as ignored).
//!
//! `--method dk` designs by D-K iteration instead (rtd-control's `mu::dk`: the ±20 % on J, k_t, k_b as
//! a real block, D-scales fitted and absorbed, H∞ K steps), then reduces the same way. Either method
//! reports μ (robust stability, robust performance) of the full, the reduced controller and K_r
//! (`robust.rs`), so the reduction's effect on robustness is a μ figure.
//!
//! What it does not do: the current loop in the design model (it is in the analysis).

mod joint_file;
mod report;
mod robust;

use std::path::Path;

use rtd_control::TransferFunction;
use rtd_control::balred::{balanced_truncation, parallel};
use rtd_control::hinf::mixsens::{Weights, generalized_plant};
use rtd_control::hinf::{HinfOptions, hinf_norm, synthesize};
use rtd_control::mu::joint::UncertainJoint;
use rtd_control::ss::StateSpace;
use rtd_model::params::JointParams;
use rtd_model::plant::LinearCoefficients;
use serde::{Deserialize, Serialize};

use crate::identify::snippet::Identified;

use crate::analysis::model::{self, CurrentLoop};
use crate::cmd::analyze::{self, AnalyzeParams, AnalyzeReport, ControllerTf};
use crate::cmd::discretize::{self, DiscretizeParams, DiscretizeReport};

pub use joint_file::read_joint_snippet;
pub use robust::{DkReport, LoopMu, MuSettings};

/// The design method (`--method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// H∞ mixed sensitivity on the nominal joint.
    Hinf,
    /// μ-synthesis by D-K iteration against the ±uncertainty_rel block.
    Dk,
}

/// The weights as coefficients (the key names of `[joint.controller]`: numerator, denominator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightsParams {
    /// On the error e = r − y.
    pub w_e: ControllerTf,
    /// On the control i_q.
    pub w_u: ControllerTf,
    /// On the position y; leave it out of the file for no W_y.
    pub w_y: Option<ControllerTf>,
}

impl Default for WeightsParams {
    fn default() -> Self {
        let tf = |t: TransferFunction| ControllerTf {
            numerator: t.num().to_vec(),
            denominator: t.den().to_vec(),
        };
        Self {
            w_e: tf(TransferFunction::paper_w_e()),
            w_u: tf(TransferFunction::paper_w_u()),
            w_y: Some(tf(TransferFunction::paper_w_y())),
        }
    }
}

impl WeightsParams {
    fn weights(&self) -> anyhow::Result<Weights> {
        Ok(Weights {
            w_e: self.w_e.transfer_function()?,
            w_u: self.w_u.transfer_function()?,
            w_y: self
                .w_y
                .as_ref()
                .map(ControllerTf::transfer_function)
                .transpose()?,
        })
    }
}

/// Parameters of `joint-design synthesize`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthesizeParams {
    /// The joint to design for (default: the paper's, K_d = 0).
    pub joint: JointParams,
    /// The mixed-sensitivity weights (default: the paper's W_e, W_u, W_y).
    pub weights: WeightsParams,
    /// Order of the controller after balanced truncation (0: keep the full order). Default 3 (K_r's).
    pub order: usize,
    /// rtd's control period for the snippet and the discrete analysis (µs). Default 1000.
    pub period_us: u32,
    /// Relative tolerance of the γ-iteration. Default 1e-4.
    pub gamma_rel_tol: f64,
    /// Relative uncertainty of J, k_t, k_b for the analysis's random plants. Default 0.2.
    pub uncertainty_rel: f64,
    /// Number of random plants in the analysis. Default 20.
    pub random_plants: u32,
    /// Seed of the random plants. Default 1.
    pub seed: u64,
    /// The current loop in the analysis (default: analyze's, the paper's 5 ms delay).
    pub current_loop: CurrentLoop,
    /// Simulation horizon of the analysis (s). Default analyze's 20 s.
    pub horizon_s: f64,
    /// The μ figures' grid and the D-K settings.
    pub mu: MuSettings,
    /// identify's `[identified]` table when the file is its snippet (`--params snippet.toml`): carried
    /// along, not used (its values are in `[joint]` and `[current_loop]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub identified: Option<Identified>,
}

impl Default for SynthesizeParams {
    fn default() -> Self {
        let a = AnalyzeParams::default();
        Self {
            joint: JointParams::paper_nominal(),
            weights: WeightsParams::default(),
            order: 3,
            period_us: 1000,
            gamma_rel_tol: 1e-4,
            uncertainty_rel: a.uncertainty_rel,
            random_plants: a.random_plants,
            seed: a.seed,
            current_loop: a.current_loop,
            horizon_s: a.horizon_s,
            mu: MuSettings::default(),
            identified: None,
        }
    }
}

/// One controller's H∞ figures on the generalized plant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopNorm {
    /// Which controller.
    pub controller: String,
    /// Its order.
    pub order: usize,
    /// ‖F_l(P, K)‖∞ (`None` when the loop is unstable).
    pub closed_loop_norm: Option<f64>,
    /// Frequency of the peak, rad/s.
    pub peak_rad_s: Option<f64>,
}

/// Result of `joint-design synthesize`.
#[derive(Debug, Serialize)]
pub struct SynthesizeReport {
    /// The parameters used.
    pub params: SynthesizeParams,
    /// The design method.
    pub method: Method,
    /// Keys of `--joint`'s file that are not joint parameters (ignored).
    pub ignored_joint_keys: Vec<String>,
    /// Plant coefficients a (1/s), b (rad/s² per A).
    pub plant_a_b: (f64, f64),
    /// The smallest feasible γ found (D-K: the chosen K step's, on its scaled plant).
    pub gamma: f64,
    /// The largest infeasible γ found (H∞ only).
    pub gamma_infeasible: Option<f64>,
    /// Bisection steps (H∞ only).
    pub iterations: Option<usize>,
    /// D-K's steps (D-K only).
    pub dk: Option<DkReport>,
    /// Hankel singular values of the full controller's stable part.
    pub hankel_singular_values: Vec<f64>,
    /// The reduction's a-priori bound 2 Σ discarded σ.
    pub reduction_bound: f64,
    /// ‖K − K_red‖∞ when K is stable.
    pub reduction_error: Option<f64>,
    /// Closed-loop norms on P: full, reduced, K_r.
    pub norms: Vec<LoopNorm>,
    /// μ (RS, RP) of the loops: full, reduced, K_r.
    pub mu: Vec<LoopMu>,
    /// The controller rtd runs (reduced), continuous coefficients.
    pub controller: ControllerTf,
    /// `discretize`'s checks and snippet at the period.
    pub discretize: DiscretizeReport,
    /// `analyze` of the synthesized controller.
    pub analyze: AnalyzeReport,
    /// `analyze` of K_r on the same joint.
    pub analyze_kr: AnalyzeReport,
}

fn loop_norm(p: &StateSpace, k: &StateSpace, name: &str) -> anyhow::Result<LoopNorm> {
    let cl = p.lower_lft(k)?;
    let norm = hinf_norm(&cl).ok();
    Ok(LoopNorm {
        controller: name.to_string(),
        order: k.states(),
        closed_loop_norm: norm.map(|n| n.value),
        peak_rad_s: norm.map(|n| n.frequency_rad_s),
    })
}

/// `k` with its feedthrough set to zero when it is below 1e-12 of `‖C‖·‖B‖`, the size of the rest.
fn without_rounding_feedthrough(k: StateSpace) -> StateSpace {
    let scale = k.c().norm() * k.b().norm();
    if k.d().norm() > 1e-12 * scale {
        return k;
    }
    let zero = nalgebra::DMatrix::zeros(k.outputs(), k.inputs());
    StateSpace::new(k.a().clone(), k.b().clone(), k.c().clone(), zero, k.domain()).unwrap_or(k)
}

fn analyze_params(params: &SynthesizeParams, controller: ControllerTf) -> AnalyzeParams {
    AnalyzeParams {
        controller,
        joint: params.joint,
        uncertainty_rel: params.uncertainty_rel,
        random_plants: params.random_plants,
        seed: params.seed,
        current_loop: params.current_loop,
        period_us: params.period_us,
        horizon_s: params.horizon_s,
        ..AnalyzeParams::default()
    }
}

/// Runs the command; `joint_file` is identify's `[joint]` snippet, if given.
///
/// # Errors
/// Invalid parameters, a failed assumption of the synthesis (named), a reduction or discretization that
/// fails, or a reduced controller that does not stabilize the joint.
pub fn run(
    mut params: SynthesizeParams,
    method: Method,
    joint_file: Option<&Path>,
) -> anyhow::Result<SynthesizeReport> {
    let ignored_joint_keys = match joint_file {
        Some(path) => {
            let (joint, ignored) = read_joint_snippet(path, params.joint)?;
            params.joint = joint;
            ignored
        }
        None => Vec::new(),
    };
    params.joint.validate()?;
    let omegas = params.mu.omegas()?;
    if !(params.gamma_rel_tol > 0.0 && params.gamma_rel_tol < 0.5) {
        anyhow::bail!("gamma_rel_tol = {} must be in (0, 0.5)", params.gamma_rel_tol);
    }
    let coeff = LinearCoefficients::from_params(&params.joint);
    let g = model::plant(&params.joint)?;
    let p = generalized_plant(&g, &params.weights.weights()?, true)?;

    let options = HinfOptions {
        gamma_rel_tol: params.gamma_rel_tol,
        ..HinfOptions::default()
    };
    let weights = params.weights.weights()?;
    let uncertain = UncertainJoint {
        nominal: params.joint,
        relative: [params.uncertainty_rel; 3],
    };
    let (full, gamma, gamma_infeasible, iterations, dk) = match method {
        Method::Hinf => {
            let syn = synthesize(&p, &options)?;
            (
                syn.controller,
                syn.gamma,
                Some(syn.gamma_infeasible),
                Some(syn.iterations),
                None,
            )
        }
        Method::Dk => {
            let (k, gamma, report) = robust::design(&uncertain, &weights, &params.mu, options)?;
            (k, gamma, None, None, Some(report))
        }
    };
    let full = &full;
    let order = if params.order == 0 {
        full.states()
    } else {
        params.order
    };
    let red = balanced_truncation(full, order)?;
    let reduction_error = parallel(full, &red.reduced, -1.0)
        .ok()
        .and_then(|d| hinf_norm(&d).ok())
        .map(|n| n.value);
    let kr = TransferFunction::paper_kr();
    let name = match method {
        Method::Hinf => "H∞",
        Method::Dk => "D-K",
    };
    let (full_name, red_name) = (format!("{name} (full order)"), format!("{name} reduced"));
    let kr_ss = StateSpace::controllable(&kr);
    let norms = vec![
        loop_norm(p.sys(), full, &full_name)?,
        loop_norm(p.sys(), &red.reduced, &red_name)?,
        loop_norm(p.sys(), &kr_ss, "K_r (paper)")?,
    ];
    let mu = vec![
        robust::loop_mu(&uncertain, &weights, full, &full_name, &omegas)?,
        robust::loop_mu(&uncertain, &weights, &red.reduced, &red_name, &omegas)?,
        robust::loop_mu(&uncertain, &weights, &kr_ss, "K_r (paper)", &omegas)?,
    ];
    if norms.get(1).is_some_and(|n| n.closed_loop_norm.is_none()) {
        anyhow::bail!(
            "the controller reduced to order {order} does not stabilize the generalized plant: choose a higher `order` (Hankel singular values {:?})",
            red.hankel_singular_values
        );
    }
    // The central controller's D̂₁₁ is zero here in exact arithmetic (D₁₁'s reachable part is zero): a
    // feedthrough at rounding level would only add a spurious leading numerator coefficient.
    let reduced = without_rounding_feedthrough(red.reduced);
    let tf = reduced.transfer_function()?;
    let controller = ControllerTf {
        numerator: tf.num().to_vec(),
        denominator: tf.den().to_vec(),
    };
    let discretize = discretize::run(DiscretizeParams {
        controller: controller.clone(),
        period_us: params.period_us,
        ..DiscretizeParams::default()
    })?;
    let analyze = analyze::run(analyze_params(&params, controller.clone()))?;
    let analyze_kr = analyze::run(analyze_params(&params, ControllerTf::default()))?;
    Ok(SynthesizeReport {
        ignored_joint_keys,
        plant_a_b: (coeff.a_per_s, coeff.b_rad_s2_per_a),
        method,
        gamma,
        gamma_infeasible,
        iterations,
        dk,
        hankel_singular_values: red.hankel_singular_values,
        reduction_bound: red.error_bound,
        reduction_error,
        norms,
        mu,
        controller,
        discretize,
        analyze,
        analyze_kr,
        params,
    })
}
