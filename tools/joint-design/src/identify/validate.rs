//! The validation of `identify` on rtd-model's joint: one experiment ([`super::simulate`]) identified and
//! compared with its truth, and the check the tests and `examples/identify_sweep.rs` apply: `J` and the total
//! viscous coefficient within 2 % of the truth and their 95 % intervals covering it, Coulomb's interval covering
//! 0, the current loop's delay and lag within one period. What it does not do: choose the plants (the callers).

use rtd_control::excitation::ExcitationPlan;
use rtd_model::JointParams;
use rtd_model::current_loop::CurrentLoopModel;
use rtd_model::oil::OilCase;

use super::estimate::{Given, identify};
use super::simulate::{Experiment, run};
use super::snippet::Estimate;

/// The accuracy target of `J` and the total viscous coefficient (relative).
pub const TARGET: f64 = 0.02;

/// Plant `index` of the ±20 % family around the paper's joint in `oil` (seed 17, as `sample_around`).
#[must_use]
pub fn plant(oil: OilCase, index: u32) -> JointParams {
    let base = JointParams::paper_nominal();
    base.with_oil_damping(oil.oil_damping(base.gear_ratio))
        .sample_around(17, index, 0.2)
}

/// One identified experiment against its truth.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// `J`'s estimate and truth.
    pub inertia: (Estimate, f64),
    /// The total viscous coefficient's estimate and truth.
    pub viscous: (Estimate, f64),
    /// `J`'s relative half width from the Newey–West covariance alone (without the systematic terms).
    pub inertia_statistical_rel: f64,
    /// Coulomb friction's estimate (the simulated joint has none).
    pub coulomb: Estimate,
    /// The current loop's delay and lag, estimate and truth, s.
    pub delay: (Estimate, f64),
    /// As `delay`, the lag.
    pub lag: (Estimate, f64),
    /// The control period, s.
    pub period_s: f64,
}

fn rel(e: &(Estimate, f64)) -> f64 {
    e.0.value / e.1 - 1.0
}

impl Outcome {
    /// `J`'s relative error.
    #[must_use]
    pub fn inertia_error(&self) -> f64 {
        rel(&self.inertia)
    }

    /// The total viscous coefficient's relative error.
    #[must_use]
    pub fn viscous_error(&self) -> f64 {
        rel(&self.viscous)
    }

    /// The check; the error names what failed.
    ///
    /// # Errors
    /// A value misses its target or an interval misses the truth.
    pub fn check(&self) -> Result<(), String> {
        let mut fails = Vec::new();
        for (name, e) in [("J", &self.inertia), ("viscous", &self.viscous)] {
            if rel(e).abs() >= TARGET {
                fails.push(format!("{name} off by {:+.4} %", 100.0 * rel(e)));
            }
            if !e.0.covers(e.1) {
                fails.push(format!("{name} {:?} misses {}", e.0, e.1));
            }
        }
        if !self.coulomb.covers(0.0) {
            fails.push(format!("coulomb {:?} misses 0", self.coulomb));
        }
        for (name, e) in [("delay", &self.delay), ("lag", &self.lag)] {
            if (e.0.value - e.1).abs() >= self.period_s {
                fails.push(format!("{name} {:?} vs {}", e.0, e.1));
            }
        }
        if fails.is_empty() {
            Ok(())
        } else {
            Err(fails.join("; "))
        }
    }

    /// One row of the accuracy table.
    #[must_use]
    pub fn row(&self) -> String {
        format!(
            "J {:+.3} % (±{:.3} %, statistical ±{:.3} %) | viscous {:+.3} % (±{:.3} %) | delay {:.3} ms (±{:.3}) | lag {:.3} ms (±{:.3})",
            100.0 * self.inertia_error(),
            100.0 * self.inertia.0.rel_half_width(),
            100.0 * self.inertia_statistical_rel,
            100.0 * self.viscous_error(),
            100.0 * self.viscous.0.rel_half_width(),
            1e3 * self.delay.0.value,
            0.5e3 * (self.delay.0.high - self.delay.0.low),
            1e3 * self.lag.0.value,
            0.5e3 * (self.lag.0.high - self.lag.0.low),
        )
    }
}

/// Runs `plan` on `e` and identifies it.
///
/// # Errors
/// The simulation or the identification fails.
pub fn evaluate(e: &Experiment, plan: &ExcitationPlan) -> anyhow::Result<Outcome> {
    let series = run(e, plan)?;
    let p = e.plant;
    let given = Given {
        torque_constant_nm_per_a: p.torque_constant_nm_per_a,
        viscous_damping_nms_per_rad: p.viscous_damping_nms_per_rad,
    };
    let id = identify(&series, given)?;
    let s = &id.snippet.identified;
    let total = p.viscous_damping_nms_per_rad * p.gear_ratio + p.oil_damping_nms_per_rad;
    let (delay, lag) = match e.current_loop.model {
        CurrentLoopModel::FirstOrderLag { time_constant_s } => (e.command_latency_s, time_constant_s),
        CurrentLoopModel::Delay { delay_s } => (e.command_latency_s + delay_s, 0.0),
        CurrentLoopModel::Ideal => (e.command_latency_s, 0.0),
    };
    // J = k_t/(I·β_u): its statistical relative σ is β_u's.
    let bu = id.mechanics.fit.beta[1];
    let stat = super::snippet::Z95 * id.mechanics.fit.cov[(1, 1)].max(0.0).sqrt() / bu.abs();
    Ok(Outcome {
        inertia: (s.inertia_kgm2, p.inertia_kgm2),
        viscous: (s.viscous_total_nms_per_rad, total),
        inertia_statistical_rel: stat,
        coulomb: s.coulomb_nm,
        delay: (s.current_delay_s, delay),
        lag: (s.current_lag_s, lag),
        period_s: e.period_s,
    })
}
