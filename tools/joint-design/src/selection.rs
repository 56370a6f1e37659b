//! Picking one point from a Pareto set, by a rule the user states.
//!
//! The paper picks δ* = 0.627 mm from its Pareto set without stating the rule. This module offers
//! three common rules, all on objective vectors that are minimized and normalized to [0, 1]:
//!
//! - [`Rule::Weights`]: minimize the weighted sum Σ ωᵢ fᵢ (the paper's f(δ) with its ω₁, ω₂, ω₃);
//! - [`Rule::Knee`]: the point farthest from the line through the front's two extreme points;
//! - [`Rule::Ideal`]: the point closest (Euclidean) to the ideal point (the per-objective minima).
//!
//! It also answers the inverse question for a given point: which non-negative weights make it the
//! weighted-sum optimum ([`stationary_weights`]). What it deliberately does not do: check
//! constraints (the caller passes only feasible points and re-checks the pick).

use serde::{Deserialize, Serialize};

/// A selection rule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum Rule {
    /// Minimize Σ ωᵢ fᵢ.
    Weights {
        /// ωᵢ ≥ 0, one per objective.
        weights: Vec<f64>,
    },
    /// Maximal distance from the line through the extremes.
    Knee,
    /// Minimal distance to the ideal point.
    Ideal,
}

/// Why no point was selected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SelectError {
    /// The set is empty.
    #[error("the Pareto set is empty")]
    Empty,
    /// The weights do not match the number of objectives, or are negative or all zero.
    #[error("need {0} non-negative weights, not all zero")]
    Weights(usize),
}

/// The selected point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pick {
    /// Index into the set.
    pub index: usize,
    /// The rule's score there (weighted sum, knee distance, or distance to ideal).
    pub score: f64,
}

/// The score of every point under `rule` (lower is better for weights and ideal, higher for knee).
///
/// # Errors
/// [`SelectError`] for an empty set or bad weights.
pub fn scores(points: &[Vec<f64>], rule: &Rule) -> Result<Vec<f64>, SelectError> {
    let first = points.first().ok_or(SelectError::Empty)?;
    let m = first.len();
    match rule {
        Rule::Weights { weights } => {
            if weights.len() != m
                || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0))
                || weights.iter().all(|w| *w == 0.0)
            {
                return Err(SelectError::Weights(m));
            }
            Ok(points
                .iter()
                .map(|p| p.iter().zip(weights).map(|(f, w)| f * w).sum())
                .collect())
        }
        Rule::Ideal => {
            let ideal: Vec<f64> = (0..m)
                .map(|k| points.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min))
                .collect();
            Ok(points.iter().map(|p| distance(p, &ideal)).collect())
        }
        Rule::Knee => {
            let (a, b) = extremes(points);
            Ok(points
                .iter()
                .map(|p| distance_to_line(p, &points[a], &points[b]))
                .collect())
        }
    }
}

/// Selects one point of `points` under `rule`.
///
/// # Errors
/// As [`scores`].
pub fn select(points: &[Vec<f64>], rule: &Rule) -> Result<Pick, SelectError> {
    let s = scores(points, rule)?;
    let better = |a: f64, b: f64| if matches!(rule, Rule::Knee) { a > b } else { a < b };
    let mut best = 0;
    for (i, v) in s.iter().enumerate() {
        if better(*v, s[best]) {
            best = i;
        }
    }
    Ok(Pick {
        index: best,
        score: s[best],
    })
}

/// The two per-objective minimizers that lie farthest apart.
fn extremes(points: &[Vec<f64>]) -> (usize, usize) {
    let m = points.first().map_or(0, Vec::len);
    let argmins: Vec<usize> = (0..m)
        .map(|k| {
            (0..points.len())
                .min_by(|&i, &j| points[i][k].total_cmp(&points[j][k]))
                .unwrap_or(0)
        })
        .collect();
    let mut best = (0, 0, -1.0);
    for &i in &argmins {
        for &j in &argmins {
            let d = distance(&points[i], &points[j]);
            if d > best.2 {
                best = (i, j, d);
            }
        }
    }
    (best.0, best.1)
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

fn distance_to_line(p: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let ab: Vec<f64> = b.iter().zip(a).map(|(x, y)| x - y).collect();
    let ap: Vec<f64> = p.iter().zip(a).map(|(x, y)| x - y).collect();
    let len2: f64 = ab.iter().map(|v| v * v).sum();
    if len2 == 0.0 {
        return distance(p, a);
    }
    let t: f64 = ap.iter().zip(&ab).map(|(x, y)| x * y).sum::<f64>() / len2;
    ap.iter()
        .zip(&ab)
        .map(|(x, y)| (x - t * y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Non-negative weights (summing to 1, one objective at weight 0) for which `x` is a stationary
/// minimum of the weighted sum of the 1-D objective curve `objectives(x)`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StationaryWeights {
    /// The weights.
    pub weights: Vec<f64>,
    /// Whether `x` is also the minimum over the whole `candidates` set (not only a local one).
    pub global_over_set: bool,
}

/// For a one-variable problem: which weight pairs (ωᵢ, ωⱼ, the rest 0) make the weighted sum
/// stationary with positive curvature at `x`? Derivatives by central differences with step `h`.
/// Each pair whose objective slopes have opposite signs gives one solution; `candidates` are the
/// x values to check globality against.
pub fn stationary_weights(
    objectives: &dyn Fn(f64) -> Vec<f64>,
    x: f64,
    h: f64,
    candidates: &[f64],
) -> Vec<StationaryWeights> {
    let (fm, f0, fp) = (objectives(x - h), objectives(x), objectives(x + h));
    let m = f0.len();
    let g: Vec<f64> = (0..m).map(|k| (fp[k] - fm[k]) / (2.0 * h)).collect();
    let c: Vec<f64> = (0..m).map(|k| (fp[k] - 2.0 * f0[k] + fm[k]) / (h * h)).collect();
    let mut out = Vec::new();
    for i in 0..m {
        for j in (i + 1)..m {
            if g[i] * g[j] >= 0.0 {
                continue;
            }
            let (wi, wj) = (g[j] / (g[j] - g[i]), -g[i] / (g[j] - g[i]));
            if wi * c[i] + wj * c[j] <= 0.0 {
                continue;
            }
            let mut w = vec![0.0; m];
            w[i] = wi;
            w[j] = wj;
            let score = |x: f64| objectives(x).iter().zip(&w).map(|(f, w)| f * w).sum::<f64>();
            let s0 = score(x);
            let global_over_set = candidates.iter().all(|&y| score(y) >= s0 - 1e-12);
            out.push(StationaryWeights {
                weights: w,
                global_over_set,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc() -> Vec<Vec<f64>> {
        // A convex front f2 = (1 − √f1)², knee near the middle.
        (0..=100)
            .map(|i| i as f64 / 100.0)
            .map(|f1: f64| vec![f1, (1.0 - f1.sqrt()).powi(2)])
            .collect()
    }

    #[test]
    fn weights_pick_the_tangent_point() {
        let p = arc();
        // Equal weights: minimize f1 + (1 − √f1)², stationary at √f1 = 1/2 → f1 = 0.25.
        let pick = select(
            &p,
            &Rule::Weights {
                weights: vec![1.0, 1.0],
            },
        )
        .unwrap();
        assert_eq!(pick.index, 25);
        let pick = select(
            &p,
            &Rule::Weights {
                weights: vec![1.0, 0.0],
            },
        )
        .unwrap();
        assert_eq!(pick.index, 0);
    }

    #[test]
    fn knee_and_ideal_pick_the_bulge() {
        let p = arc();
        // Symmetric front about f1 = f2: both rules pick f1 = f2 = 0.25.
        assert_eq!(select(&p, &Rule::Knee).unwrap().index, 25);
        assert_eq!(select(&p, &Rule::Ideal).unwrap().index, 25);
    }

    #[test]
    fn bad_weights_and_empty_sets_are_errors() {
        assert_eq!(select(&[], &Rule::Knee).unwrap_err(), SelectError::Empty);
        let p = arc();
        assert_eq!(
            select(&p, &Rule::Weights { weights: vec![1.0] }).unwrap_err(),
            SelectError::Weights(2)
        );
        assert_eq!(
            select(
                &p,
                &Rule::Weights {
                    weights: vec![-1.0, 2.0]
                }
            )
            .unwrap_err(),
            SelectError::Weights(2)
        );
    }

    #[test]
    fn stationary_weights_recover_the_tangent() {
        let obj = |x: f64| vec![x, (1.0 - x.sqrt()).powi(2)];
        let cands: Vec<f64> = (1..100).map(|i| i as f64 / 100.0).collect();
        let w = stationary_weights(&obj, 0.25, 1e-5, &cands);
        assert_eq!(w.len(), 1);
        assert!((w[0].weights[0] - 0.5).abs() < 1e-6, "{:?}", w);
        assert!(w[0].global_over_set);
    }
}
