//! A plain closed loop around the simulator: the paper's K_r (Tustin at 1 kHz, rtd-control) reads the
//! resolver samples and commands i_q over real protocol frames through `SimBus`.

mod common;

use common::{Rig, samples};
use rtd_can::protocol::ResolverFaults;
use rtd_can::protocol::scaling::ANGLE_COUNTS_PER_TURN;
use rtd_control::{DiscreteController, TransferFunction};
use rtd_joint_sim::SimJointConfig;
use rtd_model::JointParams;
use std::f64::consts::TAU;

/// Controller-side multi-turn unwrapping of the 16-bit motor angle.
struct Unwrap {
    last: Option<u16>,
    counts: i64,
}

impl Unwrap {
    fn push(&mut self, raw: u16) -> f64 {
        if let Some(last) = self.last {
            // Shortest signed step modulo one turn (valid while |Δ| < half a turn per sample).
            let d = i64::from(raw.wrapping_sub(last) as i16);
            self.counts += d;
        } else {
            self.counts = i64::from(raw);
        }
        self.last = Some(raw);
        self.counts as f64 * TAU / f64::from(ANGLE_COUNTS_PER_TURN)
    }
}

struct Trace {
    t_s: Vec<f64>,
    y_rad: Vec<f64>,
    iq_a: Vec<f64>,
    /// Non-empty resolver fault registers seen.
    faults: Vec<ResolverFaults>,
}

fn run_step(config: SimJointConfig, reference_rad: f64, seconds: f64) -> Trace {
    let gear = config.params.gear_ratio;
    let mut rig = Rig::one(config);
    let period_s = common::PERIOD_NS as f64 * 1e-9;
    let mut k = DiscreteController::tustin(&TransferFunction::paper_kr(), period_s).unwrap();
    let mut unwrap = Unwrap {
        last: None,
        counts: 0,
    };
    let mut trace = Trace {
        t_s: Vec::new(),
        y_rad: Vec::new(),
        iq_a: Vec::new(),
        faults: Vec::new(),
    };
    let cycles = (seconds / period_s).round() as u32;
    for n in 0..cycles {
        let msgs = rig.sync();
        let sample = samples(&msgs)[0];
        if !sample.faults.is_empty() {
            trace.faults.push(sample.faults);
        }
        let y = unwrap.push(sample.angle_raw) / gear;
        let iq = k.step_limited(reference_rad - y, 10.0);
        #[allow(clippy::cast_possible_truncation)]
        rig.command(2, iq as f32, true, 20);
        trace.t_s.push(f64::from(n) * period_s);
        trace.y_rad.push(y);
        trace.iq_a.push(iq);
        rig.tick();
    }
    trace
}

/// Worst |error| from `from_s` on, relative to the step.
fn band_after(t: &Trace, r: f64, from_s: f64) -> f64 {
    t.t_s
        .iter()
        .zip(&t.y_rad)
        .filter(|(ts, _)| **ts >= from_s)
        .map(|(_, y)| (y - r).abs() / r)
        .fold(0.0, f64::max)
}

fn final_error(t: &Trace, r: f64) -> f64 {
    (t.y_rad.last().unwrap() - r).abs() / r
}

fn peak_current(t: &Trace) -> f64 {
    t.iq_a.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

#[test]
fn paper_controller_reaches_a_one_rad_step_through_the_simulated_boards() {
    let r = 1.0;
    let t = run_step(SimJointConfig::default(), r, 10.0);
    // What the printed model + K_r give (not the paper's prose): ~2 % overshoot, inside a 2 % band after
    // ~0.22 s, then a slow creep towards zero error (K_r's zeros near closed-loop poles).
    assert!(
        band_after(&t, r, 0.3) < 0.02,
        "2 % band after 0.3 s: {}",
        band_after(&t, r, 0.3)
    );
    assert!(final_error(&t, r) < 0.003, "final error {}", final_error(&t, r));
    // The paper's Fig. (unit step of T_ur) peaks at 1.75 A per rad.
    let peak = peak_current(&t);
    assert!((1.65..1.85).contains(&peak), "peak i_q {peak}");
    // Even 1 rad is fast on the linear model: the motor passes the AD2S1210's 125 rev/s (9.8 rad/s on
    // the joint) and the board says so, while the 16-bit angle still unwraps at 1 kHz.
    assert!(t.faults.iter().all(|f| *f == ResolverFaults::VELOCITY_OVERRANGE));
}

#[test]
fn the_step_is_reached_for_plants_within_the_papers_uncertainty() {
    let r = 1.0;
    for index in 0..8 {
        let config = SimJointConfig {
            params: JointParams::sample(2026, index, 0.2),
            ..SimJointConfig::default()
        };
        let t = run_step(config, r, 10.0);
        assert!(
            band_after(&t, r, 0.3) < 0.08,
            "plant {index}: band {}",
            band_after(&t, r, 0.3)
        );
        assert!(
            final_error(&t, r) < 0.005,
            "plant {index}: final error {}",
            final_error(&t, r)
        );
    }
}

#[test]
fn with_oil_losses_at_rated_depth_the_step_is_reached_more_slowly() {
    let r = 1.0;
    let kd = rtd_model::oil::rated_depth_oil_damping(80.0);
    let oil = SimJointConfig {
        params: JointParams::paper_nominal().with_oil_damping(kd),
        ..SimJointConfig::default()
    };
    let t = run_step(oil, r, 10.0);
    // K_d ≈ 0.011 N·m·s/rad makes a ≈ 16.5 1/s instead of 2.08: the rise is slow (still ~43 % short at
    // 0.3 s), then ~9 % overshoot and a tail still ~1.6 % off at 10 s.
    let dry = run_step(SimJointConfig::default(), r, 10.0);
    assert!(
        band_after(&t, r, 0.3) > 0.3 && band_after(&dry, r, 0.3) < 0.02,
        "oil slows the rise"
    );
    assert!(
        band_after(&t, r, 2.0) < 0.10,
        "band after 2 s: {}",
        band_after(&t, r, 2.0)
    );
    assert!(final_error(&t, r) < 0.025, "final error {}", final_error(&t, r));
    assert!(
        final_error(&t, r) > final_error(&dry, r),
        "oil slows the tail down"
    );
}

#[test]
fn the_papers_3pi_2_step_overruns_the_resolver_tracking_rate_on_the_linear_model() {
    // The linear model has no voltage limit, so K_r drives the motor past the AD2S1210's 125 rev/s:
    // the resolver board flags the over-range (and at 1 kHz a 16-bit angle cannot be unwrapped past
    // 500 rev/s). The real joint is voltage-limited; the daemon must treat this flag as a fault.
    let r = 1.5 * std::f64::consts::PI;
    let t = run_step(SimJointConfig::default(), r, 0.5);
    assert!(
        t.faults
            .iter()
            .any(|f| f.contains(ResolverFaults::VELOCITY_OVERRANGE))
    );
}
