use nalgebra::DMatrix;

use super::mixsens::{Weights, generalized_plant};
use super::norm::{log_space, sweep_peak};
use super::*;
use crate::tf::TransferFunction;

fn ss(a: &[f64], b: &[f64], c: &[f64], d: &[f64], n: usize, m: usize, p: usize) -> StateSpace {
    StateSpace::new(
        DMatrix::from_row_slice(n, n, a),
        DMatrix::from_row_slice(n, m, b),
        DMatrix::from_row_slice(p, n, c),
        DMatrix::from_row_slice(p, m, d),
        Domain::Continuous,
    )
    .unwrap()
}

/// The joint at the paper's nominal values (dry): b/(s(s + a)).
fn joint() -> StateSpace {
    let k = rtd_model::JointParams::paper_nominal().coefficients();
    let (num, den) = k.transfer_function();
    StateSpace::controllable(&TransferFunction::new(&num, &den).unwrap())
}

#[test]
fn hinf_norm_of_a_resonance_matches_its_closed_form() {
    // ω_n²/(s² + 2ζω_n s + ω_n²): peak 1/(2ζ√(1 − ζ²)) at ω_n√(1 − 2ζ²).
    for (zeta, wn) in [(0.1, 3.0), (0.02, 1e3), (0.5, 0.01)] {
        let g = StateSpace::controllable(
            &TransferFunction::new(&[wn * wn], &[1.0, 2.0 * zeta * wn, wn * wn]).unwrap(),
        );
        let norm = hinf_norm(&g).unwrap();
        let exact = 1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt());
        assert!(
            (norm.value - exact).abs() <= 2e-6 * exact,
            "ζ {zeta}: {} vs {exact}",
            norm.value
        );
        let w = wn * (1.0 - 2.0 * zeta * zeta).sqrt();
        assert!(
            (norm.frequency_rad_s - w).abs() < 1e-2 * w,
            "{} vs {w}",
            norm.frequency_rad_s
        );
    }
    // Biproper with the peak at infinity: (s + 10)/(s + 1) → 10? no: |jω + 10|/|jω + 1| falls from 10 to 1.
    let g = ss(&[-1.0], &[1.0], &[9.0], &[1.0], 1, 1, 1);
    assert!((hinf_norm(&g).unwrap().value - 10.0).abs() < 1e-5);
    // Unstable: an error, not a number.
    assert!(matches!(
        hinf_norm(&ss(&[1.0], &[1.0], &[1.0], &[0.0], 1, 1, 1)),
        Err(HinfError::Unstable { .. })
    ));
}

#[test]
fn a_static_plant_reaches_the_parrott_bound() {
    // No states: z = D11 w + D12 u, y = D21 w. γ_opt = max(σ̄[D1111 D1112], σ̄[D1111; D1121]) (Parrott).
    let d = [0.3, 0.4, 1.0, /**/ 2.0, 0.5, 0.0, /**/ 0.6, 1.0, 0.0];
    let sys = StateSpace::new(
        DMatrix::zeros(0, 0),
        DMatrix::zeros(0, 3),
        DMatrix::zeros(3, 0),
        DMatrix::from_row_slice(3, 3, &d),
        Domain::Continuous,
    )
    .unwrap();
    // z rows 0..2, y row 2; w columns 0..2, u column 2: D12 = [1; 0], D21 = [0.6, 1].
    let plant = GeneralizedPlant::new(sys, 1, 1).unwrap();
    let out = synthesize(&plant, &HinfOptions::default()).unwrap();
    // Rows of D11 that u cannot reach: [2, 0.5]; columns y cannot see: D11·(null space of D21).
    let d11 = DMatrix::from_row_slice(2, 2, &[0.3, 0.4, 2.0, 0.5]);
    let null = DMatrix::from_row_slice(2, 1, &[1.0, -0.6]).normalize();
    let bound = (2.0f64 * 2.0 + 0.25).sqrt().max((&d11 * null).norm());
    assert!(
        (out.gamma - bound).abs() < 2e-4 * bound,
        "{} vs {bound}",
        out.gamma
    );
    assert!(out.achieved.value <= out.gamma * (1.0 + 1e-9));
}

#[test]
fn the_joint_with_the_papers_weights_is_synthesized_and_checked() {
    let p = generalized_plant(&joint(), &Weights::paper(), true).unwrap();
    assert_eq!((p.sys().states(), p.exogenous(), p.errors()), (5, 2, 3));
    let out = synthesize(&p, &HinfOptions::default()).unwrap();
    eprintln!(
        "γ = {} (infeasible {}), achieved {:?}, {} steps",
        out.gamma, out.gamma_infeasible, out.achieved, out.iterations
    );
    assert!(out.achieved.value <= out.gamma * (1.0 + 1e-6));
    // Near the optimum the central controller uses up its γ: a loop far below γ means the bisection
    // rejected feasible γ (as it did before the states were balanced: γ 7.6e5 with a loop of 4.44).
    assert!(
        out.achieved.value >= 0.99 * out.gamma,
        "{} vs γ {}",
        out.achieved.value,
        out.gamma
    );
    assert!(
        (out.gamma - 2.8901).abs() < 0.01 * 2.8901,
        "γ {} (SLICOT: 2.8901)",
        out.gamma
    );
    assert!(out.gamma_infeasible < out.gamma && out.gamma - out.gamma_infeasible <= 1e-4 * out.gamma);
    // The norm is confirmed by a dense sweep (never above it, within 0.1 % of it).
    let peak = sweep_peak(&out.closed_loop, &log_space(1e-5, 1e7, 4000)).unwrap();
    assert!(peak.value <= out.achieved.value * (1.0 + 1e-9) && peak.value >= out.achieved.value * 0.999);
    // Slightly below the reported γ there is no controller.
    assert!(central_controller(&p, out.gamma_infeasible).is_err());
}

#[test]
fn each_failed_assumption_is_named() {
    let g = joint();
    // A strictly proper W_u: D12 = 0.
    let mut w = Weights::paper();
    w.w_u = TransferFunction::new(&[1.0], &[1.0, 100.0]).unwrap();
    let err = synthesize(&generalized_plant(&g, &w, true).unwrap(), &HinfOptions::default()).unwrap_err();
    assert!(matches!(err, HinfError::D12RankDeficient { .. }), "{err}");
    assert!(err.to_string().contains("D12"));
    // Without d, no exogenous input drives the plant's integrator: P21 has a zero at ω = 0.
    let err = synthesize(
        &generalized_plant(&g, &Weights::paper(), false).unwrap(),
        &HinfOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, HinfError::P21AxisZero { omega_rad_s } if omega_rad_s.abs() < 1e-6),
        "{err}"
    );
    // An unstable mode u cannot reach: ẋ₂ = x₂ + w.
    let sys = ss(
        &[-1.0, 0.0, 0.0, 1.0],
        &[1.0, 1.0, 0.0, 1.0, 0.0, 0.0],
        &[1.0, 1.0, 0.0, 0.0, 1.0, 0.0],
        &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        2,
        3,
        3,
    );
    let err = synthesize(
        &GeneralizedPlant::new(sys, 1, 1).unwrap(),
        &HinfOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, HinfError::NotStabilizable { re, .. } if (re - 1.0).abs() < 1e-9),
        "{err}"
    );
}
