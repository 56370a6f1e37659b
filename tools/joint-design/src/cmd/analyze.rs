//! `analyze`: the closed loop of a controller (default the paper's K_r) with the joint plant, for the
//! nominal plant and N seeded random plants, continuous and discrete, and the paper's statements
//! beside what the model gives; then ([`observer`]) K_r with and without rtd's disturbance observer on the
//! nominal and the corner plants: margins at the plant input and the load-step response.

use rtd_control::TransferFunction;
use rtd_control::ss::StateSpace;
use rtd_model::params::JointParams;
use serde::{Deserialize, Serialize};

use crate::analysis::margins::{Margins, margins};
use crate::analysis::metrics::{StepMetrics, step_metrics, value_at};
use crate::analysis::model::{self, CurrentLoop, Loop, LoopKind};
use crate::cmd::Report;
use crate::identify::snippet::Identified;
use crate::plot::{Panel, Series};
use crate::table::{num, render};

pub mod observer;
mod paper;

/// A controller as transfer-function coefficients (descending powers of s; input e in rad, output
/// i_q in A). The key names are those of rtd's `[joint.controller]`, so the table can be copied.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerTf {
    /// Numerator coefficients.
    pub numerator: Vec<f64>,
    /// Denominator coefficients.
    pub denominator: Vec<f64>,
}

impl Default for ControllerTf {
    fn default() -> Self {
        let k = TransferFunction::paper_kr();
        Self {
            numerator: k.num().to_vec(),
            denominator: k.den().to_vec(),
        }
    }
}

impl ControllerTf {
    /// The transfer function (validated by rtd-control).
    ///
    /// # Errors
    /// rtd-control's `TfError` for invalid coefficients.
    pub fn transfer_function(&self) -> Result<TransferFunction, rtd_control::TfError> {
        TransferFunction::new(&self.numerator, &self.denominator)
    }
}

/// Parameters of `joint-design analyze`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalyzeParams {
    /// The controller (default: the paper's K_r).
    pub controller: ControllerTf,
    /// The nominal joint (default: the paper's, K_d = 0).
    pub joint: JointParams,
    /// Relative uncertainty of J, k_t, k_b for the random plants (paper: 0.2).
    pub uncertainty_rel: f64,
    /// Number of random plants (paper: 20).
    pub random_plants: u32,
    /// Seed of the random plants (rtd-model's `JointParams::sample_around`).
    pub seed: u64,
    /// The current loop (default: the paper's 5 ms delay, Padé order 3 in continuous time).
    pub current_loop: CurrentLoop,
    /// The daemon's control period for the discrete analysis (µs).
    pub period_us: u32,
    /// Simulation horizon (s).
    pub horizon_s: f64,
    /// Sample step of the continuous responses (s; exact samples of the continuous loop).
    pub dt_s: f64,
    /// Times at which the tracking error 1 − y(t) of T_yr is reported (s).
    pub error_times_s: Vec<f64>,
    /// Frequency band searched for margins (rad/s).
    pub margin_band_rad_s: (f64, f64),
    /// Time span of the T_yr and T_ur panels of `--plot` (s; T_ed is drawn over the whole horizon).
    pub plot_horizon_s: f64,
    /// The disturbance-observer section (`[observer]`; default on, rtd's bandwidth).
    pub observer: observer::ObserverParams,
    /// identify's `[identified]` table when the file is its snippet: carried along (and echoed), not
    /// used: the fit's values are in `[joint]` and `[current_loop]` already.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub identified: Option<Identified>,
}

impl Default for AnalyzeParams {
    fn default() -> Self {
        Self {
            controller: ControllerTf::default(),
            joint: JointParams::paper_nominal(),
            uncertainty_rel: 0.2,
            random_plants: 20,
            seed: 1,
            current_loop: CurrentLoop::Delay {
                delay_s: 5e-3,
                pade_order: 3,
            },
            period_us: 1000,
            horizon_s: 20.0,
            dt_s: 1e-3,
            error_times_s: vec![0.5, 0.76, 1.0, 2.0, 5.0, 10.0],
            margin_band_rad_s: (1e-5, 1e5),
            plot_horizon_s: 2.0,
            observer: observer::ObserverParams::default(),
            identified: None,
        }
    }
}

/// One plant in one loop kind.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlantResult {
    /// `None` for the nominal plant, else the random plant's index.
    pub index: Option<u32>,
    /// Continuous or discrete.
    pub kind: LoopKind,
    /// The plant's parameters.
    pub joint: JointParams,
    /// Step of r → y.
    pub t_yr: StepMetrics,
    /// Step of r → u (i_q, A per rad of step).
    pub t_ur: StepMetrics,
    /// Step of d → e (d in A at the plant input).
    pub t_ed: StepMetrics,
    /// (t, 1 − y(t)) for the configured times.
    pub tracking_error: Vec<(f64, f64)>,
    /// Margins of L = G K.
    pub margins: Margins,
    /// Closed-loop poles as (re, im): rad/s for continuous, z for discrete.
    pub poles: Vec<(f64, f64)>,
    #[serde(skip)]
    curves: Option<Curves>,
}

#[derive(Clone, Debug, PartialEq)]
struct Curves {
    dt: f64,
    y: Vec<f64>,
    u: Vec<f64>,
    e: Vec<f64>,
}

/// One statement of the paper next to the model's figure.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// What is compared.
    pub quantity: String,
    /// The paper's words.
    pub paper: String,
    /// What the model gives (nominal, continuous; range over the random plants in brackets).
    pub model: String,
}

/// Result of `joint-design analyze`.
#[derive(Debug, Serialize)]
pub struct AnalyzeReport {
    /// The parameters used.
    pub params: AnalyzeParams,
    /// Nominal then random plants, continuous.
    pub continuous: Vec<PlantResult>,
    /// Nominal then random plants, discrete at the daemon's period.
    pub discrete: Vec<PlantResult>,
    /// The paper's statements beside the model.
    pub paper_vs_model: Vec<Comparison>,
    /// K_r alone and with the observer, nominal and corner plants, discrete (`None` if disabled).
    pub observer: Option<observer::ObserverReport>,
}

fn analyze_one(
    p: &AnalyzeParams,
    k: &TransferFunction,
    joint: &JointParams,
    index: Option<u32>,
    kind: LoopKind,
    keep: bool,
) -> anyhow::Result<PlantResult> {
    let period_s = f64::from(p.period_us) * 1e-6;
    let lp: Loop = match kind {
        LoopKind::Continuous => model::continuous_loop(k, joint, p.current_loop)?,
        LoopKind::Discrete => model::discrete_loop(k, joint, p.current_loop, period_s)?,
    };
    let (dt, sim): (f64, StateSpace) = match kind {
        LoopKind::Continuous => (p.dt_s, lp.closed.zoh(p.dt_s)?),
        LoopKind::Discrete => (period_s, lp.closed.clone()),
    };
    let samples = (p.horizon_s / dt).round() as usize + 1;
    let from_r = sim.step_response(0, samples)?;
    let from_d = sim.step_response(1, samples)?;
    let y: Vec<f64> = from_r.iter().map(|v| v[0]).collect();
    let u: Vec<f64> = from_r.iter().map(|v| v[1]).collect();
    let e: Vec<f64> = from_d.iter().map(|v| v[2]).collect();
    let dc_point = match kind {
        LoopKind::Continuous => rtd_control::Complex::new(0.0, 0.0),
        LoopKind::Discrete => rtd_control::Complex::new(1.0, 0.0),
    };
    let dc = |o: usize, i: usize| lp.closed.eval(o, i, dc_point).map(|c| c.re);
    let (m_y, m_u, m_e) = (
        step_metrics(dt, &y, dc(0, 0)?),
        step_metrics(dt, &u, dc(1, 0)?),
        step_metrics(dt, &e, dc(2, 1)?),
    );
    let tracking_error = p
        .error_times_s
        .iter()
        .filter_map(|&t| value_at(dt, &y, t).map(|v| (t, 1.0 - v)))
        .collect();
    // Margins: in continuous time the delay is applied exactly, not through the Padé model.
    let (open, extra_delay) = match (kind, p.current_loop) {
        (LoopKind::Continuous, CurrentLoop::Delay { delay_s, .. }) => (
            model::continuous_loop(k, joint, CurrentLoop::Ideal)?.open,
            delay_s,
        ),
        _ => (lp.open.clone(), 0.0),
    };
    let margins = margins(&open, extra_delay, p.margin_band_rad_s.0, p.margin_band_rad_s.1)?;
    let poles = lp.closed.poles()?.iter().map(|z| (z.re, z.im)).collect();
    Ok(PlantResult {
        index,
        kind,
        joint: *joint,
        t_yr: m_y,
        t_ur: m_u,
        t_ed: m_e,
        tracking_error,
        margins,
        poles,
        curves: keep.then_some(Curves { dt, y, u, e }),
    })
}

/// Runs the command.
///
/// # Errors
/// Invalid controller or plant parameters, or a failed state-space operation.
pub fn run(params: AnalyzeParams) -> anyhow::Result<AnalyzeReport> {
    let k = params.controller.transfer_function()?;
    params.joint.validate()?;
    if !(params.horizon_s.is_finite()
        && params.horizon_s > 0.0
        && params.dt_s.is_finite()
        && params.dt_s > 0.0)
    {
        anyhow::bail!("horizon_s and dt_s must be > 0");
    }
    if params.period_us == 0 {
        anyhow::bail!("period_us must be > 0");
    }
    let mut plants = vec![(None, params.joint)];
    plants.extend((0..params.random_plants).map(|i| {
        (
            Some(i),
            params.joint.sample_around(params.seed, i, params.uncertainty_rel),
        )
    }));
    let mut continuous = Vec::new();
    let mut discrete = Vec::new();
    for (index, joint) in &plants {
        continuous.push(analyze_one(
            &params,
            &k,
            joint,
            *index,
            LoopKind::Continuous,
            true,
        )?);
        discrete.push(analyze_one(
            &params,
            &k,
            joint,
            *index,
            LoopKind::Discrete,
            index.is_none(),
        )?);
    }
    let paper_vs_model = paper::compare(&continuous);
    let observer = if params.observer.enabled {
        let cx = observer::Context {
            controller: &k,
            nominal: &params.joint,
            uncertainty_rel: params.uncertainty_rel,
            current_loop: params.current_loop,
            period_s: f64::from(params.period_us) * 1e-6,
            band: params.margin_band_rad_s,
        };
        Some(observer::run(&params.observer, &cx)?)
    } else {
        None
    };
    Ok(AnalyzeReport {
        params,
        continuous,
        discrete,
        paper_vs_model,
        observer,
    })
}

fn margins_cells(m: &Margins) -> [String; 3] {
    [
        m.gain_margin_db.map_or("∞".into(), |g| num(g, 3)),
        m.phase_margin_deg.map_or("-".into(), |p| num(p, 3)),
        m.delay_margin_s.map_or("-".into(), |d| num(d * 1e3, 3)),
    ]
}

fn plant_table(rs: &[PlantResult]) -> String {
    let rows: Vec<Vec<String>> = rs
        .iter()
        .map(|r| {
            let [gm, pm, dm] = margins_cells(&r.margins);
            let e2 = r
                .tracking_error
                .iter()
                .find(|(t, _)| (*t - 2.0).abs() < 1e-12)
                .map_or("-".into(), |x| num(x.1, 3));
            vec![
                r.index.map_or("nominal".into(), |i| format!("#{i}")),
                num(r.joint.inertia_kgm2 * 1e6, 4),
                num(r.joint.torque_constant_nm_per_a, 4),
                num(r.joint.viscous_damping_nms_per_rad * 1e5, 4),
                r.t_yr.rise_time_s.map_or("-".into(), |v| num(v, 3)),
                num(r.t_yr.overshoot_pct, 3),
                r.t_yr.settling_time_s.map_or(">hor".into(), |v| num(v, 3)),
                e2,
                num(r.t_ur.peak_abs, 3),
                num(r.t_ed.peak_abs, 3),
                gm,
                pm,
                dm,
            ]
        })
        .collect();
    render(
        &[
            "plant", "J(e-6)", "k_t", "k_b(e-5)", "rise s", "OS %", "ts2% s", "e(2s)", "u pk A", "ed pk",
            "GM dB", "PM °", "DM ms",
        ],
        &rows,
    )
}

impl Report for AnalyzeReport {
    fn text(&self) -> String {
        let p = &self.params;
        let mut s = format!(
            "Closed loop: K(s) = ({:?}) / ({:?}); current loop {:?}; discrete at {} µs (rtd-control Tustin realization, ZOH plant)\n\
             Nominal plant + {} random plants (±{} % on J, k_t, k_b, seed {}), horizon {} s\n\n",
            p.controller.numerator,
            p.controller.denominator,
            p.current_loop,
            p.period_us,
            p.random_plants,
            100.0 * p.uncertainty_rel,
            p.seed,
            p.horizon_s
        );
        s.push_str("Continuous:\n");
        s.push_str(&plant_table(&self.continuous));
        s.push_str(&format!("\nDiscrete ({} µs):\n", p.period_us));
        s.push_str(&plant_table(&self.discrete));
        for (label, rs) in [
            ("continuous, rad/s", &self.continuous),
            ("discrete, z", &self.discrete),
        ] {
            if let Some(n) = rs.iter().find(|r| r.index.is_none()) {
                let mut poles = n.poles.clone();
                poles.sort_by(|a, b| a.0.total_cmp(&b.0));
                let list: Vec<String> = poles
                    .iter()
                    .filter(|z| z.1 >= 0.0)
                    .map(|(re, im)| {
                        if *im == 0.0 {
                            format!("{re:.6}")
                        } else {
                            format!("{re:.6}±{im:.6}j")
                        }
                    })
                    .collect();
                s.push_str(&format!(
                    "\nClosed-loop poles, nominal ({label}): {}\n",
                    list.join(", ")
                ));
            }
        }
        s.push_str(
            "\nThe paper's statements and the model (nominal, continuous; [range over the random plants]):\n",
        );
        let rows: Vec<Vec<String>> = self
            .paper_vs_model
            .iter()
            .map(|c| vec![c.quantity.clone(), c.paper.clone(), c.model.clone()])
            .collect();
        s.push_str(&render(&["quantity", "paper", "model"], &rows));
        if let Some(o) = &self.observer {
            s.push_str(&o.text(p.period_us));
        }
        s
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        let series = |f: &dyn Fn(&Curves) -> &Vec<f64>, span: f64| {
            let mut out = Vec::new();
            let cut = |c: &Curves| ((span / c.dt) as usize + 1).min(f(c).len());
            for r in &self.continuous {
                let Some(c) = &r.curves else { continue };
                let v = &f(c)[..cut(c)];
                let stride = (v.len() / 2000).max(1);
                let pts: Vec<(f64, f64)> = v
                    .iter()
                    .enumerate()
                    .step_by(stride)
                    .map(|(k, x)| (k as f64 * c.dt, *x))
                    .collect();
                let name = if r.index.is_none() {
                    "nominal (continuous)".to_string()
                } else {
                    format!("_plant {}", r.index.unwrap_or(0))
                };
                out.push(Series::line(name, pts));
            }
            if let Some(c) = self.discrete.iter().find_map(|r| r.curves.as_ref()) {
                let v = &f(c)[..cut(c)];
                let stride = (v.len() / 2000).max(1);
                let pts = v
                    .iter()
                    .enumerate()
                    .step_by(stride)
                    .map(|(k, x)| (k as f64 * c.dt, *x))
                    .collect();
                out.push(Series::line(
                    format!("nominal (discrete {} µs)", self.params.period_us),
                    pts,
                ));
            }
            // Nominal first so it gets the first colour and the legend; random plants after.
            out.sort_by_key(|s| s.name.starts_with('_'));
            out
        };
        let mut panels = vec![
            Panel {
                title: "Step response of T_yr (r → θ)".into(),
                x_label: "t (s)".into(),
                y_label: "θ (rad)".into(),
                series: series(&|c| &c.y, self.params.plot_horizon_s),
            },
            Panel {
                title: "Step response of T_ur (r → i_q)".into(),
                x_label: "t (s)".into(),
                y_label: "i_q (A)".into(),
                series: series(&|c| &c.u, self.params.plot_horizon_s),
            },
            Panel {
                title: "Step response of T_ed (d → e)".into(),
                x_label: "t (s)".into(),
                y_label: "e (rad)".into(),
                series: series(&|c| &c.e, self.params.horizon_s),
            },
        ];
        if let Some(o) = &self.observer {
            panels.push(o.panel(f64::from(self.params.period_us) * 1e-6));
        }
        Some(panels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quick() -> AnalyzeParams {
        AnalyzeParams {
            random_plants: 2,
            horizon_s: 3.0,
            ..AnalyzeParams::default()
        }
    }

    #[test]
    fn nominal_loop_is_stable_and_tracks_with_zero_steady_state_error() {
        let r = run(quick()).unwrap();
        let n = &r.continuous[0];
        assert!(n.poles.iter().all(|p| p.0 < 0.0), "{:?}", n.poles);
        assert!(
            r.discrete[0]
                .poles
                .iter()
                .all(|p| (p.0 * p.0 + p.1 * p.1).sqrt() < 1.0)
        );
        // Plant integrator: T_yr(0) = 1 exactly. K_r has no integrator, so a constant input
        // disturbance leaves e = −1/K(0) = −2.414/95.88.
        assert!((n.t_yr.final_value - 1.0).abs() < 1e-9);
        assert!(
            (n.t_ed.final_value + 2.414 / 95.88).abs() < 1e-9,
            "{}",
            n.t_ed.final_value
        );
        // T_ur(0) = 1/G(0)... = 0 for a plant with an integrator.
        assert!(n.t_ur.final_value.abs() < 1e-9);
        assert_eq!(r.continuous.len(), 3);
    }

    #[test]
    fn discrete_loop_is_close_to_the_continuous_one_at_1_khz() {
        let r = run(quick()).unwrap();
        let (c, d) = (&r.continuous[0], &r.discrete[0]);
        let (rc, rd) = (c.t_yr.rise_time_s.unwrap(), d.t_yr.rise_time_s.unwrap());
        assert!((rc - rd).abs() < 0.02 * rc, "{rc} vs {rd}");
        assert!((c.t_ur.peak_abs - d.t_ur.peak_abs).abs() < 0.05 * c.t_ur.peak_abs);
    }

    #[test]
    fn random_plants_are_deterministic_per_seed() {
        let a = run(quick()).unwrap();
        let b = run(quick()).unwrap();
        assert_eq!(a.continuous[2].joint, b.continuous[2].joint);
        assert_eq!(a.continuous[2].t_yr, b.continuous[2].t_yr);
        assert_ne!(a.continuous[1].joint, a.continuous[2].joint);
    }

    #[test]
    fn delay_margin_shrinks_when_the_current_loop_delay_grows() {
        let short = run(AnalyzeParams {
            random_plants: 0,
            horizon_s: 2.0,
            current_loop: CurrentLoop::Ideal,
            ..AnalyzeParams::default()
        })
        .unwrap();
        let long = run(AnalyzeParams {
            random_plants: 0,
            horizon_s: 2.0,
            ..AnalyzeParams::default()
        })
        .unwrap();
        let (ds, dl) = (
            short.continuous[0].margins.delay_margin_s.unwrap(),
            long.continuous[0].margins.delay_margin_s.unwrap(),
        );
        assert!(
            (ds - dl - 5e-3).abs() < 1e-3 * ds.max(1e-3) + 1e-6,
            "{ds} vs {dl}"
        );
    }
}
