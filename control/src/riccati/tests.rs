use nalgebra::DMatrix;

use super::*;

fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, v)
}

#[test]
fn scalar_riccati_matches_its_closed_form() {
    // 2 a x − g x² + q = 0  ⇒  x = (a + √(a² + g q)) / g, for unstable, stable and near-zero a.
    for (a, g, q) in [
        (1.0, 2.0, 3.0),
        (-5.0, 0.5, 1e-3),
        (1e-6, 1.0, 1.0),
        (300.0, 1e-4, 7.0),
    ] {
        let sol = solve(&m(1, 1, &[a]), &m(1, 1, &[g]), &m(1, 1, &[q])).unwrap();
        let exact: f64 = (a + (a * a + g * q).sqrt()) / g;
        assert!(
            (sol.x[(0, 0)] - exact).abs() <= 1e-12 * exact.abs().max(1.0),
            "{a} {g} {q}: {} vs {exact}",
            sol.x
        );
        assert!(sol.closed_loop_max_real < 0.0);
    }
}

#[test]
fn double_integrator_lqr_is_sqrt3_one_one_sqrt3() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let sol = care(&a, &b, &DMatrix::identity(2, 2), &m(1, 1, &[1.0])).unwrap();
    let s3 = 3f64.sqrt();
    assert!(
        (&sol.x - m(2, 2, &[s3, 1.0, 1.0, s3])).norm() < 1e-12,
        "{}",
        sol.x
    );
    assert!(sol.residual < 1e-14);
}

#[test]
fn an_unobservable_oscillator_puts_eigenvalues_on_the_imaginary_axis() {
    // ±2j undamped, Q = 0: the Hamiltonian keeps ±2j.
    let a = m(2, 2, &[0.0, 1.0, -4.0, 0.0]);
    let g = m(2, 2, &[0.0, 0.0, 0.0, 1.0]);
    let err = solve(&a, &g, &DMatrix::zeros(2, 2)).unwrap_err();
    let RiccatiError::ImaginaryAxis { im, .. } = err else {
        panic!("{err:?}")
    };
    assert!((im.abs() - 2.0).abs() < 1e-6, "{err}");
    assert!(err.to_string().contains("imaginary axis"));
}

#[test]
fn an_unstabilizable_mode_has_no_stabilizing_solution() {
    // ẋ = x with no input: the stable subspace of H is vertical.
    let err = solve(&m(1, 1, &[1.0]), &m(1, 1, &[0.0]), &m(1, 1, &[1.0])).unwrap_err();
    assert_eq!(err, RiccatiError::NoGraphForm);
}

#[test]
fn an_indefinite_g_as_in_hinf_is_solved_with_a_small_residual() {
    // G = B2 B2ᵀ − γ⁻² B1 B1ᵀ with γ = 2 on a lightly damped 3-state plant.
    let a = m(3, 3, &[0.0, 1.0, 0.0, -2.0, -0.1, 1.0, 0.0, 0.0, -10.0]);
    let b1 = m(3, 1, &[0.0, 1.0, 0.0]);
    let b2 = m(3, 1, &[0.0, 0.0, 10.0]);
    let g = &b2 * b2.transpose() - &b1 * b1.transpose() * 0.25;
    let q = DMatrix::identity(3, 3);
    let sol = solve(&a, &g, &q).unwrap();
    assert!(sol.residual < 1e-12, "{}", sol.residual);
    let r = a.transpose() * &sol.x + &sol.x * &a - &sol.x * &g * &sol.x + &q;
    assert!(r.norm() < 1e-10);
}

#[test]
fn mismatched_dimensions_are_named() {
    let err = solve(
        &DMatrix::zeros(2, 2),
        &DMatrix::zeros(3, 3),
        &DMatrix::zeros(2, 2),
    )
    .unwrap_err();
    assert_eq!(err, RiccatiError::Dimensions { what: "G" });
}
