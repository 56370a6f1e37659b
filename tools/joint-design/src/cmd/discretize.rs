//! `discretize`: the controller as rtd runs it at a period (rtd-control's Tustin delta-operator
//! cascade), checks of the realization against the continuous controller, and the config snippet
//! for rtd's `[joint.controller]`.
//!
//! rtd reads the *continuous* coefficients and discretizes them itself at start-up (in f64, from the
//! same code), so the snippet carries `period_us` and the continuous numerator/denominator; the
//! printed sections are what that start-up produces. Discrete coefficients are never round-tripped
//! through text (paper-notes: 10 significant digits change K_r's DC gain by 17 %).

use rtd_control::ss::StateSpace;
use rtd_control::{Complex, DiscreteController};
use serde::{Deserialize, Serialize};

use crate::cmd::Report;
use crate::cmd::analyze::ControllerTf;
use crate::table::{num, render};

/// Parameters of `joint-design discretize`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscretizeParams {
    /// The controller (default: the paper's K_r).
    pub controller: ControllerTf,
    /// Control period (µs). Default: 1000 (rtd's default).
    pub period_us: u32,
    /// Frequencies at which the discrete and continuous responses are compared (rad/s).
    pub check_frequencies_rad_s: Vec<f64>,
}

impl Default for DiscretizeParams {
    fn default() -> Self {
        Self {
            controller: ControllerTf::default(),
            period_us: 1000,
            check_frequencies_rad_s: vec![0.01, 1.0, 10.0, 100.0, 1000.0],
        }
    }
}

/// One delta-operator section `(δ² + b1 δ + b0)/(δ² + a1 δ + a0)` (or first order), δ = z − 1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Section {
    /// 1 or 2.
    pub order: u8,
    /// Denominator δ¹ coefficient.
    pub a1: f64,
    /// Denominator δ⁰ coefficient.
    pub a0: f64,
    /// Numerator δ¹ coefficient.
    pub b1: f64,
    /// Numerator δ⁰ coefficient.
    pub b0: f64,
}

/// One frequency-response check.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FrequencyCheck {
    /// ω (rad/s).
    pub omega_rad_s: f64,
    /// |K(jω)| of the continuous controller.
    pub continuous_mag: f64,
    /// |K_d(e^(jωT))| of the realization.
    pub discrete_mag: f64,
    /// |K_d(e^(jωT)) − K(j ω_w)| / |K(j ω_w)| with the Tustin warping ω_w = (2/T) tan(ωT/2): 0 up to rounding.
    pub tustin_relative_error: f64,
}

/// Result of `joint-design discretize`.
#[derive(Debug, Serialize)]
pub struct DiscretizeReport {
    /// The parameters used.
    pub params: DiscretizeParams,
    /// Output gain g of the cascade.
    pub gain: f64,
    /// The sections, fastest first.
    pub sections: Vec<Section>,
    /// Continuous DC gain K(0).
    pub dc_gain_continuous: Option<f64>,
    /// Discrete DC gain K_d(1).
    pub dc_gain_discrete: Option<f64>,
    /// Continuous poles (re, im), rad/s.
    pub poles_s: Vec<(f64, f64)>,
    /// Discrete poles as ε = 1 − z (re, im) of the realization.
    pub poles_epsilon: Vec<(f64, f64)>,
    /// Frequency-response checks.
    pub checks: Vec<FrequencyCheck>,
    /// The TOML snippet for rtd.
    pub config_snippet: String,
}

/// Runs the command.
///
/// # Errors
/// Invalid controller coefficients, a zero period, or a failed discretization.
pub fn run(params: DiscretizeParams) -> anyhow::Result<DiscretizeReport> {
    let tf = params.controller.transfer_function()?;
    if params.period_us == 0 {
        anyhow::bail!("period_us must be > 0");
    }
    let t = f64::from(params.period_us) * 1e-6;
    let ctrl = DiscreteController::tustin(&tf, t)?;
    let sections = ctrl
        .sections()
        .map(|c| Section {
            order: c.order,
            a1: c.a1,
            a0: c.a0,
            b1: c.b1,
            b0: c.b0,
        })
        .collect();
    let poles_s = tf.poles()?.iter().map(|p| (p.re, p.im)).collect();
    // ε of the realization: eigenvalues of A_δ = A − I, without forming z.
    let ss = StateSpace::from_controller(&ctrl);
    let n = ss.states();
    let a_delta = ss.a() - nalgebra::DMatrix::<f64>::identity(n, n);
    let poles_epsilon = a_delta
        .complex_eigenvalues()
        .iter()
        .map(|e| (-e.re, -e.im))
        .collect();
    let checks = params
        .check_frequencies_rad_s
        .iter()
        .filter(|w| w.is_finite() && **w > 0.0 && **w * t < std::f64::consts::PI)
        .map(|&w| {
            let kd = ctrl.freq_response(w);
            let warped = 2.0 / t * (w * t / 2.0).tan();
            let kw = tf.eval(Complex::new(0.0, warped));
            FrequencyCheck {
                omega_rad_s: w,
                continuous_mag: tf.freq_response(w).norm(),
                discrete_mag: kd.norm(),
                tustin_relative_error: (kd - kw).norm() / kw.norm(),
            }
        })
        .collect();
    let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", ");
    let config_snippet = format!(
        "# Generated by `joint-design discretize`: rtd discretizes this at start-up (Tustin, delta-operator\n\
         # sections in f64, rtd-control) — the same realization as printed above.\n\
         # period_us goes at the top of rtd.toml; [joint.controller] after the joint's [[joint]] entry.\n\
         period_us = {}\n\n\
         [joint.controller]\n\
         numerator = [{}]\n\
         denominator = [{}]\n",
        params.period_us,
        fmt(&params.controller.numerator),
        fmt(&params.controller.denominator)
    );
    Ok(DiscretizeReport {
        gain: ctrl.gain(),
        sections,
        dc_gain_continuous: tf.dc_gain(),
        dc_gain_discrete: ctrl.dc_gain(),
        poles_s,
        poles_epsilon,
        checks,
        config_snippet,
        params,
    })
}

impl Report for DiscretizeReport {
    fn text(&self) -> String {
        let mut s = format!(
            "Controller K(s) = {:?} / {:?}, Tustin at {} µs, realized as delta-operator sections (δ = z − 1), fastest first:\n",
            self.params.controller.numerator, self.params.controller.denominator, self.params.period_us
        );
        let rows: Vec<Vec<String>> = self
            .sections
            .iter()
            .map(|c| {
                vec![
                    c.order.to_string(),
                    format!("{:.9e}", c.a1),
                    format!("{:.9e}", c.a0),
                    format!("{:.9e}", c.b1),
                    format!("{:.9e}", c.b0),
                ]
            })
            .collect();
        s.push_str(&render(&["order", "a1", "a0", "b1", "b0"], &rows));
        s.push_str(&format!("output gain g = {:.12e}\n", self.gain));
        let dc = |v: Option<f64>| v.map_or("∞".to_string(), |x| format!("{x:.12}"));
        s.push_str(&format!(
            "DC gain: continuous {}, discrete {}\n",
            dc(self.dc_gain_continuous),
            dc(self.dc_gain_discrete)
        ));
        let eps: Vec<String> = self
            .poles_epsilon
            .iter()
            .map(|(r, i)| {
                if *i == 0.0 {
                    format!("{r:.6e}")
                } else {
                    format!("{r:.6e}{i:+.6e}j")
                }
            })
            .collect();
        s.push_str(&format!("poles as ε = 1 − z: {}\n\n", eps.join(", ")));
        let rows: Vec<Vec<String>> = self
            .checks
            .iter()
            .map(|c| {
                vec![
                    num(c.omega_rad_s, 3),
                    num(c.continuous_mag, 6),
                    num(c.discrete_mag, 6),
                    format!("{:.1e}", c.tustin_relative_error),
                ]
            })
            .collect();
        s.push_str(&render(
            &["ω (rad/s)", "|K(jω)|", "|K_d(e^jωT)|", "Tustin rel. error"],
            &rows,
        ));
        s.push_str("\nConfig snippet for rtd:\n\n");
        s.push_str(&self.config_snippet);
        s
    }

    fn panels(&self) -> Option<Vec<crate::plot::Panel>> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn realization_keeps_the_dc_gain_and_the_tustin_relation() {
        let r = run(DiscretizeParams::default()).unwrap();
        let k0 = 95.88 / 2.414;
        assert!((r.dc_gain_continuous.unwrap() - k0).abs() < 1e-12 * k0);
        assert!((r.dc_gain_discrete.unwrap() - k0).abs() < 1e-9 * k0);
        assert!(
            r.checks.iter().all(|c| c.tustin_relative_error < 1e-9),
            "{:?}",
            r.checks
        );
        // The slow pole: ε = −2r/(2/T − r) ≈ 9.93e-7 at 1 kHz.
        let slow = r.poles_epsilon.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
        assert!((slow - 9.93e-7).abs() < 0.01e-7, "{slow}");
    }

    #[test]
    fn snippet_parses_as_rtd_controller_keys() {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Snippet {
            period_us: u32,
            joint: JointTable,
        }
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct JointTable {
            controller: ControllerTf,
        }
        let r = run(DiscretizeParams::default()).unwrap();
        let s: Snippet = toml::from_str(&r.config_snippet).unwrap();
        assert_eq!(s.period_us, 1000);
        assert_eq!(s.joint.controller, ControllerTf::default());
    }
}
