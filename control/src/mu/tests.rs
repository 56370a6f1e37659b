use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::analysis::{closed_loop_at, lower_lft, upper_lft};
use super::joint::{UncertainJoint, Weights};
use super::lower::{lower_bound, real_lower_bound};
use super::structure::{BlockKind, CMatrix, Structure};
use super::upper::upper_bound;
use crate::ss::StateSpace;
use crate::tf::TransferFunction;
use rtd_model::JointParams;
use rtd_model::plant::LinearCoefficients;

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

fn scalars(n: usize) -> Structure {
    Structure::new(vec![BlockKind::ComplexScalar; n]).unwrap()
}

/// A fixed pseudo-random complex matrix.
fn pseudo(rows: usize, cols: usize, seed: f64) -> CMatrix {
    CMatrix::from_fn(rows, cols, |i, j| {
        let t = seed + 1.37 * i as f64 + 2.71 * j as f64;
        c((t * 1.9).sin() * 2.0, (t * 0.7).cos())
    })
}

#[test]
fn triangular_m_with_scalar_blocks_has_mu_the_largest_diagonal_entry() {
    // det(I − MΔ) = Π(1 − m_ii δ_i): μ = max |m_ii|; the off-diagonal entries only need scaling away.
    let mut m = CMatrix::zeros(3, 3);
    m[(0, 0)] = c(0.5, 0.2);
    m[(1, 1)] = c(-1.2, 0.9); // |·| = 1.5
    m[(2, 2)] = c(0.1, 0.0);
    m[(0, 1)] = c(40.0, -3.0);
    m[(0, 2)] = c(7.0, 2.0);
    m[(1, 2)] = c(-25.0, 10.0);
    let s = scalars(3);
    let up = upper_bound(&m, &s).unwrap();
    let lo = lower_bound(&m, &s).unwrap();
    assert!(up.unscaled > 40.0, "σ̄(M) {}", up.unscaled);
    assert!((up.mu - 1.5).abs() < 1.5e-3, "upper {}", up.mu);
    assert!((lo.mu - 1.5).abs() < 1e-9, "lower {}", lo.mu);
}

#[test]
fn diagonal_m_bounds_are_exact() {
    let m = CMatrix::from_diagonal(&DVector::from_vec(vec![c(0.3, 0.4), c(-2.0, 0.0), c(0.0, 1.0)]));
    let s = scalars(3);
    assert!((upper_bound(&m, &s).unwrap().mu - 2.0).abs() < 1e-12);
    assert!((lower_bound(&m, &s).unwrap().mu - 2.0).abs() < 1e-12);
}

#[test]
fn rank_one_m_has_mu_the_sum_of_products() {
    // M = a bᴴ with complex scalar blocks: μ = Σ |a_i| |b_i| (Packard & Doyle 1993, and upper = μ).
    let a = DVector::from_vec(vec![c(1.0, 2.0), c(-0.5, 0.3), c(3.0, -1.0), c(0.2, 0.0)]);
    let b = DVector::from_vec(vec![c(0.7, -0.1), c(2.0, 2.0), c(-0.3, 0.4), c(5.0, 1.0)]);
    let m = &a * b.adjoint();
    let want: f64 = a.iter().zip(b.iter()).map(|(x, y)| x.norm() * y.norm()).sum();
    let s = scalars(4);
    let up = upper_bound(&m, &s).unwrap();
    let lo = lower_bound(&m, &s).unwrap();
    assert!((up.mu - want).abs() < 2e-3 * want, "upper {} want {want}", up.mu);
    assert!((lo.mu - want).abs() < 1e-9 * want, "lower {} want {want}", lo.mu);
    assert!(up.mu >= lo.mu - 1e-12);
}

#[test]
fn one_full_block_has_mu_the_largest_singular_value() {
    for (rows, cols) in [(3, 3), (4, 2), (2, 5)] {
        let m = pseudo(rows, cols, 0.3);
        let s = Structure::new(vec![BlockKind::ComplexFull {
            outputs: rows,
            inputs: cols,
        }])
        .unwrap();
        let sv = m.clone().svd(false, false).singular_values.max();
        let up = upper_bound(&m, &s).unwrap();
        let lo = lower_bound(&m, &s).unwrap();
        assert!(
            (up.mu - sv).abs() < 1e-12 * sv,
            "{rows}x{cols}: upper {} σ̄ {sv}",
            up.mu
        );
        assert!(
            (lo.mu - sv).abs() < 1e-9 * sv,
            "{rows}x{cols}: lower {} σ̄ {sv}",
            lo.mu
        );
    }
}

#[test]
fn bounds_bracket_mu_and_scalings_help_on_mixed_structures() {
    // Scalars plus a non-square full block (the robust-performance shape of the joint: 3 + 3×2).
    let s = Structure::new(vec![
        BlockKind::ComplexScalar,
        BlockKind::ComplexScalar,
        BlockKind::ComplexScalar,
        BlockKind::ComplexFull {
            outputs: 3,
            inputs: 2,
        },
    ])
    .unwrap();
    for seed in [0.1, 0.9, 2.3, 4.0] {
        let mut m = pseudo(6, 5, seed);
        // Bad scaling between blocks, which D must undo.
        for j in 0..5 {
            m[(0, j)] *= 30.0;
        }
        let up = upper_bound(&m, &s).unwrap();
        let lo = lower_bound(&m, &s).unwrap();
        assert!(lo.mu <= up.mu * (1.0 + 1e-9), "lower {} > upper {}", lo.mu, up.mu);
        assert!(
            up.mu < 0.8 * up.unscaled,
            "scaling gave {} of σ̄ {}",
            up.mu,
            up.unscaled
        );
        // The lower bound's Δ is structured with σ̄ = 1 and makes I − M Δ/μ singular.
        let d = &lo.delta / c(lo.mu, 0.0);
        let det = (CMatrix::identity(6, 6) - &m * &d).determinant();
        assert!(det.norm() < 1e-8, "det {det}");
        assert!(lo.delta[(0, 1)].norm() == 0.0 && lo.delta[(3, 0)].norm() == 0.0);
        let full = lo.delta.view((3, 3), (2, 3)).into_owned();
        assert!((full.svd(false, false).singular_values.max() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn real_lower_bound_finds_real_roots_only() {
    // One real scalar: det(1 − m δ) = 0 for a real δ only if m is real: μ_real = |m| or 0.
    let s = Structure::new(vec![BlockKind::RealScalar]).unwrap();
    let real = CMatrix::from_element(1, 1, c(-2.5, 0.0));
    let complex = CMatrix::from_element(1, 1, c(1.0, 1.0));
    assert!((real_lower_bound(&real, &s, 1.0, 8).unwrap() - 2.5).abs() < 1e-12);
    assert_eq!(real_lower_bound(&complex, &s, 1.0, 8).unwrap(), 0.0);
    // Diagonal: each δ_i alone; the largest real entry wins.
    let s3 = Structure::new(vec![BlockKind::RealScalar; 3]).unwrap();
    let m = CMatrix::from_diagonal(&DVector::from_vec(vec![c(0.5, 0.0), c(3.0, 3.0), c(-1.5, 0.0)]));
    let got = real_lower_bound(&m, &s3, 1.0, 9).unwrap();
    assert!((got - 1.5).abs() < 1e-9, "{got}");
}

fn paper_joint() -> UncertainJoint {
    UncertainJoint::paper(
        JointParams::paper_nominal().with_oil_damping(rtd_model::oil::rated_depth_oil_damping(80.0)),
    )
}

#[test]
fn lft_at_sampled_delta_is_the_plant_built_with_those_parameters() {
    let joint = paper_joint();
    let g = joint.lft().unwrap();
    let deltas = [
        [0.0, 0.0, 0.0],
        [1.0, -1.0, 1.0],
        [-1.0, 1.0, -1.0],
        [0.37, -0.81, 0.12],
        [-0.6, 0.25, 0.95],
    ];
    for delta in deltas {
        let p = joint.at(delta);
        let (num, den) = LinearCoefficients::from_params(&p).transfer_function();
        let direct = TransferFunction::new(&num, &den).unwrap();
        let dm = CMatrix::from_diagonal(&DVector::from_iterator(3, delta.iter().map(|&d| c(d, 0.0))));
        for w in [1e-2, 0.3, 4.0, 16.5, 100.0, 3e3] {
            let s = c(0.0, w);
            let closed = upper_lft(&g.response(s).unwrap(), &dm).unwrap();
            let want = direct.eval(s);
            let got = closed[(0, 0)];
            assert!(
                (got - want).norm() < 1e-10 * want.norm(),
                "δ {delta:?} ω {w}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn generalized_plant_at_zero_delta_gives_the_weighted_loop_functions() {
    let joint = paper_joint();
    let weights = Weights::paper();
    let p = joint.generalized_plant(&weights).unwrap();
    let kr = TransferFunction::paper_kr();
    let k = StateSpace::controllable(&kr);
    let (num, den) = LinearCoefficients::from_params(&joint.nominal).transfer_function();
    let g = TransferFunction::new(&num, &den).unwrap();
    for w in [1e-3, 0.1, 2.0, 30.0, 700.0] {
        let s = c(0.0, w);
        let m = closed_loop_at(&p, &k, w).unwrap();
        let (gs, ks) = (g.eval(s), kr.eval(s));
        let sens = c(1.0, 0.0) / (c(1.0, 0.0) + gs * ks);
        // Columns r (3) and d (4); rows W_e e (3), W_u u (4), W_y θ (5).
        let want = [
            (3, 3, weights.w_e.eval(s) * sens),
            (4, 3, weights.w_u.eval(s) * ks * sens),
            (5, 3, weights.w_y.as_ref().unwrap().eval(s) * gs * ks * sens),
            (3, 4, -weights.w_e.eval(s) * gs * sens),
            (4, 4, -weights.w_u.eval(s) * ks * gs * sens),
            (5, 4, weights.w_y.as_ref().unwrap().eval(s) * gs * sens),
        ];
        for (r, col, v) in want {
            assert!(
                (m[(r, col)] - v).norm() < 1e-9 * v.norm(),
                "ω {w} ({r},{col}): {} vs {v}",
                m[(r, col)]
            );
        }
    }
}

#[test]
fn lower_lft_of_a_scalar_loop_is_the_feedback_formula() {
    // P = [[p11, p12], [p21, p22]], K = k: p11 + p12 k p21/(1 − p22 k).
    let p = DMatrix::from_row_slice(2, 2, &[c(1.0, 1.0), c(2.0, 0.0), c(0.5, -1.0), c(0.3, 0.2)]);
    let k = CMatrix::from_element(1, 1, c(-0.7, 0.4));
    let got = lower_lft(&p, &k).unwrap()[(0, 0)];
    let want = p[(0, 0)] + p[(0, 1)] * k[(0, 0)] * p[(1, 0)] / (c(1.0, 0.0) - p[(1, 1)] * k[(0, 0)]);
    assert!((got - want).norm() < 1e-14);
}

/// The first K step of D-K (D = I): the H∞ controller of the nominal mixed-sensitivity plant (hinf),
/// analysed against the parameter blocks. μ_RP is never below the nominal performance at any frequency,
/// and the nominal performance peak is the controller's achieved H∞ norm (the performance block alone).
#[test]
fn hinf_controller_rp_mu_bounds_its_nominal_performance() {
    use super::analysis::{log_grid, sweep};
    use crate::hinf::{GeneralizedPlant, HinfOptions, mixsens, synthesize};
    let joint = UncertainJoint::paper(JointParams::paper_nominal());
    let g = joint.lft().unwrap();
    // The nominal plant u → θ: the LFT's last channel at Δ = 0.
    let nominal = StateSpace::new(
        g.a().clone(),
        g.b().columns(3, 1).into_owned(),
        g.c().rows(3, 1).into_owned(),
        g.d().view((3, 3), (1, 1)).into_owned(),
        crate::ss::Domain::Continuous,
    )
    .unwrap();
    let weights = Weights::paper();
    let plant: GeneralizedPlant = mixsens::generalized_plant(&nominal, &weights, true).unwrap();
    let hinf = synthesize(&plant, &HinfOptions::default()).unwrap();
    let p = joint.generalized_plant(&weights).unwrap();
    let omegas = log_grid(1e-2, 1e3, 31);
    let kr = StateSpace::controllable(&TransferFunction::paper_kr());
    for (name, k) in [("K_r", &kr), ("H∞", &hinf.controller)] {
        let pts = sweep(&p, k, &omegas, 0).unwrap();
        let max = |f: fn(&super::analysis::MuPoint) -> f64| pts.iter().map(f).fold(0.0, f64::max);
        println!(
            "{name} (order {}): RS μ ≤ {:.4}, RP μ ≤ {:.4} (lower {:.4}), nominal performance {:.4}",
            k.states(),
            max(|p| p.rs_upper),
            max(|p| p.rp_upper),
            max(|p| p.rp_lower),
            max(|p| p.nominal_performance)
        );
        for pt in &pts {
            assert!(
                pt.rp_upper >= pt.nominal_performance * (1.0 - 1e-9),
                "{name} at {}",
                pt.omega_rad_s
            );
            assert!(pt.rp_lower <= pt.rp_upper * (1.0 + 1e-9));
        }
        if name == "H∞" {
            let np = max(|p| p.nominal_performance);
            assert!(
                np <= hinf.gamma * 1.001,
                "nominal performance {np} above γ {}",
                hinf.gamma
            );
        }
    }
}
