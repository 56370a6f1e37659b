//! `compensator`: the dive simulation, its convergence check, the model's Eq. 8, and the paper's numbers beside them.

use serde::Serialize;

use crate::cmd::Report;
use crate::compensator::{
    self, CompensatorParams, CompensatorWarning, Convergence, Dive, Eq8Form, QuasiStatic,
};
use crate::ode::Stats;
use crate::plot::{Panel, Series};
use crate::table::{num, render};

/// The paper's Δp at 1000 m (Eq. 9), Pa.
pub const PAPER_DELTA_P_PA: f64 = 0.01967e6;

/// The paper's Eq. 8 coefficients.
pub const PAPER_EQ8: Eq8Form = Eq8Form {
    slope_pa_s: 8000.0,
    amplitude_pa: 2.45e7,
    sigma_per_s: -1300.0,
    omega_rad_s: 9098.0,
    sin_ratio: 0.1429,
    offset_pa: 1.98e4,
};

/// Result of `joint-design compensator`.
#[derive(Debug, Serialize)]
pub struct CompensatorReport {
    /// The parameters used.
    pub params: CompensatorParams,
    /// Time to reach the target depth (s).
    pub dive_duration_s: f64,
    /// Oil pressure at the target depth (Pa, gauge).
    pub p_j_at_target_pa: f64,
    /// Δp = p_j − p_w at the target depth (Pa), from the integrator.
    pub delta_p_at_target_pa: f64,
    /// Piston displacement at the target depth (m).
    pub piston_at_target_m: f64,
    /// The same Δp from the closed-form quasi-static solution (Pa).
    pub delta_p_quasi_static_pa: f64,
    /// (k x₀ − m_c g)/S_r (Pa): the overpressure with the piston at neutral.
    pub delta_p_neutral_pa: f64,
    /// The paper's Eq. 9 value (Pa).
    pub delta_p_paper_pa: f64,
    /// Halving the tolerance.
    pub convergence: Convergence,
    /// The model's Eq. 8 coefficients.
    pub eq8_model: Eq8Form,
    /// The paper's Eq. 8 coefficients.
    pub eq8_paper: Eq8Form,
    /// The quasi-static solution.
    pub quasi_static: QuasiStatic,
    /// Integrator counters of the reported run.
    pub stats: Stats,
    /// Limits reached during the descent.
    pub warnings: Vec<CompensatorWarning>,
    #[serde(skip)]
    dive: Dive,
}

/// Runs the command.
///
/// # Errors
/// Invalid parameters or an integrator failure.
pub fn run(params: CompensatorParams) -> anyhow::Result<CompensatorReport> {
    let (dive, convergence) = compensator::convergence(&params)?;
    let end = *dive.end().ok_or_else(|| anyhow::anyhow!("empty trajectory"))?;
    let qs = compensator::quasi_static(&params);
    Ok(CompensatorReport {
        dive_duration_s: params.dive_duration_s(),
        p_j_at_target_pa: end.p_j_pa,
        delta_p_at_target_pa: end.delta_p_pa,
        piston_at_target_m: end.piston_m,
        delta_p_quasi_static_pa: qs.overpressure_at(end.t_s),
        delta_p_neutral_pa: params.neutral_overpressure_pa(),
        delta_p_paper_pa: PAPER_DELTA_P_PA,
        convergence,
        eq8_model: compensator::eq8_form(&params),
        eq8_paper: PAPER_EQ8,
        quasi_static: qs,
        stats: dive.stats,
        warnings: dive.warnings.clone(),
        params,
        dive,
    })
}

impl Report for CompensatorReport {
    fn text(&self) -> String {
        let mut s = format!(
            "Compensator over a dive to {} m at {} m/s ({} s), TR-BDF2, rtol {}\n\n",
            self.params.target_depth_m, self.params.heave_speed_m_s, self.dive_duration_s, self.params.rtol
        );
        let rows = vec![
            vec![
                "Δp at target (integrator)".into(),
                num(self.delta_p_at_target_pa, 6),
                "Pa".into(),
            ],
            vec![
                "Δp at target (closed-form quasi-static)".into(),
                num(self.delta_p_quasi_static_pa, 6),
                "Pa".into(),
            ],
            vec![
                "Δp paper (Eq. 9)".into(),
                num(self.delta_p_paper_pa, 4),
                "Pa".into(),
            ],
            vec![
                "(k x0 − m_c g)/S_r (piston at neutral)".into(),
                num(self.delta_p_neutral_pa, 6),
                "Pa".into(),
            ],
            vec!["p_j at target".into(), num(self.p_j_at_target_pa, 8), "Pa".into()],
            vec![
                "piston x at target".into(),
                num(self.piston_at_target_m, 4),
                "m".into(),
            ],
        ];
        s.push_str(&render(&["quantity", "value", "unit"], &rows));
        let c = &self.convergence;
        s.push_str(&format!(
            "\nConvergence: Δp(rtol) = {} Pa, Δp(rtol/2) = {} Pa, change {:.2e} ({} the 0.1 % limit)\n",
            num(c.delta_p_pa, 8),
            num(c.delta_p_half_tol_pa, 8),
            c.relative_change,
            if c.converged { "within" } else { "NOT within" }
        ));
        s.push_str(&format!(
            "Steps: {} accepted, {} rejected, {} LU factorizations\n\n",
            self.stats.accepted, self.stats.rejected, self.stats.factorizations
        ));
        s.push_str("Eq. 8: p_j(t) = slope·t + A·e^(σt)[cos ωt + r·sin ωt] + C\n");
        let (m, p) = (&self.eq8_model, &self.eq8_paper);
        let rows = vec![
            vec!["slope (Pa/s)".into(), num(p.slope_pa_s, 4), num(m.slope_pa_s, 6)],
            vec!["A (Pa)".into(), num(p.amplitude_pa, 3), num(m.amplitude_pa, 4)],
            vec!["σ (1/s)".into(), num(p.sigma_per_s, 4), num(m.sigma_per_s, 6)],
            vec!["ω (rad/s)".into(), num(p.omega_rad_s, 4), num(m.omega_rad_s, 6)],
            vec!["r".into(), num(p.sin_ratio, 4), num(m.sin_ratio, 4)],
            vec!["C (Pa)".into(), num(p.offset_pa, 3), num(m.offset_pa, 6)],
        ];
        s.push_str(&render(&["coefficient", "paper", "model"], &rows));
        s.push_str(
            "(A and r depend on the initial state; the model starts at rest at the surface equilibrium\n unless \
             initial_overpressure_pa is set. The paper does not state its initial state.)\n",
        );
        if self.warnings.is_empty() {
            s.push_str("\nNo limit reached (stroke, oil reserve, spring free length).\n");
        }
        for w in &self.warnings {
            let line = match *w {
                CompensatorWarning::StrokeExhausted { t_s, depth_m } => {
                    format!(
                        "WARNING: piston stroke exhausted at t = {} s, depth {} m\n",
                        num(t_s, 4),
                        num(depth_m, 4)
                    )
                }
                CompensatorWarning::OilReserveExhausted { t_s, depth_m } => {
                    format!(
                        "WARNING: oil reserve exhausted at t = {} s, depth {} m\n",
                        num(t_s, 4),
                        num(depth_m, 4)
                    )
                }
                CompensatorWarning::SpringSlack { t_s, depth_m } => format!(
                    "WARNING: spring at free length (no overpressure) at t = {} s, depth {} m\n",
                    num(t_s, 4),
                    num(depth_m, 4)
                ),
            };
            s.push_str(&line);
        }
        s
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        let pts = &self.dive.points;
        let col =
            |f: fn(&compensator::DivePoint) -> f64| pts.iter().map(|q| (q.t_s, f(q))).collect::<Vec<_>>();
        let early: Vec<(f64, f64)> = pts
            .iter()
            .take_while(|q| q.t_s <= 5e-3)
            .map(|q| (q.t_s * 1e3, q.delta_p_pa * 1e-3))
            .collect();
        let mut panels = vec![
            Panel {
                title: "Oil pressure p_j during the dive".into(),
                x_label: "t (s)".into(),
                y_label: "p_j (MPa)".into(),
                series: vec![Series::line("p_j (model)", col(|q| q.p_j_pa * 1e-6))],
            },
            Panel {
                title: "Overpressure Δp = p_j − p_w".into(),
                x_label: "t (s)".into(),
                y_label: "Δp (kPa)".into(),
                series: vec![
                    Series::line("model", col(|q| q.delta_p_pa * 1e-3)),
                    Series::line(
                        "paper Eq. 9 (at 1000 m)",
                        vec![
                            (0.0, PAPER_DELTA_P_PA * 1e-3),
                            (self.dive_duration_s, PAPER_DELTA_P_PA * 1e-3),
                        ],
                    ),
                ],
            },
            Panel {
                title: "Piston displacement x".into(),
                x_label: "t (s)".into(),
                y_label: "x (mm)".into(),
                series: vec![Series::line("x", col(|q| q.piston_m * 1e3))],
            },
        ];
        if early.len() > 2 {
            panels.push(Panel {
                title: "Start of the dive: the fast mode (integrator steps)".into(),
                x_label: "t (ms)".into(),
                y_label: "Δp (kPa)".into(),
                series: vec![Series::line("Δp", early)],
            });
        }
        Some(panels)
    }
}
