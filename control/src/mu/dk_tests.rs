use super::analysis::log_grid;
use super::dfit::DScale;
use super::dk::{DkOptions, dk_iteration, nominal_plant, scaled_plant};
use super::joint::{UncertainJoint, Weights};
use num_complex::Complex64;
use rtd_model::JointParams;

#[test]
fn scaled_plant_scales_the_uncertainty_rows_and_columns_by_the_fitted_magnitudes() {
    let joint = UncertainJoint::paper(JointParams::paper_nominal());
    let p = joint.generalized_plant(&Weights::paper()).unwrap();
    let scales = vec![
        DScale {
            gain: 2.0,
            zeros: vec![1.0],
            poles: vec![30.0],
        },
        DScale::constant(0.3),
        DScale {
            gain: 5.0,
            zeros: vec![100.0],
            poles: vec![3.0],
        },
    ];
    let pd = scaled_plant(&p, &scales).unwrap();
    assert_eq!(pd.states(), p.states() + 4);
    for w in [0.1, 7.0, 400.0] {
        let s = Complex64::new(0.0, w);
        let (m, md) = (p.response(s).unwrap(), pd.response(s).unwrap());
        let dmag = |i: usize| scales.get(i).map_or(1.0, |d| d.magnitude(w));
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                let want = m[(i, j)].norm() * dmag(i) / dmag(j);
                assert!(
                    (md[(i, j)].norm() - want).abs() <= 1e-9 * (1.0 + want),
                    "ω {w} ({i},{j})"
                );
            }
        }
    }
}

#[test]
fn dk_lowers_the_rp_peak_below_the_plain_hinf_controller() {
    // D-scales of order 1 (the default): K₀ is the plain H∞ controller (RP μ 3.34 on this grid).
    let joint = UncertainJoint::paper(JointParams::paper_nominal());
    let r = dk_iteration(&joint, &Weights::paper(), &DkOptions::default()).unwrap();
    for s in &r.steps {
        println!(
            "iteration {}: γ {:.4}, order {}, RS μ {:.4} at {:.3} rad/s, RP μ {:.4} at {:.3} rad/s (lower {:.4}), log-fit error {:.3}, scaled peak {:.4} -> {:.4}",
            s.iteration,
            s.gamma,
            s.controller_order,
            s.rs_peak.0,
            s.rs_peak.1,
            s.rp_peak.0,
            s.rp_peak.1,
            s.rp_lower_peak,
            s.log_fit_error,
            s.scaled_peak.0,
            s.scaled_peak.1
        );
    }
    println!("stop: {:?}, best iteration {}", r.stop, r.best);
    let k0 = &r.steps[0];
    let best = &r.steps[r.best];
    assert!(r.steps.len() >= 2, "no K step after K₀");
    assert!(
        best.rp_peak.0 < 0.98 * k0.rp_peak.0,
        "D-K {} against H∞ {}",
        best.rp_peak.0,
        k0.rp_peak.0
    );
    assert_eq!(r.controller.states(), best.controller_order);
    for (prev, s) in r.steps.iter().zip(r.steps.iter().skip(1)) {
        // μ is the least scaled σ̄ at each frequency, so a fitted D cannot go below the previous loop's μ,
        // and the refinement keeps the best of the log fit's start.
        assert!(
            s.scaled_peak.1 >= prev.rp_peak.0 * (1.0 - 1e-6),
            "iteration {}",
            s.iteration
        );
        assert!(
            s.scaled_peak.1 <= s.scaled_peak.0 * (1.0 + 1e-12),
            "iteration {}",
            s.iteration
        );
        // The new loop's μ is bounded by its scaled norm, which the K step bounds by γ.
        assert!(
            s.rp_peak.0 <= s.gamma * (1.0 + 1e-4),
            "iteration {}: μ {} above γ {}",
            s.iteration,
            s.rp_peak.0,
            s.gamma
        );
        assert!(s.rp_lower_peak <= s.rp_peak.0 * (1.0 + 1e-9));
    }
    let _ = (nominal_plant, log_grid);
}
