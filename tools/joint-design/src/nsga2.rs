//! NSGA-II (Deb, Pratap, Agarwal, Meyarivan 2002, IEEE TEC 6(2)) for box-bounded real variables
//! with constraints.
//!
//! - fast non-dominated sorting into fronts, crowding distance within a front;
//! - constraint-domination (Deb 2000): a feasible solution beats an infeasible one, of two
//!   infeasible ones the smaller total violation wins, of two feasible ones Pareto dominance;
//! - binary tournament on (rank, crowding), simulated binary crossover (SBX) and polynomial
//!   mutation (Deb & Agrawal), elitist (μ + λ) survival;
//! - seeded (`rand_pcg::Pcg64`): the same seed gives the same population, bit for bit.
//!
//! All objectives are minimized. What it deliberately does not do: pick one solution from the
//! front (that is [`crate::selection`]), or handle discrete variables.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// The problem: variable bounds, objectives, constraint violation.
pub trait Problem {
    /// Lower and upper bound of each variable.
    fn bounds(&self) -> Vec<(f64, f64)>;
    /// The objectives at `x` (all minimized).
    fn objectives(&self, x: &[f64]) -> Vec<f64>;
    /// Total constraint violation at `x`: 0 when feasible, > 0 otherwise.
    fn violation(&self, x: &[f64]) -> f64;
}

/// Algorithm settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Nsga2Settings {
    /// Population size (even, ≥ 4).
    pub population: usize,
    /// Generations.
    pub generations: usize,
    /// Crossover probability per pair.
    pub crossover_probability: f64,
    /// SBX distribution index η_c.
    pub crossover_eta: f64,
    /// Mutation probability per variable; `None`: 1 / number of variables.
    pub mutation_probability: Option<f64>,
    /// Polynomial-mutation distribution index η_m.
    pub mutation_eta: f64,
    /// RNG seed.
    pub seed: u64,
}

impl Default for Nsga2Settings {
    fn default() -> Self {
        Self {
            population: 100,
            generations: 200,
            crossover_probability: 0.9,
            crossover_eta: 15.0,
            mutation_probability: None,
            mutation_eta: 20.0,
            seed: 7,
        }
    }
}

/// Invalid settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Nsga2Error {
    /// The population must be even and at least 4 (the value given).
    #[error("population must be even and >= 4 (got {0})")]
    Population(usize),
    /// The problem has no variables or an empty/invalid bound.
    #[error("invalid variable bounds")]
    Bounds,
}

/// One evaluated solution.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Individual {
    /// Variables.
    pub x: Vec<f64>,
    /// Objectives (minimized).
    pub f: Vec<f64>,
    /// Total constraint violation (0 = feasible).
    pub violation: f64,
    /// Non-domination rank (0 = first front).
    pub rank: usize,
    /// Crowding distance within its front (∞ at the front's extremes).
    pub crowding: f64,
}

impl Individual {
    /// Whether all constraints hold.
    pub fn feasible(&self) -> bool {
        self.violation == 0.0
    }
}

/// Constraint-domination: does `a` dominate `b`?
pub fn constrained_dominates(a: &Individual, b: &Individual) -> bool {
    match (a.feasible(), b.feasible()) {
        (true, false) => true,
        (false, true) => false,
        (false, false) => a.violation < b.violation,
        (true, true) => dominates(&a.f, &b.f),
    }
}

/// Pareto dominance for minimization: `a` no worse everywhere and better somewhere.
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    let mut better = false;
    for (x, y) in a.iter().zip(b) {
        if x > y {
            return false;
        }
        if x < y {
            better = true;
        }
    }
    better
}

/// Fast non-dominated sort under constraint-domination: sets `rank` and returns the fronts as
/// index lists, best first.
pub fn non_dominated_sort(pop: &mut [Individual]) -> Vec<Vec<usize>> {
    let n = pop.len();
    let mut dominated_by_me: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut count = vec![0usize; n];
    for i in 0..n {
        for j in (i + 1)..n {
            if constrained_dominates(&pop[i], &pop[j]) {
                dominated_by_me[i].push(j);
                count[j] += 1;
            } else if constrained_dominates(&pop[j], &pop[i]) {
                dominated_by_me[j].push(i);
                count[i] += 1;
            }
        }
    }
    let mut fronts = Vec::new();
    let mut current: Vec<usize> = (0..n).filter(|&i| count[i] == 0).collect();
    let mut rank = 0;
    while !current.is_empty() {
        let mut next = Vec::new();
        for &i in &current {
            pop[i].rank = rank;
            for &j in &dominated_by_me[i] {
                count[j] -= 1;
                if count[j] == 0 {
                    next.push(j);
                }
            }
        }
        fronts.push(current);
        current = next;
        rank += 1;
    }
    fronts
}

/// Sets the crowding distance of the members of one front.
pub fn crowding_distance(pop: &mut [Individual], front: &[usize]) {
    for &i in front {
        pop[i].crowding = 0.0;
    }
    let Some(&first) = front.first() else { return };
    let m = pop[first].f.len();
    for k in 0..m {
        let mut idx = front.to_vec();
        idx.sort_by(|&a, &b| pop[a].f[k].total_cmp(&pop[b].f[k]));
        let (lo, hi) = (pop[idx[0]].f[k], pop[idx[idx.len() - 1]].f[k]);
        pop[idx[0]].crowding = f64::INFINITY;
        pop[idx[idx.len() - 1]].crowding = f64::INFINITY;
        if hi > lo {
            for w in 1..idx.len().saturating_sub(1) {
                let gap = (pop[idx[w + 1]].f[k] - pop[idx[w - 1]].f[k]) / (hi - lo);
                pop[idx[w]].crowding += gap;
            }
        }
    }
}

/// The crowded-comparison operator: lower rank, then larger crowding distance.
fn crowded_better(a: &Individual, b: &Individual) -> bool {
    a.rank < b.rank || (a.rank == b.rank && a.crowding > b.crowding)
}

/// The result of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Nsga2Result {
    /// The final population, ranked.
    pub population: Vec<Individual>,
    /// Function evaluations.
    pub evaluations: usize,
}

impl Nsga2Result {
    /// The feasible members of the first front, sorted by the first variable.
    pub fn pareto_set(&self) -> Vec<&Individual> {
        let mut v: Vec<&Individual> = self
            .population
            .iter()
            .filter(|i| i.rank == 0 && i.feasible())
            .collect();
        v.sort_by(|a, b| a.x[0].total_cmp(&b.x[0]));
        v
    }
}

/// Runs NSGA-II on `problem`.
///
/// # Errors
/// [`Nsga2Error`] for an odd or too small population, or invalid bounds.
pub fn run<P: Problem>(problem: &P, s: &Nsga2Settings) -> Result<Nsga2Result, Nsga2Error> {
    if s.population < 4 || !s.population.is_multiple_of(2) {
        return Err(Nsga2Error::Population(s.population));
    }
    let bounds = problem.bounds();
    if bounds.is_empty()
        || bounds
            .iter()
            .any(|(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo < hi))
    {
        return Err(Nsga2Error::Bounds);
    }
    let mut rng = Pcg64::seed_from_u64(s.seed);
    let pm = s.mutation_probability.unwrap_or(1.0 / bounds.len() as f64);
    let mut evaluations = 0;
    let mut eval = |x: Vec<f64>| {
        evaluations += 1;
        Individual {
            f: problem.objectives(&x),
            violation: problem.violation(&x),
            x,
            rank: 0,
            crowding: 0.0,
        }
    };
    let mut pop: Vec<Individual> = (0..s.population)
        .map(|_| eval(bounds.iter().map(|&(lo, hi)| rng.random_range(lo..=hi)).collect()))
        .collect();
    rank_and_crowd(&mut pop);
    for _ in 0..s.generations {
        let mut offspring = Vec::with_capacity(s.population);
        while offspring.len() < s.population {
            let a = tournament(&pop, &mut rng);
            let b = tournament(&pop, &mut rng);
            let (mut c1, mut c2) = (pop[a].x.clone(), pop[b].x.clone());
            if rng.random::<f64>() < s.crossover_probability {
                sbx(&mut c1, &mut c2, &bounds, s.crossover_eta, &mut rng);
            }
            polynomial_mutation(&mut c1, &bounds, pm, s.mutation_eta, &mut rng);
            polynomial_mutation(&mut c2, &bounds, pm, s.mutation_eta, &mut rng);
            offspring.push(eval(c1));
            offspring.push(eval(c2));
        }
        pop.extend(offspring);
        let fronts = non_dominated_sort(&mut pop);
        let mut keep = Vec::with_capacity(s.population);
        for front in &fronts {
            crowding_distance(&mut pop, front);
            if keep.len() + front.len() <= s.population {
                keep.extend_from_slice(front);
            } else {
                let mut rest = front.clone();
                rest.sort_by(|&a, &b| pop[b].crowding.total_cmp(&pop[a].crowding));
                keep.extend(rest.into_iter().take(s.population - keep.len()));
                break;
            }
        }
        keep.sort_unstable();
        let mut next = Vec::with_capacity(s.population);
        for (i, ind) in pop.into_iter().enumerate() {
            if keep.binary_search(&i).is_ok() {
                next.push(ind);
            }
        }
        pop = next;
        rank_and_crowd(&mut pop);
    }
    Ok(Nsga2Result {
        population: pop,
        evaluations,
    })
}

fn rank_and_crowd(pop: &mut [Individual]) {
    let fronts = non_dominated_sort(pop);
    for front in &fronts {
        crowding_distance(pop, front);
    }
}

fn tournament(pop: &[Individual], rng: &mut Pcg64) -> usize {
    let a = rng.random_range(0..pop.len());
    let b = rng.random_range(0..pop.len());
    if crowded_better(&pop[b], &pop[a]) { b } else { a }
}

/// Simulated binary crossover with bounds (Deb & Agrawal 1995; the bounded form of Deb's NSGA-II code).
fn sbx(c1: &mut [f64], c2: &mut [f64], bounds: &[(f64, f64)], eta: f64, rng: &mut Pcg64) {
    for (k, &(lo, hi)) in bounds.iter().enumerate() {
        if rng.random::<f64>() > 0.5 || (c1[k] - c2[k]).abs() < 1e-14 * (hi - lo) {
            continue;
        }
        let (y1, y2) = if c1[k] < c2[k] {
            (c1[k], c2[k])
        } else {
            (c2[k], c1[k])
        };
        let u: f64 = rng.random();
        let spread = |beta: f64| {
            let alpha = 2.0 - beta.powf(-(eta + 1.0));
            if u <= 1.0 / alpha {
                (u * alpha).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
            }
        };
        let bq1 = spread(1.0 + 2.0 * (y1 - lo) / (y2 - y1));
        let bq2 = spread(1.0 + 2.0 * (hi - y2) / (y2 - y1));
        let n1 = (0.5 * ((y1 + y2) - bq1 * (y2 - y1))).clamp(lo, hi);
        let n2 = (0.5 * ((y1 + y2) + bq2 * (y2 - y1))).clamp(lo, hi);
        if rng.random::<bool>() {
            c1[k] = n2;
            c2[k] = n1;
        } else {
            c1[k] = n1;
            c2[k] = n2;
        }
    }
}

/// Polynomial mutation with bounds (Deb & Goyal 1996).
fn polynomial_mutation(x: &mut [f64], bounds: &[(f64, f64)], pm: f64, eta: f64, rng: &mut Pcg64) {
    for (k, &(lo, hi)) in bounds.iter().enumerate() {
        if rng.random::<f64>() >= pm {
            continue;
        }
        let (d1, d2) = ((x[k] - lo) / (hi - lo), (hi - x[k]) / (hi - lo));
        let u: f64 = rng.random();
        let p = 1.0 / (eta + 1.0);
        let dq = if u < 0.5 {
            (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0)).powf(p) - 1.0
        } else {
            1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0)).powf(p)
        };
        x[k] = (x[k] + dq * (hi - lo)).clamp(lo, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Schaffer's problem: f1 = x², f2 = (x − 2)², Pareto set x ∈ [0, 2].
    struct Schaffer;
    impl Problem for Schaffer {
        fn bounds(&self) -> Vec<(f64, f64)> {
            vec![(-10.0, 10.0)]
        }
        fn objectives(&self, x: &[f64]) -> Vec<f64> {
            vec![x[0] * x[0], (x[0] - 2.0).powi(2)]
        }
        fn violation(&self, _x: &[f64]) -> f64 {
            0.0
        }
    }

    /// Schaffer with the constraint x ≥ 1.5.
    struct Constrained;
    impl Problem for Constrained {
        fn bounds(&self) -> Vec<(f64, f64)> {
            vec![(-10.0, 10.0)]
        }
        fn objectives(&self, x: &[f64]) -> Vec<f64> {
            Schaffer.objectives(x)
        }
        fn violation(&self, x: &[f64]) -> f64 {
            (1.5 - x[0]).max(0.0)
        }
    }

    fn ind(f: &[f64], violation: f64) -> Individual {
        Individual {
            x: vec![0.0],
            f: f.to_vec(),
            violation,
            rank: 0,
            crowding: 0.0,
        }
    }

    #[test]
    fn dominance_and_constraint_domination() {
        assert!(dominates(&[1.0, 1.0], &[1.0, 2.0]));
        assert!(!dominates(&[1.0, 2.0], &[1.0, 2.0]));
        assert!(!dominates(&[0.0, 3.0], &[1.0, 2.0]));
        assert!(constrained_dominates(
            &ind(&[9.0, 9.0], 0.0),
            &ind(&[0.0, 0.0], 0.1)
        ));
        assert!(constrained_dominates(
            &ind(&[9.0, 9.0], 0.1),
            &ind(&[0.0, 0.0], 0.2)
        ));
        assert!(!constrained_dominates(
            &ind(&[0.0, 0.0], 0.2),
            &ind(&[9.0, 9.0], 0.1)
        ));
    }

    #[test]
    fn sorting_finds_fronts_and_crowding_marks_extremes() {
        let mut pop = vec![
            ind(&[1.0, 4.0], 0.0),
            ind(&[2.0, 2.0], 0.0),
            ind(&[4.0, 1.0], 0.0),
            ind(&[3.0, 3.0], 0.0),
        ];
        let fronts = non_dominated_sort(&mut pop);
        assert_eq!(fronts, vec![vec![0, 1, 2], vec![3]]);
        crowding_distance(&mut pop, &fronts[0]);
        assert!(pop[0].crowding.is_infinite() && pop[2].crowding.is_infinite());
        assert!((pop[1].crowding - 2.0).abs() < 1e-12, "{}", pop[1].crowding);
    }

    #[test]
    fn converges_to_the_schaffer_front_and_spreads_over_it() {
        let r = run(
            &Schaffer,
            &Nsga2Settings {
                population: 40,
                generations: 60,
                ..Nsga2Settings::default()
            },
        )
        .unwrap();
        let set = r.pareto_set();
        assert_eq!(set.len(), 40);
        assert!(
            set.iter().all(|i| (-1e-2..=2.0 + 1e-2).contains(&i.x[0])),
            "{:?}",
            set.iter().map(|i| i.x[0]).collect::<Vec<_>>()
        );
        assert!(set[0].x[0] < 0.05 && set[set.len() - 1].x[0] > 1.95);
    }

    #[test]
    fn respects_constraints() {
        let r = run(
            &Constrained,
            &Nsga2Settings {
                population: 20,
                generations: 40,
                ..Nsga2Settings::default()
            },
        )
        .unwrap();
        let set = r.pareto_set();
        assert!(!set.is_empty());
        let xs: Vec<f64> = set.iter().map(|i| i.x[0]).collect();
        assert!(xs.iter().all(|x| (1.5..=2.0 + 1e-2).contains(x)), "{xs:?}");
    }

    #[test]
    fn same_seed_same_result_other_seed_differs() {
        let s = Nsga2Settings {
            population: 12,
            generations: 10,
            ..Nsga2Settings::default()
        };
        let a = run(&Schaffer, &s).unwrap();
        let b = run(&Schaffer, &s).unwrap();
        let c = run(&Schaffer, &Nsga2Settings { seed: 8, ..s }).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.population, c.population);
        assert_eq!(a.evaluations, 12 * 11);
    }

    #[test]
    fn rejects_odd_population() {
        assert_eq!(
            run(
                &Schaffer,
                &Nsga2Settings {
                    population: 7,
                    ..Nsga2Settings::default()
                }
            )
            .unwrap_err(),
            Nsga2Error::Population(7)
        );
    }
}
