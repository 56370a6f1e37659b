//! The current loop: a dead time `δ` (the command's way over the bus and the board's latency, plus any delay of
//! the loop itself) followed by a first-order lag `τ`, driven by the cycle's i_q command held from `t_k + δ`.
//!
//! [`CurrentModel::pieces`] gives the current inside each period in closed form (the mechanics integrate it
//! exactly), [`CurrentModel::predict`] its value at each cycle start (what the motor board reports), and
//! [`fit`] the model that predicts the measured i_q best: least squares over a grid of `(δ, τ)`, refined
//! around the best point. Sampled at the cycle starts, a pure dead time is seen only to the period (the samples
//! show which command is in effect, not when inside the period it switched): [`crate::identify::mechanics`]
//! places it within the period from the motion.
//!
//! What it does not do: model the loop's saturation (an excitation stays below the current limit) or its
//! nonlinearities.

use super::data::Run;

/// The longest dead time and lag searched, s.
pub const MAX_TIME_S: f64 = 0.02;

/// A dead time followed by a first-order lag.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurrentModel {
    /// Dead time, s (≥ 0).
    pub delay_s: f64,
    /// Lag time constant, s (≥ 0; 0 = none).
    pub lag_s: f64,
}

/// One piece of the current inside a period: from `s0` to `s1` (s from the period's start) the current is
/// `c + (i0 − c)·e^{−(s − s0)/τ}`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    /// Start, s from the period's start.
    pub s0: f64,
    /// End, s from the period's start.
    pub s1: f64,
    /// The command in effect, A.
    pub c: f64,
    /// The current at `s0`, A.
    pub i0: f64,
}

impl CurrentModel {
    fn decay(&self, h: f64) -> f64 {
        if self.lag_s > 0.0 {
            (-h / self.lag_s).exp()
        } else {
            0.0
        }
    }

    /// The two pieces of every period `[t_m, t_{m+1}]` of `run` (the last sample has none), starting from the
    /// measured current at the run's start; commands before the run are taken as that current.
    #[must_use]
    pub fn pieces(&self, run: &Run, period_s: f64) -> Vec<[Piece; 2]> {
        let n = (self.delay_s / period_s).floor();
        let f = (self.delay_s / period_s - n) * period_s;
        let n = n as usize;
        let i_start = run.iq_measured_a.first().copied().unwrap_or(0.0);
        let cmd = |j: Option<usize>| {
            j.and_then(|j| run.iq_command_a.get(j).copied())
                .unwrap_or(i_start)
        };
        let mut i = i_start;
        let mut out = Vec::with_capacity(run.len().saturating_sub(1));
        for m in 0..run.len().saturating_sub(1) {
            let c1 = cmd(m.checked_sub(n + 1));
            let c2 = cmd(m.checked_sub(n));
            let p1 = Piece {
                s0: 0.0,
                s1: f,
                c: c1,
                i0: i,
            };
            i = c1 + (i - c1) * self.decay(f);
            let p2 = Piece {
                s0: f,
                s1: period_s,
                c: c2,
                i0: i,
            };
            i = c2 + (i - c2) * self.decay(period_s - f);
            out.push([p1, p2]);
        }
        out
    }

    /// The current at each cycle start of `run`.
    #[must_use]
    pub fn predict(&self, run: &Run, period_s: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(run.len());
        out.push(run.iq_measured_a.first().copied().unwrap_or(0.0));
        for [_, p] in self.pieces(run, period_s) {
            out.push(p.c + (p.i0 - p.c) * self.decay(p.s1 - p.s0));
        }
        out
    }

    /// Samples at a run's start whose prediction still depends on the unknown commands before it.
    #[must_use]
    pub fn warm_up(&self, period_s: f64) -> usize {
        ((self.delay_s + 6.0 * self.lag_s) / period_s).ceil() as usize + 2
    }
}

/// The sum of squared prediction errors of `model` over `runs` (each run's warm-up skipped), and the count.
#[must_use]
pub fn rss(model: &CurrentModel, runs: &[Run], period_s: f64) -> (f64, usize) {
    let skip = CurrentModel {
        delay_s: MAX_TIME_S,
        lag_s: MAX_TIME_S,
    }
    .warm_up(period_s);
    let mut sum = 0.0;
    let mut count = 0;
    for run in runs {
        let p = model.predict(run, period_s);
        for (x, y) in p.iter().zip(&run.iq_measured_a).skip(skip) {
            sum += (x - y) * (x - y);
            count += 1;
        }
    }
    (sum, count)
}

/// The fitted current loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurrentFit {
    /// The best model.
    pub model: CurrentModel,
    /// RMS of the prediction error, A.
    pub rms_a: f64,
    /// RMS of the measured current about zero, A (to judge `rms_a` against).
    pub measured_rms_a: f64,
    /// Standard deviation of the lag, s (from the profile of the residual over τ).
    pub lag_sigma_s: f64,
}

/// Fits the current loop to `runs` (at most `max_samples` samples of them are used).
///
/// # Errors
/// No run is longer than the warm-up.
pub fn fit(runs: &[Run], period_s: f64, max_samples: usize) -> anyhow::Result<CurrentFit> {
    let mut budget = max_samples;
    let used: Vec<Run> = runs
        .iter()
        .filter_map(|r| {
            let n = r.len().min(budget);
            budget -= n;
            (n > 0).then(|| Run {
                t_s: r.t_s[..n].to_vec(),
                position_rad: r.position_rad[..n].to_vec(),
                iq_command_a: r.iq_command_a[..n].to_vec(),
                iq_measured_a: r.iq_measured_a[..n].to_vec(),
            })
        })
        .collect();
    let cost = |m: &CurrentModel| rss(m, &used, period_s);
    let (_, count) = cost(&CurrentModel {
        delay_s: 0.0,
        lag_s: 0.0,
    });
    anyhow::ensure!(
        count > 10,
        "too few samples for the current loop ({count} after the warm-up)"
    );
    // Coarse grid: δ in steps of a quarter period, τ log-spaced from 0.05 ms (and 0).
    let mut lags = vec![0.0];
    let mut tau = 5e-5;
    while tau <= MAX_TIME_S {
        lags.push(tau);
        tau *= 1.3;
    }
    let mut best = (
        f64::INFINITY,
        CurrentModel {
            delay_s: 0.0,
            lag_s: 0.0,
        },
    );
    let steps = (MAX_TIME_S / (0.25 * period_s)).round() as u32;
    for k in 0..=steps {
        let delay_s = f64::from(k) * 0.25 * period_s;
        for &lag_s in &lags {
            let m = CurrentModel { delay_s, lag_s };
            let (r, _) = cost(&m);
            if r < best.0 {
                best = (r, m);
            }
        }
    }
    // Refine: a 3 × 3 pattern around the best point with one step for both (the valley runs along
    // δ + τ = const, so the diagonal moves must be equal), halved only when no move improves.
    let mut step = 0.25 * period_s;
    for _ in 0..400 {
        if step < 1e-8 {
            break;
        }
        let centre = best.1;
        let mut improved = false;
        for a in [-1.0, 0.0, 1.0] {
            for b in [-1.0, 0.0, 1.0] {
                let m = CurrentModel {
                    delay_s: (centre.delay_s + a * step).clamp(0.0, MAX_TIME_S),
                    lag_s: (centre.lag_s + b * step).clamp(0.0, MAX_TIME_S),
                };
                let (r, _) = cost(&m);
                if r < best.0 {
                    best = (r, m);
                    improved = true;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    let (r_min, count) = cost(&best.1);
    let measured: f64 = used
        .iter()
        .flat_map(|r| r.iq_measured_a.iter())
        .map(|x| x * x)
        .sum::<f64>();
    let n_all: usize = used.iter().map(Run::len).sum();
    // Curvature of the residual over τ: σ_τ² = 2 σ²/(∂²RSS/∂τ²), σ² = RSS/N (a profile at the best δ).
    // The step: 5 % of the lag, at least 1 % of a period (a smaller one drowns the curvature in round-off).
    let h = (best.1.lag_s * 0.05).max(0.01 * period_s);
    let at = |lag_s: f64| {
        cost(&CurrentModel {
            lag_s: lag_s.max(0.0),
            ..best.1
        })
        .0
    };
    // At the bound (no lag) the curvature is the one-sided second difference.
    let curv = if best.1.lag_s < h {
        (at(best.1.lag_s + 2.0 * h) - 2.0 * at(best.1.lag_s + h) + r_min) / (h * h)
    } else {
        (at(best.1.lag_s + h) - 2.0 * r_min + at(best.1.lag_s - h)) / (h * h)
    };
    let sigma2 = r_min / count as f64;
    let lag_sigma_s = if curv > 0.0 {
        (2.0 * sigma2 / curv).sqrt()
    } else {
        f64::INFINITY
    };
    Ok(CurrentFit {
        model: best.1,
        rms_a: (r_min / count as f64).sqrt(),
        measured_rms_a: (measured / n_all.max(1) as f64).sqrt(),
        lag_sigma_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run whose measured current is the model's own prediction (quantized to 1 mA, as the board sends it).
    fn run_of(model: CurrentModel, period: f64) -> Run {
        let mut run = Run::default();
        let mut x = 0.4_f64;
        for k in 0..4000 {
            // A pseudo-random telegraph command: a new level every 7 cycles.
            if k % 7 == 0 {
                x = (x * 3.9 * (1.0 - x)).clamp(0.01, 0.99);
            }
            run.push(k as f64 * period, 0.0, 2.0 * x - 1.0, 0.0);
        }
        let p = model.predict(&run, period);
        run.iq_measured_a = p.iter().map(|v| (v * 1000.0).round() / 1000.0).collect();
        run
    }

    #[test]
    fn a_lag_after_a_dead_time_is_found() {
        let truth = CurrentModel {
            delay_s: 3.3e-4,
            lag_s: 1.25e-3,
        };
        let f = fit(&[run_of(truth, 1e-3)], 1e-3, 10_000).unwrap();
        assert!((f.model.lag_s - truth.lag_s).abs() < 2e-5, "{f:?}");
        assert!((f.model.delay_s - truth.delay_s).abs() < 2e-5, "{f:?}");
        assert!(f.rms_a < 1e-3, "{f:?}");
    }

    #[test]
    fn a_pure_dead_time_is_found_to_the_period() {
        let truth = CurrentModel {
            delay_s: 5.3e-3,
            lag_s: 0.0,
        };
        let f = fit(&[run_of(truth, 1e-3)], 1e-3, 10_000).unwrap();
        assert!(f.model.lag_s < 1e-4, "{f:?}");
        assert!((f.model.delay_s - truth.delay_s).abs() < 1e-3, "{f:?}");
    }
}
