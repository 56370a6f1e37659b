//! `mu`: the structured singular value of a controller's loop against the joint's ±20 % parameter
//! uncertainty (robust stability) and with the paper's weights (robust performance), over frequency.
//!
//! The computation is rtd-control's `mu` (the LFT of the joint, D-scaled upper bounds, power-iteration
//! and real-parameter lower bounds); this layer reads the parameters and prints or serializes the
//! sweep. `crosscheck/check_mu.py` rebuilds `M(jω)` from the JSON's parameters and bounds it by an LMI.

use rtd_control::TransferFunction;
use std::collections::BTreeMap;

use rtd_control::mu::analysis::{MuPoint, log_grid, sweep};
use rtd_control::mu::joint::{UncertainJoint, Weights};
use rtd_control::ss::StateSpace;
use rtd_model::params::JointParams;
use serde::{Deserialize, Serialize};

use crate::cmd::Report;
use crate::cmd::analyze::ControllerTf;
use crate::plot::{Panel, Series};
use crate::table::{num, render};

/// Parameters of `joint-design mu`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MuParams {
    /// The controller `e ↦ i_q` (default: the paper's K_r).
    pub controller: ControllerTf,
    /// The nominal joint (default: the paper's, K_d = 0; set `oil_damping_nms_per_rad` for depth).
    pub joint: JointParams,
    /// Relative uncertainty of J, k_t, k_b (paper: 0.2 each).
    pub uncertainty_rel: [f64; 3],
    /// W_e (numerator, denominator); default the paper's.
    pub weight_error: ControllerTf,
    /// W_u; default the paper's.
    pub weight_control: ControllerTf,
    /// W_y; default the paper's.
    pub weight_output: ControllerTf,
    /// Frequency band (rad/s) and number of log-spaced points.
    pub band_rad_s: (f64, f64),
    /// Number of frequencies.
    pub points: usize,
    /// Grid points per coordinate of the real-parameter lower bound (0: skip it).
    pub real_grid: usize,
}

fn tf_params(tf: &TransferFunction) -> ControllerTf {
    ControllerTf {
        numerator: tf.num().to_vec(),
        denominator: tf.den().to_vec(),
    }
}

impl Default for MuParams {
    fn default() -> Self {
        Self {
            controller: ControllerTf::default(),
            joint: JointParams::paper_nominal(),
            uncertainty_rel: [0.2; 3],
            weight_error: tf_params(&TransferFunction::paper_w_e()),
            weight_control: tf_params(&TransferFunction::paper_w_u()),
            weight_output: tf_params(&TransferFunction::paper_w_y()),
            band_rad_s: (1e-3, 1e4),
            points: 61,
            real_grid: 9,
        }
    }
}

/// The sweep's columns, once: JSON key, text header, value.
type Column = (&'static str, &'static str, fn(&MuPoint) -> f64);
const COLUMNS: [Column; 7] = [
    ("omega_rad_s", "ω (rad/s)", |p| p.omega_rad_s),
    ("rs_upper", "RS upper", |p| p.rs_upper),
    ("rs_lower", "RS lower", |p| p.rs_lower),
    ("rs_real_lower", "RS real lower", |p| p.rs_real_lower),
    ("nominal_performance", "NP σ̄", |p| p.nominal_performance),
    ("rp_upper", "RP upper", |p| p.rp_upper),
    ("rp_lower", "RP lower", |p| p.rp_lower),
];

/// The result of `joint-design mu`.
#[derive(Clone, Debug, Serialize)]
pub struct MuReport {
    /// The parameters used (the cross-check rebuilds the loop from them).
    pub params: MuParams,
    /// Per bound (the keys of [`MuReport::points`] but ω): its peak over the band and where, (μ, ω).
    pub peaks: BTreeMap<&'static str, (f64, f64)>,
    /// Every frequency: ω and each bound, keyed as in the columns (`rs_upper`, `rp_lower`, …).
    pub points: Vec<BTreeMap<&'static str, f64>>,
}

impl MuReport {
    fn peak(&self, key: &str) -> (f64, f64) {
        self.peaks.get(key).copied().unwrap_or((f64::NAN, f64::NAN))
    }

    fn column(&self, key: &str) -> Vec<(f64, f64)> {
        self.points
            .iter()
            .map(|p| {
                let get = |k: &str| p.get(k).copied().unwrap_or(f64::NAN);
                (get("omega_rad_s").log10(), get(key))
            })
            .collect()
    }
}

/// Runs the sweep.
///
/// # Errors
/// Invalid transfer functions, a band that is not `0 < lo < hi`, fewer than 2 points, or a failed
/// μ computation.
pub fn run(params: MuParams) -> anyhow::Result<MuReport> {
    let (lo, hi) = params.band_rad_s;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) || params.points < 2 {
        anyhow::bail!(
            "band_rad_s = ({lo}, {hi}), points = {}: need 0 < lo < hi and at least 2 points",
            params.points
        );
    }
    params.joint.validate()?;
    let weights = Weights {
        w_e: params.weight_error.transfer_function()?,
        w_u: params.weight_control.transfer_function()?,
        w_y: Some(params.weight_output.transfer_function()?),
    };
    let joint = UncertainJoint {
        nominal: params.joint,
        relative: params.uncertainty_rel,
    };
    let p = joint.generalized_plant(&weights)?;
    let k = StateSpace::controllable(&params.controller.transfer_function()?);
    let pts = sweep(&p, &k, &log_grid(lo, hi, params.points), params.real_grid)?;
    let mut peaks = BTreeMap::new();
    for (key, _, value) in COLUMNS.iter().skip(1) {
        let best =
            pts.iter()
                .map(|p| (value(p), p.omega_rad_s))
                .fold(
                    (f64::NEG_INFINITY, f64::NAN),
                    |a, b| if b.0 > a.0 { b } else { a },
                );
        peaks.insert(*key, best);
    }
    Ok(MuReport {
        peaks,
        points: pts
            .iter()
            .map(|p| COLUMNS.iter().map(|(key, _, value)| (*key, value(p))).collect())
            .collect(),
        params,
    })
}

impl Report for MuReport {
    fn text(&self) -> String {
        let at = |key: &str| {
            let (v, w) = self.peak(key);
            format!("{} at {} rad/s", num(v, 4), num(w, 3))
        };
        let mut s = format!(
            "μ of the loop against ±{:?} on J, k_t, k_b (real parameters; the upper bound treats them as complex), \
             K_d = {} N·m·s/rad, {} frequencies in [{}, {}] rad/s\n\
             robust stability:   upper {}, complex lower {}, real lower {}\n\
             robust performance: upper {}, complex lower {} (W_e, W_u, W_y; block from [W_e e, W_u u, W_y θ] to [r, d])\n\
             nominal performance: {}\n\n",
            self.params.uncertainty_rel,
            num(self.params.joint.oil_damping_nms_per_rad, 4),
            self.points.len(),
            num(self.params.band_rad_s.0, 3),
            num(self.params.band_rad_s.1, 3),
            at("rs_upper"),
            at("rs_lower"),
            at("rs_real_lower"),
            at("rp_upper"),
            at("rp_lower"),
            at("nominal_performance"),
        );
        let rows: Vec<Vec<String>> = self
            .points
            .iter()
            .map(|p| {
                COLUMNS
                    .iter()
                    .map(|(key, _, _)| num(p.get(key).copied().unwrap_or(f64::NAN), 4))
                    .collect()
            })
            .collect();
        let headers: Vec<&str> = COLUMNS.iter().map(|(_, h, _)| *h).collect();
        s.push_str(&render(&headers, &rows));
        s
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        let panel = |title: &str, keys: [(&str, &str); 3]| Panel {
            title: title.into(),
            x_label: "log10 ω (rad/s)".into(),
            y_label: "μ".into(),
            series: keys
                .iter()
                .map(|(name, key)| Series::line(*name, self.column(key)))
                .collect(),
        };
        Some(vec![
            panel(
                "Robust stability μ (±20 % on J, k_t, k_b)",
                [
                    ("upper", "rs_upper"),
                    ("complex lower", "rs_lower"),
                    ("real lower", "rs_real_lower"),
                ],
            ),
            panel(
                "Robust performance μ (paper's weights)",
                [
                    ("upper", "rp_upper"),
                    ("lower", "rp_lower"),
                    ("nominal performance", "nominal_performance"),
                ],
            ),
        ])
    }
}
