//! Cost of the per-cycle calls on this machine: `cargo run --release -p rtd-control --example cycle_cost`.
//!
//! Prints nanoseconds per call of `DiscreteController::step_limited` (K_r at 1 kHz), `JerkLimitedProfile::sample`,
//! `Feedforward::current` and `DisturbanceObserver::update`, averaged over 10 million calls. A measurement, not
//! a test: the numbers depend on the machine and its load.

use std::hint::black_box;
use std::time::Instant;

use rtd_control::observer::DisturbanceObserver;
use rtd_control::profile::JerkLimitedProfile;
use rtd_control::{DiscreteController, Feedforward, TransferFunction};
use rtd_model::JointParams;

const CALLS: u32 = 10_000_000;

fn per_call(name: &str, mut f: impl FnMut(u32) -> f64) {
    let start = Instant::now();
    let mut acc = 0.0;
    for k in 0..CALLS {
        acc += f(black_box(k));
    }
    let ns = start.elapsed().as_secs_f64() * 1e9 / f64::from(CALLS);
    println!("{name:<40} {ns:6.1} ns/call   (checksum {:.3e})", black_box(acc));
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let period_s = 1e-3;
    let mut ctrl = DiscreteController::tustin(&TransferFunction::paper_kr(), period_s)?;
    per_call("DiscreteController::step_limited", |k| {
        ctrl.step_limited(1e-6 * f64::from(k % 1000), 10.0)
    });
    let profile = JerkLimitedProfile::plan(0.0, 0.0, 1.5 * std::f64::consts::PI, 12.0, 60.0, 600.0)?;
    let dur = profile.duration();
    per_call("JerkLimitedProfile::sample", |k| {
        profile.sample(dur * f64::from(k % 1000) / 1000.0).pos
    });
    let ff = Feedforward::from_params(&JointParams::paper_nominal())?;
    per_call("Feedforward::current", |k| ff.current(f64::from(k % 7), 1.0));
    let mut obs = DisturbanceObserver::new(JointParams::paper_nominal().coefficients(), period_s, 300.0)?;
    per_call("DisturbanceObserver::update", |k| {
        obs.update(1e-3 * f64::from(k % 1000), 0.1).disturbance_rad_s2
    });
    Ok(())
}
