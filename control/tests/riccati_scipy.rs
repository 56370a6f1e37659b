//! The Riccati solver against scipy's `solve_continuous_are` (an independent implementation: ordered QZ
//! of the extended pencil), on a spread of plants: LQR forms with cross-scaled states, a plant with a
//! pole at the origin, and one with modes from 1e-3 to 1e5 rad/s. Skipped without scipy unless `CI` is set
//! or `RTD_REQUIRE_PYCONTROL=1` (rtd-test-support), where a missing install fails the test.

use std::process::Command;

use nalgebra::DMatrix;
use rtd_control::riccati::care;

fn scipy_available() -> bool {
    Command::new("python3")
        .args(["-c", "import scipy.linalg, numpy"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn rows(m: &DMatrix<f64>) -> String {
    let r: Vec<String> = m
        .row_iter()
        .map(|row| {
            format!(
                "[{}]",
                row.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(",")
            )
        })
        .collect();
    format!("[{}]", r.join(","))
}

/// scipy's X for (A, B, Q, R).
fn scipy_care(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> DMatrix<f64> {
    let script = format!(
        "import numpy as np, scipy.linalg as sl\nX = sl.solve_continuous_are(np.array({}), np.array({}), np.array({}), np.array({}))\nprint(' '.join(repr(float(v)) for v in X.flatten()))",
        rows(a),
        rows(b),
        rows(q),
        rows(r)
    );
    let out = Command::new("python3").args(["-c", &script]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    DMatrix::from_row_slice(a.nrows(), a.nrows(), &v)
}

#[test]
fn care_agrees_with_scipy() {
    if !scipy_available() {
        rtd_test_support::skip_unless_required(
            &["RTD_REQUIRE_PYCONTROL"],
            "care_agrees_with_scipy",
            "`python3 -c 'import scipy.linalg, numpy'` fails: install them with `pip install scipy numpy`",
        );
        return;
    }
    let m = DMatrix::from_row_slice;
    let cases = [
        // The joint: θ, ω with a = 16.5 1/s (oil), b = 171.9, Q weighting position.
        (
            m(2, 2, &[0.0, 1.0, 0.0, -16.55]),
            m(2, 1, &[0.0, 171.9]),
            m(2, 2, &[100.0, 0.0, 0.0, 1e-3]),
            m(1, 1, &[1.0]),
        ),
        // Four states from 1e-3 to 1e5 rad/s, two inputs.
        (
            m(
                4,
                4,
                &[
                    -1e-3, 1.0, 0.0, 0.0, 0.0, -2.0, 5.0, 0.0, 0.0, 0.0, -50.0, 1e3, 0.0, 0.0, 0.0, -1e5,
                ],
            ),
            m(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1e2, 0.0]),
            m(
                4,
                4,
                &[
                    1.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                ],
            ),
            m(2, 2, &[1.0, 0.2, 0.2, 3.0]),
        ),
        // Unstable and coupled.
        (
            m(3, 3, &[1.0, 2.0, 0.0, -1.0, 0.5, 1.0, 0.0, 3.0, -4.0]),
            m(3, 1, &[1.0, 0.0, 1.0]),
            DMatrix::identity(3, 3),
            m(1, 1, &[0.01]),
        ),
    ];
    for (i, (a, b, q, r)) in cases.iter().enumerate() {
        let ours = care(a, b, q, r).unwrap();
        let theirs = scipy_care(a, b, q, r);
        let rel = (&ours.x - &theirs).norm() / theirs.norm();
        eprintln!(
            "case {i}: ‖X − X_scipy‖/‖X_scipy‖ = {rel:.2e}, residual {:.2e}",
            ours.residual
        );
        assert!(rel < 1e-8, "case {i}: {rel:e}\nours {}\nscipy {theirs}", ours.x);
    }
}
