//! `seal`: indicators, normalization, NSGA-II Pareto set, the selected interference, and the paper's δ* = 0.627 mm beside it.

use serde::{Deserialize, Serialize};

use crate::cmd::Report;
use crate::nsga2::{self, Nsga2Settings, Problem};
use crate::plot::{Panel, Series};
use crate::seal::{Indicators, Normalization, Normalized, Seal, SealParams};
use crate::selection::{self, Rule, StationaryWeights};
use crate::table::{num, render};

/// The paper's chosen interference (m).
pub const PAPER_DELTA_M: f64 = 0.627e-3;

/// The paper's normalization constants (Eq. 25): (min, span) of p_c (Pa), |q| (m³/s), Q (W).
pub const PAPER_NORMALIZATION: [(f64, f64); 3] = [(0.81e7, 1.17e7), (2.29e-8, 0.095e-8), (0.11, 1.52)];

/// Parameters of `joint-design seal`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SealCommandParams {
    /// The seal and the problem's bounds and constraints.
    pub seal: SealParams,
    /// The optimizer.
    pub nsga2: Nsga2Settings,
    /// The rule that picks one point of the Pareto set.
    pub selection: SelectionParams,
}

/// The selection rule and the weights the weighted-sum rule and the comparison use.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelectionParams {
    /// `"weights"`, `"knee"` or `"ideal"`. Default: `"knee"` (the paper states none).
    pub rule: RuleName,
    /// ω₁, ω₂, ω₃ of f(δ) = ω₁ p'_c − ω₂ |q'| + ω₃ Q'. Default: equal.
    pub weights: [f64; 3],
}

/// Names of the rules in the parameter file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RuleName {
    /// Weighted sum with `weights`.
    Weights,
    /// Knee of the front.
    Knee,
    /// Closest to the ideal point.
    Ideal,
}

impl Default for SelectionParams {
    fn default() -> Self {
        Self {
            rule: RuleName::Knee,
            weights: [1.0 / 3.0; 3],
        }
    }
}

impl SelectionParams {
    fn rule(&self, name: RuleName) -> Rule {
        match name {
            RuleName::Weights => Rule::Weights {
                weights: self.weights.to_vec(),
            },
            RuleName::Knee => Rule::Knee,
            RuleName::Ideal => Rule::Ideal,
        }
    }
}

/// The optimization problem on δ: minimize [p'_c, 1 − |q'|, Q'] subject to Eq. 26.
struct SealProblem<'a> {
    seal: &'a Seal,
    norm: Normalization,
}

impl SealProblem<'_> {
    fn objectives_at(&self, delta_m: f64) -> Vec<f64> {
        let n = self.seal.normalized(&self.norm, delta_m);
        vec![n.contact_pressure, 1.0 - n.pumping, n.heat]
    }
}

impl Problem for SealProblem<'_> {
    fn bounds(&self) -> Vec<(f64, f64)> {
        let p = self.seal.params();
        vec![(p.delta_min_m, p.delta_max_m)]
    }
    fn objectives(&self, x: &[f64]) -> Vec<f64> {
        self.objectives_at(x.first().copied().unwrap_or(f64::NAN))
    }
    fn violation(&self, x: &[f64]) -> f64 {
        self.seal
            .violations(x.first().copied().unwrap_or(f64::NAN))
            .iter()
            .sum()
    }
}

/// One point of interest with its indicators, normalized values and constraint checks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Point {
    /// The indicators.
    pub indicators: Indicators,
    /// The normalized indicators.
    pub normalized: Normalized,
    /// f(δ) = ω₁ p'_c − ω₂ |q'| + ω₃ Q' with the configured weights.
    pub weighted_objective: f64,
    /// p_c > Δp.
    pub static_seal_ok: bool,
    /// |q| > the minimum pumping rate.
    pub dynamic_seal_ok: bool,
}

/// Where a point sits under one rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RuleStanding {
    /// The rule.
    pub rule: RuleName,
    /// δ the rule picks (m).
    pub picked_delta_m: f64,
    /// The rule's score at the paper's δ*.
    pub paper_score: f64,
    /// The rule's score at its pick.
    pub picked_score: f64,
    /// Fraction of the Pareto set the rule ranks better than the paper's δ* (0 = δ* is the pick).
    pub fraction_better_than_paper: f64,
}

/// Result of `joint-design seal`.
#[derive(Debug, Serialize)]
pub struct SealReport {
    /// The parameters used.
    pub params: SealCommandParams,
    /// Composite modulus E (Pa).
    pub composite_modulus_pa: f64,
    /// Viscosity at the seal (Pa·s).
    pub viscosity_pa_s: f64,
    /// The static-seal threshold Δp (Pa) and where it came from.
    pub overpressure_pa: f64,
    /// `"parameter"` or `"compensator model"`.
    pub overpressure_source: &'static str,
    /// Normalization constants from the model.
    pub normalization: Normalization,
    /// Size of the feasible first front.
    pub pareto_size: usize,
    /// Smallest and largest δ in the Pareto set (m).
    pub pareto_delta_range_m: (f64, f64),
    /// Function evaluations.
    pub evaluations: usize,
    /// The rule used.
    pub rule: RuleName,
    /// The selected point, constraints checked.
    pub selected: Point,
    /// The paper's δ* = 0.627 mm under the same checks.
    pub paper_point: Point,
    /// Each rule's pick and the paper's standing under it.
    pub standings: Vec<RuleStanding>,
    /// Weights that make the paper's δ* the weighted-sum optimum (pairs, third weight 0).
    pub weights_selecting_paper: Vec<StationaryWeights>,
    #[serde(skip)]
    pareto: Vec<f64>,
    #[serde(skip)]
    seal: Option<Seal>,
}

/// Runs the command. `overpressure_from_model` is Δp at the target depth from the compensator,
/// used when the parameters give none.
///
/// # Errors
/// Invalid parameters, a non-monotonic indicator, an optimizer or selection failure, or an empty
/// feasible set.
pub fn run(params: SealCommandParams, overpressure_from_model: f64) -> anyhow::Result<SealReport> {
    let (dp, source) = match params.seal.overpressure_pa {
        Some(v) => (v, "parameter"),
        None => (overpressure_from_model, "compensator model"),
    };
    let seal = Seal::new(params.seal.clone(), dp)?;
    let norm = seal.normalization()?;
    let problem = SealProblem { seal: &seal, norm };
    let result = nsga2::run(&problem, &params.nsga2)?;
    let set = result.pareto_set();
    if set.is_empty() {
        anyhow::bail!(
            "no feasible interference in [{}, {}] m",
            params.seal.delta_min_m,
            params.seal.delta_max_m
        );
    }
    let deltas: Vec<f64> = set.iter().map(|i| i.x[0]).collect();
    let objs: Vec<Vec<f64>> = set.iter().map(|i| i.f.clone()).collect();
    let sel = &params.selection;
    let pick = selection::select(&objs, &sel.rule(sel.rule))?;
    let point = |delta: f64| {
        let ind = seal.indicators(delta);
        let n = seal.normalized(&norm, delta);
        let w = sel.weights;
        Point {
            indicators: ind,
            normalized: n,
            weighted_objective: w[0] * n.contact_pressure - w[1] * n.pumping + w[2] * n.heat,
            static_seal_ok: ind.contact_pressure_pa > dp,
            dynamic_seal_ok: ind.pumping_m3_s.abs() > params.seal.min_pumping_m3_s,
        }
    };
    let mut standings = Vec::new();
    for name in [RuleName::Weights, RuleName::Knee, RuleName::Ideal] {
        let rule = sel.rule(name);
        let mut with_paper = objs.clone();
        with_paper.push(problem.objectives_at(PAPER_DELTA_M));
        let scores = selection::scores(&with_paper, &rule)?;
        let p = selection::select(&objs, &rule)?;
        let paper_score = scores[scores.len() - 1];
        let better = scores[..objs.len()]
            .iter()
            .filter(|s| {
                if name == RuleName::Knee {
                    **s > paper_score
                } else {
                    **s < paper_score
                }
            })
            .count();
        standings.push(RuleStanding {
            rule: name,
            picked_delta_m: deltas[p.index],
            paper_score,
            picked_score: p.score,
            fraction_better_than_paper: better as f64 / objs.len() as f64,
        });
    }
    let obj = |d: f64| problem.objectives_at(d);
    let weights_selecting_paper = selection::stationary_weights(&obj, PAPER_DELTA_M, 1e-7, &deltas);
    let (lo, hi) = (deltas[0], deltas[deltas.len() - 1]);
    Ok(SealReport {
        composite_modulus_pa: seal.modulus_pa(),
        viscosity_pa_s: seal.viscosity_pa_s(),
        overpressure_pa: dp,
        overpressure_source: source,
        normalization: norm,
        pareto_size: set.len(),
        pareto_delta_range_m: (lo, hi),
        evaluations: result.evaluations,
        rule: sel.rule,
        selected: point(deltas[pick.index]),
        paper_point: point(PAPER_DELTA_M),
        standings,
        weights_selecting_paper,
        pareto: deltas,
        params,
        seal: Some(seal),
    })
}

fn rule_name(r: RuleName) -> &'static str {
    match r {
        RuleName::Weights => "weights",
        RuleName::Knee => "knee",
        RuleName::Ideal => "ideal",
    }
}

impl Report for SealReport {
    fn text(&self) -> String {
        let mut s = format!(
            "Rotary lip seal: E = {} MPa, μ(oil at {} MPa) = {} Pa·s, static-seal threshold Δp = {} Pa ({})\n\n",
            num(self.composite_modulus_pa * 1e-6, 4),
            num(self.params.seal.oil_pressure_pa * 1e-6, 3),
            num(self.viscosity_pa_s, 4),
            num(self.overpressure_pa, 5),
            self.overpressure_source
        );
        s.push_str("Normalization over δ ∈ [0.2, 1.2] mm (Eq. 25):\n");
        let n = &self.normalization;
        let spans = [
            ("p_c (Pa)", n.contact_pressure_pa),
            ("|q| (m³/s)", n.pumping_abs_m3_s),
            ("Q (W)", n.heat_w),
        ];
        let rows: Vec<Vec<String>> = spans
            .iter()
            .zip(PAPER_NORMALIZATION)
            .map(|((name, sp), (pmin, pspan))| {
                vec![
                    (*name).into(),
                    num(pmin, 3),
                    num(pspan, 3),
                    num(sp.min, 4),
                    num(sp.max - sp.min, 4),
                ]
            })
            .collect();
        s.push_str(&render(
            &["indicator", "paper min", "paper span", "model min", "model span"],
            &rows,
        ));
        s.push_str(&format!(
            "\nNSGA-II: population {}, {} generations, seed {}, {} evaluations; Pareto set: {} points, δ from {} to {} mm\n",
            self.params.nsga2.population,
            self.params.nsga2.generations,
            self.params.nsga2.seed,
            self.evaluations,
            self.pareto_size,
            num(self.pareto_delta_range_m.0 * 1e3, 4),
            num(self.pareto_delta_range_m.1 * 1e3, 4)
        ));
        s.push_str(
            "(all three indicators are monotonic in δ, so every feasible δ is Pareto-optimal: the choice is the rule's)\n\n",
        );
        let row = |label: &str, p: &Point| {
            vec![
                label.to_string(),
                num(p.indicators.delta_m * 1e3, 4),
                num(p.indicators.contact_pressure_pa, 4),
                num(p.indicators.pumping_m3_s, 4),
                num(p.indicators.heat_w, 4),
                format!(
                    "{:.3}/{:.3}/{:.3}",
                    p.normalized.contact_pressure, p.normalized.pumping, p.normalized.heat
                ),
                format!("{:.4}", p.weighted_objective),
                format!(
                    "{}",
                    if p.static_seal_ok && p.dynamic_seal_ok {
                        "met"
                    } else {
                        "VIOLATED"
                    }
                ),
            ]
        };
        let w = self.params.selection.weights;
        s.push_str(&format!(
            "Selected by rule '{}' (weights ω = {:.3}, {:.3}, {:.3}):\n",
            rule_name(self.rule),
            w[0],
            w[1],
            w[2]
        ));
        s.push_str(&render(
            &[
                "point",
                "δ (mm)",
                "p_c (Pa)",
                "q (m³/s)",
                "Q (W)",
                "p'_c/|q'|/Q'",
                "f(δ)",
                "constraints",
            ],
            &[
                row("selected", &self.selected),
                row("paper δ*", &self.paper_point),
            ],
        ));
        s.push_str("\nWhere the paper's δ* = 0.627 mm sits under each rule:\n");
        let rows: Vec<Vec<String>> = self
            .standings
            .iter()
            .map(|st| {
                vec![
                    rule_name(st.rule).into(),
                    num(st.picked_delta_m * 1e3, 4),
                    format!("{:.4}", st.picked_score),
                    format!("{:.4}", st.paper_score),
                    format!("{:.0} %", 100.0 * st.fraction_better_than_paper),
                ]
            })
            .collect();
        s.push_str(&render(
            &[
                "rule",
                "picks δ (mm)",
                "score there",
                "score at δ*",
                "set ranked above δ*",
            ],
            &rows,
        ));
        s.push_str(
            "(weights score = f(δ) + ω₂, on the objectives p'_c, 1 − |q'|, Q'; knee: larger is better)\n",
        );
        if self.weights_selecting_paper.is_empty() {
            s.push_str("No non-negative weight pair makes δ* a weighted-sum minimum.\n");
        }
        for sw in &self.weights_selecting_paper {
            s.push_str(&format!(
                "δ* is a weighted-sum minimum for ω = ({:.3}, {:.3}, {:.3}){}\n",
                sw.weights[0],
                sw.weights[1],
                sw.weights[2],
                if sw.global_over_set {
                    " (the global one over the Pareto set)"
                } else {
                    " (local only)"
                }
            ));
        }
        s
    }

    fn panels(&self) -> Option<Vec<Panel>> {
        let seal = self.seal.as_ref()?;
        let p = &self.params.seal;
        let grid: Vec<f64> = (0..=200)
            .map(|i| p.delta_min_m + (p.delta_max_m - p.delta_min_m) * f64::from(i) / 200.0)
            .collect();
        let curve = |f: &dyn Fn(&Indicators) -> f64| {
            grid.iter()
                .map(|&d| (d * 1e3, f(&seal.indicators(d))))
                .collect::<Vec<_>>()
        };
        let mark =
            |delta: f64, f: &dyn Fn(&Indicators) -> f64| vec![(delta * 1e3, f(&seal.indicators(delta)))];
        let sel = self.selected.indicators.delta_m;
        let with_marks = |name: &str, f: &dyn Fn(&Indicators) -> f64| {
            vec![
                Series::line(name, curve(f)),
                Series::scatter("selected", mark(sel, f)),
                Series::scatter("paper δ* = 0.627 mm", mark(PAPER_DELTA_M, f)),
            ]
        };
        let norm = &self.normalization;
        let normalized = |f: &dyn Fn(&Normalized) -> f64| {
            grid.iter()
                .map(|&d| (d * 1e3, f(&seal.normalized(norm, d))))
                .collect::<Vec<_>>()
        };
        let front: Vec<(f64, f64)> = self
            .pareto
            .iter()
            .map(|&d| seal.normalized(norm, d))
            .map(|n| (n.pumping, n.heat))
            .collect();
        let sn = self.selected.normalized;
        let pn = self.paper_point.normalized;
        Some(vec![
            Panel {
                title: "Contact pressure p_c(δ)".into(),
                x_label: "δ (mm)".into(),
                y_label: "p_c (Pa)".into(),
                series: with_marks("p_c", &|i| i.contact_pressure_pa),
            },
            Panel {
                title: "Pumping rate |q(δ)|".into(),
                x_label: "δ (mm)".into(),
                y_label: "|q| (m³/s)".into(),
                series: with_marks("|q|", &|i| i.pumping_m3_s.abs()),
            },
            Panel {
                title: "Frictional heat Q(δ)".into(),
                x_label: "δ (mm)".into(),
                y_label: "Q (W)".into(),
                series: with_marks("Q", &|i| i.heat_w),
            },
            Panel {
                title: "Normalized indicators (Eq. 25)".into(),
                x_label: "δ (mm)".into(),
                y_label: "normalized".into(),
                series: vec![
                    Series::line("p'_c", normalized(&|n| n.contact_pressure)),
                    Series::line("|q'|", normalized(&|n| n.pumping)),
                    Series::line("Q'", normalized(&|n| n.heat)),
                ],
            },
            Panel {
                title: "Pareto set (NSGA-II), projected on |q'| and Q'".into(),
                x_label: "|q'| (maximize)".into(),
                y_label: "Q' (minimize)".into(),
                series: vec![
                    Series::scatter("Pareto set", front),
                    Series::scatter("selected", vec![(sn.pumping, sn.heat)]),
                    Series::scatter("paper δ*", vec![(pn.pumping, pn.heat)]),
                ],
            },
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_default(rule: RuleName) -> SealReport {
        let params = SealCommandParams {
            selection: SelectionParams {
                rule,
                ..SelectionParams::default()
            },
            nsga2: Nsga2Settings {
                population: 40,
                generations: 40,
                ..Nsga2Settings::default()
            },
            ..SealCommandParams::default()
        };
        run(params, 19_540.0).unwrap()
    }

    #[test]
    fn whole_range_is_pareto_optimal_and_constraints_hold() {
        let r = run_default(RuleName::Knee);
        assert_eq!(r.pareto_size, 40);
        assert!(
            r.pareto_delta_range_m.0 < 0.21e-3 && r.pareto_delta_range_m.1 > 1.19e-3,
            "{:?}",
            r.pareto_delta_range_m
        );
        assert!(r.selected.static_seal_ok && r.selected.dynamic_seal_ok);
        assert!(r.paper_point.static_seal_ok && r.paper_point.dynamic_seal_ok);
    }

    #[test]
    fn equal_weights_pick_the_lower_bound() {
        // paper-notes: with equal weights the weighted sum is minimal at the 0.2 mm bound.
        let r = run_default(RuleName::Weights);
        assert!(
            r.selected.indicators.delta_m < 0.21e-3,
            "{}",
            r.selected.indicators.delta_m
        );
    }

    #[test]
    fn a_binding_constraint_moves_the_pick() {
        let mut params = SealCommandParams {
            selection: SelectionParams {
                rule: RuleName::Weights,
                ..SelectionParams::default()
            },
            nsga2: Nsga2Settings {
                population: 40,
                generations: 40,
                ..Nsga2Settings::default()
            },
            ..SealCommandParams::default()
        };
        params.seal.min_pumping_m3_s = 2.35e-8;
        let r = run(params, 19_540.0).unwrap();
        assert!(r.selected.dynamic_seal_ok);
        assert!(r.pareto_delta_range_m.0 > 0.5e-3, "{:?}", r.pareto_delta_range_m);
        // The pick sits on the constraint boundary (|q| just above 2.35e-8).
        assert!(
            r.selected.indicators.pumping_m3_s.abs() < 2.36e-8,
            "{:?}",
            r.selected
        );
    }

    #[test]
    fn paper_point_is_explained_by_some_weights() {
        let r = run_default(RuleName::Knee);
        assert!(!r.weights_selecting_paper.is_empty());
        for w in &r.weights_selecting_paper {
            assert!((w.weights.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
    }
}
