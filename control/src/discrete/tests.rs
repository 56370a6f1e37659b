use super::*;
use crate::ss::StateSpace;

const PERIODS_S: [f64; 2] = [1e-3, 2e-3];

fn kr() -> TransferFunction {
    TransferFunction::paper_kr()
}

fn rel_err(a: Complex64, b: Complex64) -> f64 {
    (a - b).norm() / b.norm()
}

/// Log-spaced frequencies from 1e-5 rad/s up to 0.99 of Nyquist.
fn frequencies(period_s: f64) -> impl Iterator<Item = f64> {
    let hi = 0.99 * core::f64::consts::PI / period_s;
    let (lo_l, hi_l) = (1e-5_f64.ln(), hi.ln());
    (0..=400).map(move |i| (lo_l + (hi_l - lo_l) * f64::from(i) / 400.0).exp())
}

#[test]
fn kr_realization_is_two_sections_with_the_slow_pole_last() {
    let c = DiscreteController::tustin(&kr(), 1e-3).unwrap();
    let secs: Vec<_> = c.sections().collect();
    assert_eq!(secs.len(), 2);
    assert_eq!(c.order(), 3);
    assert_eq!(secs[0].order, 2);
    assert_eq!(secs[1].order, 1);
    // ε of the slow pole = −pT/(1 − pT/2) ≈ 9.93e-7, stored directly.
    let p = kr()
        .poles()
        .unwrap()
        .into_iter()
        .find(|p| p.im == 0.0)
        .unwrap()
        .re;
    let eps = -p * 1e-3 / (1.0 - p * 1e-3 / 2.0);
    assert!(
        (secs[1].a0 - eps).abs() <= 4.0 * f64::EPSILON * eps,
        "{} vs {eps}",
        secs[1].a0
    );
    assert!((secs[1].a0 - 9.934e-7).abs() < 1e-9);
}

#[test]
fn frequency_response_matches_continuous_at_warped_frequency() {
    let tf = kr();
    for period_s in PERIODS_S {
        let d = DiscreteController::tustin(&tf, period_s).unwrap();
        let mut worst = 0.0_f64;
        for w in frequencies(period_s) {
            let warped = (2.0 / period_s) * (w * period_s / 2.0).tan();
            let want = tf.freq_response(warped);
            let got = d.freq_response(w);
            worst = worst.max(rel_err(got, want));
            // eval_z at e^{jωT} agrees too (less accurate near z = 1 by construction, still far below 1e-9).
            let z = Complex64::from_polar(1.0, w * period_s);
            assert!(rel_err(d.eval_z(z), want) < 1e-8, "eval_z at ω = {w}");
        }
        assert!(worst < 1e-9, "T = {period_s}: worst relative error {worst:e}");
    }
}

#[test]
fn prewarped_discretization_is_exact_at_the_prewarp_frequency() {
    let tf = kr();
    let w0 = 40.0; // near the controller's complex poles
    for period_s in PERIODS_S {
        let d = DiscreteController::tustin_prewarped(&tf, period_s, w0).unwrap();
        assert!(rel_err(d.freq_response(w0), tf.freq_response(w0)) < 1e-12);
        // Elsewhere the warp follows s = c tan(ωT/2) with c = ω0 / tan(ω0 T/2).
        let c = w0 / (w0 * period_s / 2.0).tan();
        for w in frequencies(period_s) {
            let want = tf.freq_response(c * (w * period_s / 2.0).tan());
            assert!(rel_err(d.freq_response(w), want) < 1e-9);
        }
    }
}

#[test]
fn dc_gain_is_reproduced() {
    let want = 95.88 / 2.414;
    for period_s in PERIODS_S {
        let d = DiscreteController::tustin(&kr(), period_s).unwrap();
        let got = d.dc_gain().unwrap();
        assert!(
            (got / want - 1.0).abs() < 1e-14,
            "T = {period_s}: {got} vs {want}"
        );
        assert!((got / want - 1.0).abs() < 1e-9, "T = {period_s}: {got} vs {want}");
    }
}

#[test]
fn steady_state_for_constant_error_is_the_dc_gain() {
    // Converging by simulation would take hours of sample time (slow pole, 1007 s): load the analytic fixed
    // point of each section for unit error and check that stepping leaves the output at the DC gain.
    let mut d = DiscreteController::tustin(&kr(), 1e-3).unwrap();
    let g = d.dc_gain().unwrap();
    // Fixed point: y = (b0/a0) x, w1 = y − x and (second order) w2 = a1 y − b1 x.
    let mut x = 1.0;
    let n = d.len;
    for s in d.active_mut().iter_mut().take(n) {
        let c = s.c;
        let y = x * c.b0 / c.a0;
        s.w1 = y - x;
        s.w2 = if c.order == 2 { c.a1 * y - c.b1 * x } else { 0.0 };
        x = y;
    }
    for _ in 0..1000 {
        let u = d.step(1.0);
        assert!((u / g - 1.0).abs() < 1e-12, "{u} vs {g}");
    }
}

#[test]
fn step_and_step_limited_agree_when_not_saturated() {
    let mut a = DiscreteController::tustin(&kr(), 1e-3).unwrap();
    let mut b = a.clone();
    for k in 0..5000 {
        let e = (f64::from(k) * 0.01).sin() * 0.05;
        assert_eq!(a.step(e), b.step_limited(e, 1e9));
    }
}

#[test]
fn saturated_output_is_clamped_and_never_nan() {
    let mut d = DiscreteController::tustin(&kr(), 1e-3).unwrap();
    for _ in 0..100 {
        let u = d.step_limited(10.0, 3.0);
        assert!((-3.0..=3.0).contains(&u));
    }
    assert_eq!(d.step_limited(1.0, f64::NAN), 0.0);
    assert_eq!(d.step_limited(-1.0, -2.0), 0.0);
    assert_eq!(d.step_limited(f64::NAN, 3.0), 0.0);
}

#[test]
fn asymmetric_range_clamps_and_holds_against_the_violated_side() {
    let mut a = DiscreteController::tustin(&kr(), 1e-3).unwrap();
    let mut b = a.clone();
    // Inside the range: identical to the unclamped controller.
    for _ in 0..50 {
        assert_eq!(a.step(0.001), b.step_clamped(0.001, -1.0, 2.0));
    }
    // Pushed above max: clamped at max; pushed below min: clamped at min.
    // (Between clamped cycles the raw output may dip below the bound: then the slow section integrates
    // again.)
    let at_max = (0..2000)
        .map(|_| b.step_clamped(10.0, -1.0, 0.5))
        .inspect(|u| assert!(*u <= 0.5))
        .filter(|&u| u == 0.5);
    assert!(at_max.count() > 1000);
    let at_min = (0..4000)
        .map(|_| b.step_clamped(-10.0, -0.2, 0.5))
        .inspect(|u| assert!(*u >= -0.2))
        .filter(|&u| u == -0.2);
    assert!(at_min.count() > 1000);
    // With the symmetric call it is the same as step_limited.
    let (mut c, mut d) = (a.clone(), a.clone());
    for k in 0..2000 {
        let e = (f64::from(k) * 0.003).sin();
        assert_eq!(c.step_limited(e, 0.7), d.step_clamped(e, -0.7, 0.7));
    }
    // An empty range gives 0.
    assert_eq!(a.step_clamped(1.0, 1.0, -1.0), 0.0);
    assert_eq!(a.step_clamped(1.0, f64::NAN, 1.0), 0.0);
}

#[test]
fn reset_gives_zero_output_at_zero_error() {
    let mut d = DiscreteController::tustin(&kr(), 1e-3).unwrap();
    for _ in 0..100 {
        d.step(1.0);
    }
    d.reset();
    for _ in 0..100 {
        assert_eq!(d.step(0.0), 0.0);
    }
}

#[test]
fn reset_to_output_holds_the_output_at_zero_error() {
    let mut d = DiscreteController::tustin(&kr(), 1e-3).unwrap();
    d.reset_to_output(2.5).unwrap();
    let first = d.step(0.0);
    assert!((first - 2.5).abs() < 1e-12);
    // 1 s later the slow pole (1007 s) has relaxed it by ~0.1 %.
    let mut u = first;
    for _ in 0..1000 {
        u = d.step(0.0);
    }
    assert!((u / 2.5 - (-1.0 / 1006.6_f64).exp()).abs() < 1e-4, "{u}");
    assert_eq!(d.reset_to_output(f64::INFINITY), Err(ResetError::NonFinite));
    let mut p = DiscreteController::tustin(&TransferFunction::gain(2.0).unwrap(), 1e-3).unwrap();
    assert_eq!(p.reset_to_output(1.0), Err(ResetError::NoState));
    assert_eq!(p.step(0.5), 1.0);
}

#[test]
fn pure_integrator_realizes_trapezoidal_rule_and_has_no_dc_gain() {
    // 1/s → (T/2)(z+1)/(z−1): the trapezoidal rule.
    let tf = TransferFunction::new(&[1.0], &[1.0, 0.0]).unwrap();
    let mut d = DiscreteController::tustin(&tf, 0.1).unwrap();
    assert_eq!(d.dc_gain(), None);
    let ys: Vec<f64> = (0..4).map(|_| d.step(1.0)).collect();
    for (k, y) in ys.iter().enumerate() {
        let want = 0.05 + 0.1 * k as f64;
        assert!((y - want).abs() < 1e-15, "{k}: {y} vs {want}");
    }
}

#[test]
fn higher_order_mixed_roots_match_continuous() {
    // Two complex pole pairs, one real pole, a complex zero pair and a real zero: exercises the grouping
    // rules. D = (s² + 2s + 101)(s² + 40s + 2500)(s + 0.01), N = (s² + 0.4 s + 4)(s + 3)
    let d1 = [1.0, 2.0, 101.0];
    let d2 = [1.0, 40.0, 2500.0];
    let d3 = [1.0, 0.01];
    let n1 = [1.0, 0.4, 4.0];
    let n2 = [1.0, 3.0];
    let den = polymul(&polymul(&d1, &d2), &d3);
    let num = polymul(&n1, &n2);
    let tf = TransferFunction::new(&num, &den).unwrap();
    for period_s in PERIODS_S {
        let d = DiscreteController::tustin(&tf, period_s).unwrap();
        assert_eq!(d.order(), 5);
        for w in frequencies(period_s) {
            let want = tf.freq_response((2.0 / period_s) * (w * period_s / 2.0).tan());
            assert!(rel_err(d.freq_response(w), want) < 1e-9, "ω = {w}");
        }
        let want_dc = tf.dc_gain().unwrap();
        assert!((d.dc_gain().unwrap() / want_dc - 1.0).abs() < 1e-9);
    }
}

#[test]
fn rejects_bad_arguments() {
    let tf = kr();
    assert!(matches!(
        DiscreteController::tustin(&tf, 0.0),
        Err(DiscretizeError::InvalidPeriod { .. })
    ));
    assert!(matches!(
        DiscreteController::tustin(&tf, f64::NAN),
        Err(DiscretizeError::InvalidPeriod { .. })
    ));
    assert!(matches!(
        DiscreteController::tustin_prewarped(&tf, 1e-3, 4000.0),
        Err(DiscretizeError::InvalidPrewarp { .. })
    ));
    let big = TransferFunction::new(&[1.0], &[1.0; 10]).unwrap();
    assert_eq!(
        DiscreteController::tustin(&big, 1e-3),
        Err(DiscretizeError::OrderTooHigh { order: 9, max: 8 })
    );
    // A pole at s = 2/T maps to z = ∞.
    let bad = TransferFunction::new(&[1.0], &[1.0, -2000.0]).unwrap();
    assert!(matches!(
        DiscreteController::tustin(&bad, 1e-3),
        Err(DiscretizeError::RootAtBilinearSingularity { .. })
    ));
}

/// The reason for the delta form: the same Tustin transfer function in direct form (expanded z-polynomials)
/// rounded to f32 puts K_r's slow pole on or outside the unit circle, and rounded to 10 digits in f64 loses a
/// large part of the DC gain.
#[test]
fn naive_direct_form_in_f32_puts_a_pole_on_the_unit_circle() {
    for period_s in PERIODS_S {
        let (b, a) = direct_form(&kr(), period_s);
        // In f64 the expanded denominator is still stable: A(1) = Σ a_k > 0 (monic, degree 3).
        let a1_f64: f64 = a.iter().sum();
        assert!(a1_f64 > 0.0);
        // In f32 at 1 kHz, A(1) = 0: for a monic polynomial that means a real root at z = 1 (the slow pole
        // sits on the unit circle: an integrator, infinite DC gain). At 500 Hz the pole stays inside by a
        // hair, and the DC gain B(1)/A(1) comes out at ~12 instead of 39.7 A/rad.
        let a32: Vec<f32> = a.iter().map(|&v| v as f32).collect();
        let b32: Vec<f32> = b.iter().map(|&v| v as f32).collect();
        let a1_f32: f32 = a32.iter().sum();
        let b1_f32: f32 = b32.iter().sum();
        let exact = 95.88 / 2.414;
        if period_s == 1e-3 {
            assert!(a1_f32 <= 0.0, "T = {period_s}: A(1) in f32 = {a1_f32:e}");
        } else {
            let dc32 = f64::from(b1_f32 / a1_f32);
            assert!(
                (dc32 / exact - 1.0).abs() > 0.5,
                "T = {period_s}: f32 DC gain {dc32}"
            );
        }
        // Rounding the coefficients to 10 significant digits changes the DC gain a lot.
        let round10 = |v: f64| format!("{v:.9e}").parse::<f64>().unwrap();
        let b10: f64 = b.iter().map(|&v| round10(v)).sum();
        let a10: f64 = a.iter().map(|&v| round10(v)).sum();
        let dc10 = b10 / a10;
        assert!(
            (dc10 / exact - 1.0).abs() > 0.01,
            "T = {period_s}: 10-digit DC gain {dc10}"
        );
        // The delta-form realization, even with its coefficients rounded to f32, keeps the slow pole inside:
        // ε is stored, not z, and ε ≈ 1e-6 is a normal f32.
        let d = DiscreteController::tustin(&kr(), period_s).unwrap();
        for s in d.sections() {
            assert!((s.a0 as f32) > 0.0);
        }
        // And its DC gain in f64 is exact to ~1e-15.
        assert!((d.dc_gain().unwrap() / exact - 1.0).abs() < 1e-12);
    }
}

/// Tustin by polynomial substitution, in f64: returns (b, a) in descending powers of z, a monic.
fn direct_form(tf: &TransferFunction, period_s: f64) -> (Vec<f64>, Vec<f64>) {
    let n = tf.order();
    let c = 2.0 / period_s;
    // p(s) = Σ p_k s^(n−k) → Σ p_k c^(n−k) (z−1)^(n−k) (z+1)^k (multiplied through by (z+1)^n).
    let subst = |p: &[f64]| {
        let mut out = vec![0.0; n + 1];
        let offset = n + 1 - p.len();
        for (i, &pk) in p.iter().enumerate() {
            let power = n - (i + offset); // power of s
            let mut term = vec![pk * c.powi(power as i32)];
            for _ in 0..power {
                term = polymul(&term, &[1.0, -1.0]);
            }
            for _ in 0..(n - power) {
                term = polymul(&term, &[1.0, 1.0]);
            }
            for (o, t) in out.iter_mut().zip(&term) {
                *o += t;
            }
        }
        out
    };
    let b = subst(tf.num());
    let a = subst(tf.den());
    let a0 = a[0];
    (
        b.iter().map(|v| v / a0).collect(),
        a.iter().map(|v| v / a0).collect(),
    )
}

fn polymul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Exact continuous step response of K_r at time `t_s`: from zero state, x(t) = Bd(t) of the ZOH model.
fn continuous_step(t_s: f64) -> f64 {
    let sys = StateSpace::controllable(&kr());
    let held = sys.zoh(t_s).unwrap();
    (held.c() * held.b())[(0, 0)] + sys.d()[(0, 0)]
}

#[test]
fn step_response_matches_matrix_exponential_solution() {
    // Tustin integrates trapezoidally, so the sampled step looks like a step at −T/2: compare with the
    // continuous response at (k + ½)T. The remaining error is the O(T²) discretization error (ratio ≈ 4
    // between 2 ms and 1 ms).
    let mut worst = [0.0_f64; 2];
    for (period_s, worst) in PERIODS_S.into_iter().zip(worst.iter_mut()) {
        let n = (10.0 / period_s) as usize;
        let exact = StateSpace::controllable(&kr())
            .zoh(period_s / 2.0)
            .unwrap()
            .step_response(0, 2 * n)
            .unwrap();
        let mut d = DiscreteController::tustin(&kr(), period_s).unwrap();
        let mut ymax = 0.0_f64;
        for k in 0..n {
            let yd = d.step(1.0);
            let yc = exact[2 * k + 1][0];
            *worst = worst.max((yd - yc).abs());
            ymax = ymax.max(yc.abs());
        }
        assert!(
            *worst < 1.5e-3 * ymax * (period_s / 1e-3).powi(2),
            "T = {period_s}: {worst}"
        );
    }
    let ratio = worst[1] / worst[0];
    assert!((3.0..5.0).contains(&ratio), "error ratio 2 ms / 1 ms = {ratio}");

    // Over the slow pole's time scale (1007 s) the realization follows the continuous solution: an ε off by
    // 1e-3 relative would move y(3000 s) by ~0.3 %.
    let period_s = 1e-3;
    let mut d = DiscreteController::tustin(&kr(), period_s).unwrap();
    let mut k = 0_u64;
    for t_s in [100.0, 1000.0, 3000.0] {
        let mut yd = 0.0;
        while (k as f64) < t_s / period_s {
            yd = d.step(1.0);
            k += 1;
        }
        let yc = continuous_step((k as f64 - 0.5) * period_s);
        assert!((yd / yc - 1.0).abs() < 1e-6, "t = {t_s}: {yd} vs {yc}");
    }
}

/// Closed-loop windup tests: controller at 1 kHz on the exact nominal plant (no current-loop lag).
mod windup {
    use super::*;
    use rtd_model::{JointParams, JointPlant, PlantState};

    #[derive(Clone, Copy, PartialEq)]
    enum Limit {
        None,
        AntiWindup(f64),
        ClampOnly(f64),
    }

    /// Overshoot (fraction of `r`) of a step to `r`, the plant held at 0 for the first `blocked_s` seconds;
    /// also returns the number of saturated cycles.
    fn overshoot(r: f64, limit: Limit, blocked_s: f64) -> (f64, usize) {
        let period_s = 1e-3;
        let mut ctrl = DiscreteController::tustin(&kr(), period_s).unwrap();
        let mut plant = JointPlant::new(&JointParams::paper_nominal(), PlantState::default());
        let (mut max, mut saturated) = (f64::MIN, 0);
        for k in 0..20_000 {
            if f64::from(k) * period_s < blocked_s {
                plant.set_state(PlantState::default());
            }
            let y = plant.state().position_rad;
            max = max.max(y);
            let e = r - y;
            let u = match limit {
                Limit::None => ctrl.step(e),
                Limit::AntiWindup(l) => ctrl.step_limited(e, l),
                Limit::ClampOnly(l) => ctrl.step(e).clamp(-l, l),
            };
            if let Limit::AntiWindup(l) | Limit::ClampOnly(l) = limit {
                saturated += usize::from(u.abs() >= l);
            }
            plant.step(period_s, u, 0.0);
        }
        (max / r - 1.0, saturated)
    }

    const R: f64 = 3.0 * core::f64::consts::FRAC_PI_2;

    #[test]
    fn anti_windup_limits_overshoot_after_long_saturation() {
        // Linear reference: the unsaturated loop overshoots by ~1.8 % (peak |i_q| 8.3 A for this step).
        let (linear, _) = overshoot(R, Limit::None, 0.0);
        assert!((0.01..0.03).contains(&linear), "linear overshoot {linear}");
        for limit_a in [1.0, 0.3] {
            let (aw, sat_aw) = overshoot(R, Limit::AntiWindup(limit_a), 0.0);
            let (naive, sat_naive) = overshoot(R, Limit::ClampOnly(limit_a), 0.0);
            assert!(
                sat_aw > 50 && sat_naive > 50,
                "saturated for {sat_aw} / {sat_naive} ms"
            );
            // With anti-windup: no worse than the linear loop; with a bare clamp: 9–11 %.
            assert!(aw <= linear + 0.002, "{limit_a} A: anti-windup overshoot {aw}");
            assert!(naive > 4.0 * linear, "{limit_a} A: clamp-only overshoot {naive}");
        }
    }

    #[test]
    fn anti_windup_after_a_blocked_joint() {
        // Joint blocked for 3 s, then released. With the limit below the controller's non-integrating output
        // (0.3 A < ~0.6 A for this error) the slow state stays put and the recovery is clean; with 1 A the
        // slow state is allowed to supply the missing 0.4 A, which it must unwind after release (41 %
        // overshoot, vs 70 % with a bare clamp). The daemon's saturation-time fault is the answer to a
        // blocked joint.
        let (aw_low, _) = overshoot(R, Limit::AntiWindup(0.3), 3.0);
        let (naive_low, _) = overshoot(R, Limit::ClampOnly(0.3), 3.0);
        assert!(aw_low < 0.01, "{aw_low}");
        assert!(naive_low > 0.5, "{naive_low}");
        let (aw_high, _) = overshoot(R, Limit::AntiWindup(1.0), 3.0);
        let (naive_high, _) = overshoot(R, Limit::ClampOnly(1.0), 3.0);
        assert!(
            aw_high < 0.5 && aw_high < naive_high - 0.2,
            "{aw_high} vs {naive_high}"
        );
    }
}

#[test]
fn pi_controller_has_an_exact_integrator_and_holds_a_loaded_output() {
    // K(s) = (2s + 1)/s: the pole at s = 0 maps to ε = 0 exactly, so the loaded output is held forever.
    let tf = TransferFunction::new(&[2.0, 1.0], &[1.0, 0.0]).unwrap();
    let mut d = DiscreteController::tustin(&tf, 1e-3).unwrap();
    assert_eq!(d.dc_gain(), None);
    assert_eq!(d.sections().last().map(|s| s.a0), Some(0.0));
    d.reset_to_output(3.0).unwrap();
    for _ in 0..100_000 {
        assert!((d.step(0.0) - 3.0).abs() < 1e-12);
    }
    // Conditional integration: saturated against +1 with a positive error, the integrator does not grow, so
    // the output leaves the limit as soon as the error changes sign.
    d.reset();
    for _ in 0..5000 {
        assert_eq!(d.step_limited(1.0, 1.0), 1.0);
    }
    assert!(d.step_limited(-0.01, 1.0) < 0.0);
}

mod random_systems {
    use super::*;
    use proptest::prelude::*;

    /// A stable real root or a complex pair, magnitude 1e-3..1e3 rad/s, damping 0.05..1.
    fn roots() -> impl Strategy<Value = Vec<(f64, f64)>> {
        prop::collection::vec((-3.0..3.0_f64, 0.05..1.0_f64, any::<bool>()), 1..=4).prop_map(|v| {
            v.into_iter()
                .map(|(lg, zeta, complex)| {
                    let w = 10f64.powf(lg);
                    if complex {
                        (-zeta * w, w * (1.0 - zeta * zeta).sqrt())
                    } else {
                        (-w, 0.0)
                    }
                })
                .collect()
        })
    }

    fn poly_from(roots: &[(f64, f64)]) -> Vec<f64> {
        roots.iter().fold(vec![1.0], |p, &(re, im)| {
            if im == 0.0 {
                polymul(&p, &[1.0, -re])
            } else {
                polymul(&p, &[1.0, -2.0 * re, re * re + im * im])
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// Any stable proper transfer function up to order 8: the realization's frequency response is the
        /// continuous one at the warped frequency, and the DC gains agree.
        #[test]
        fn tustin_realization_matches_continuous(
            poles in roots(), zeros in roots(), gain in 0.1..100.0_f64, drop in 0usize..3
        ) {
            let den = poly_from(&poles);
            // Proper, and biproper or strictly proper by `drop` degrees: drop zero groups until it fits.
            let max_num_degree = (den.len() - 1).saturating_sub(drop);
            let mut zeros = zeros;
            while poly_from(&zeros).len() - 1 > max_num_degree {
                zeros.pop();
            }
            let num = poly_from(&zeros);
            let num: Vec<f64> = num.iter().map(|c| c * gain).collect();
            let tf = TransferFunction::new(&num, &den).unwrap();
            for period_s in PERIODS_S {
                // Roots beyond Nyquist are legal; a root exactly at 2/T is not, and is not generated
                // (negative).
                let d = DiscreteController::tustin(&tf, period_s).unwrap();
                prop_assert_eq!(d.order(), tf.order());
                for w in frequencies(period_s).step_by(10) {
                    let want = tf.freq_response((2.0 / period_s) * (w * period_s / 2.0).tan());
                    let got = d.freq_response(w);
                    prop_assert!(rel_err(got, want) < 1e-9, "T = {}, ω = {}: {} vs {}", period_s, w, got, want);
                }
                let (dc_d, dc_c) = (d.dc_gain().unwrap(), tf.dc_gain().unwrap());
                prop_assert!((dc_d / dc_c - 1.0).abs() < 1e-9, "DC {} vs {}", dc_d, dc_c);
            }
        }
    }
}
