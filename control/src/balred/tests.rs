use nalgebra::DMatrix;

use super::*;
use crate::hinf::mixsens::{Weights, generalized_plant};
use crate::hinf::{HinfOptions, hinf_norm, synthesize};
use crate::tf::TransferFunction;

/// A stable 6th-order SISO model: three resonances and mixed residues.
fn sixth_order() -> StateSpace {
    let a = DMatrix::from_row_slice(
        6,
        6,
        &[
            -0.5, 3.0, 0.0, 0.0, 0.0, 0.0, //
            -3.0, -0.5, 1.0, 0.0, 0.0, 0.0, //
            0.0, 0.0, -2.0, 10.0, 0.0, 0.0, //
            0.0, 0.0, -10.0, -2.0, 2.0, 0.0, //
            0.0, 0.0, 0.0, 0.0, -40.0, 0.0, //
            0.0, 0.0, 0.0, 0.0, 0.0, -200.0,
        ],
    );
    let b = DMatrix::from_row_slice(6, 1, &[0.0, 1.0, 0.5, 1.0, 3.0, 20.0]);
    let c = DMatrix::from_row_slice(1, 6, &[1.0, 0.0, 2.0, 0.5, 1.0, 1.0]);
    StateSpace::new(a, b, c, DMatrix::from_element(1, 1, 0.1), Domain::Continuous).unwrap()
}

#[test]
fn truncation_error_lies_between_the_next_hankel_value_and_the_bound() {
    let g = sixth_order();
    for order in 1..6 {
        let red = balanced_truncation(&g, order).unwrap();
        assert_eq!(red.reduced.states(), order);
        let err = hinf_norm(&parallel(&g, &red.reduced, -1.0).unwrap())
            .unwrap()
            .value;
        let next = red.hankel_singular_values[order];
        eprintln!(
            "order {order}: error {err:.4e}, σ_(r+1) {next:.4e}, bound {:.4e}",
            red.error_bound
        );
        assert!(
            err <= red.error_bound * (1.0 + 1e-6),
            "order {order}: {err} > {}",
            red.error_bound
        );
        assert!(
            err >= next * (1.0 - 1e-6),
            "order {order}: {err} < σ_(r+1) = {next}"
        );
    }
    // Full order: the same system (error at rounding level).
    let full = balanced_truncation(&g, 6).unwrap();
    assert!(
        hinf_norm(&parallel(&g, &full.reduced, -1.0).unwrap())
            .unwrap()
            .value
            < 1e-8
    );
    assert_eq!(full.error_bound, 0.0);
}

#[test]
fn an_antistable_pole_is_kept_and_only_the_stable_part_reduced() {
    let stable = sixth_order();
    let unstable = StateSpace::controllable(&TransferFunction::new(&[2.0], &[1.0, -1.0]).unwrap());
    let g = parallel(&stable, &unstable, 1.0).unwrap();
    let red = balanced_truncation(&g, 3).unwrap();
    assert_eq!(red.antistable_states, 1);
    let poles = red.reduced.poles().unwrap();
    assert!(
        poles
            .iter()
            .any(|p| (p.re - 1.0).abs() < 1e-9 && p.im.abs() < 1e-9),
        "{poles:?}"
    );
    // The error is the stable part's: reduce it alone and compare the bound.
    let alone = balanced_truncation(&stable, 2).unwrap();
    assert!((alone.error_bound - red.error_bound).abs() < 1e-9 * alone.error_bound);
    assert!(matches!(
        balanced_truncation(&g, 0),
        Err(BalredError::Order { min: 1, .. })
    ));
}

#[test]
fn the_joints_hinf_controller_reduces_to_third_order_within_the_bound() {
    let k = rtd_model::JointParams::paper_nominal().coefficients();
    let (num, den) = k.transfer_function();
    let g = StateSpace::controllable(&TransferFunction::new(&num, &den).unwrap());
    let p = generalized_plant(&g, &Weights::paper(), true).unwrap();
    let syn = synthesize(&p, &HinfOptions::default()).unwrap();
    let red = balanced_truncation(&syn.controller, 3).unwrap();
    let err = hinf_norm(&parallel(&syn.controller, &red.reduced, -1.0).unwrap())
        .unwrap()
        .value;
    eprintln!(
        "K: HSV {:?}, ‖K − K3‖∞ = {err:.4e}, bound {:.4e}",
        red.hankel_singular_values, red.error_bound
    );
    assert!(err <= red.error_bound * (1.0 + 1e-6));
}
