use super::*;

fn kr() -> TransferFunction {
    TransferFunction::paper_kr()
}

fn plant() -> TransferFunction {
    let k = rtd_model::JointParams::paper_nominal().coefficients();
    let (num, den) = k.transfer_function();
    TransferFunction::new(&num, &den).unwrap()
}

fn test_points() -> Vec<Complex64> {
    [
        (0.0, 0.01),
        (0.0, 1.0),
        (0.0, 37.0),
        (0.0, 500.0),
        (2.0, 3.0),
        (-0.5, 80.0),
    ]
    .iter()
    .map(|&(re, im)| Complex64::new(re, im))
    .collect()
}

fn close(a: Complex64, b: Complex64, rel: f64) -> bool {
    (a - b).norm() <= rel * b.norm().max(1e-300)
}

#[test]
fn canonical_forms_reproduce_the_transfer_function() {
    let biproper = TransferFunction::new(&[2.0, 3.0, 1.0], &[4.0, 1.0, 5.0]).unwrap();
    for tf in [kr(), plant(), biproper] {
        for sys in [StateSpace::controllable(&tf), StateSpace::observable(&tf)] {
            for s in test_points() {
                let got = sys.eval(0, 0, s).unwrap();
                assert!(close(got, tf.eval(s), 1e-12), "{got} vs {} at {s}", tf.eval(s));
            }
        }
    }
}

#[test]
fn zoh_of_first_order_lag_is_exact() {
    let sys = StateSpace::controllable(&TransferFunction::new(&[1.0], &[1.0, 1.0]).unwrap());
    let d = sys.zoh(0.1).unwrap();
    let ad = d.a().get((0, 0)).copied().unwrap();
    let bd = d.b().get((0, 0)).copied().unwrap() * d.c().get((0, 0)).copied().unwrap();
    assert!((ad - (-0.1_f64).exp()).abs() < 1e-15);
    assert!((bd - (1.0 - (-0.1_f64).exp())).abs() < 1e-15);
    assert_eq!(d.domain(), Domain::Discrete { period_s: 0.1 });
    assert_eq!(d.zoh(0.1), Err(SsError::WrongDomain));
}

#[test]
fn controller_state_space_is_the_running_realization() {
    for period_s in [1e-3, 2e-3] {
        let ctrl = DiscreteController::tustin(&kr(), period_s).unwrap();
        let sys = StateSpace::from_controller(&ctrl);
        assert_eq!(sys.states(), 3);
        for w in [1e-3, 0.3, 10.0, 40.0, 300.0, 1400.0] {
            let z = Complex64::from_polar(1.0, w * period_s);
            assert!(
                close(sys.eval(0, 0, z).unwrap(), ctrl.freq_response(w), 1e-8),
                "ω = {w}"
            );
        }
        let mut run = ctrl.clone();
        let inputs: Vec<DVector<f64>> = (0..2000)
            .map(|k| DVector::from_element(1, (f64::from(k) * 0.013).sin()))
            .collect();
        let out = sys.simulate(&inputs).unwrap();
        for (u, y) in inputs.iter().zip(&out) {
            let want = run.step(u[0]);
            assert!(
                (y[0] - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{} vs {want}",
                y[0]
            );
        }
    }
}

#[test]
fn series_and_feedback_match_transfer_function_algebra() {
    let g = StateSpace::controllable(&plant());
    let k = StateSpace::controllable(&kr());
    let open = k.series(&g).unwrap();
    let closed = open
        .feedback(&StateSpace::gain_matrix(1.0, Domain::Continuous))
        .unwrap();
    for s in test_points() {
        let gk = plant().eval(s) * kr().eval(s);
        assert!(close(open.eval(0, 0, s).unwrap(), gk, 1e-12));
        assert!(close(closed.eval(0, 0, s).unwrap(), gk / (gk + 1.0), 1e-10));
    }
    // Feedback with dynamics in the return path: G / (1 + G K).
    let fb = g.feedback(&k).unwrap();
    for s in test_points() {
        let (gs, ks) = (plant().eval(s), kr().eval(s));
        assert!(close(fb.eval(0, 0, s).unwrap(), gs / (gs * ks + 1.0), 1e-10));
    }
}

#[test]
fn unity_feedback_outputs_the_loop_functions() {
    let cl = StateSpace::unity_feedback(
        &StateSpace::controllable(&plant()),
        &StateSpace::controllable(&kr()),
    )
    .unwrap();
    assert_eq!((cl.inputs(), cl.outputs(), cl.states()), (2, 3, 5));
    for s in test_points() {
        let (g, k) = (plant().eval(s), kr().eval(s));
        let one = Complex64::new(1.0, 0.0);
        let s_fn = one / (one + g * k);
        assert!(close(cl.eval(0, 0, s).unwrap(), g * k * s_fn, 1e-10), "T_yr");
        assert!(close(cl.eval(1, 0, s).unwrap(), k * s_fn, 1e-10), "T_ur");
        assert!(close(cl.eval(2, 0, s).unwrap(), s_fn, 1e-10), "S");
        assert!(close(cl.eval(2, 1, s).unwrap(), -g * s_fn, 1e-10), "T_ed");
        assert!(close(cl.eval(0, 1, s).unwrap(), g * s_fn, 1e-10), "T_yd");
    }
    // Nominal closed loop is stable.
    for p in cl.poles().unwrap() {
        assert!(p.re < 0.0, "pole {p}");
    }
}

#[test]
fn unity_feedback_handles_biproper_controllers() {
    // A discrete loop: ZOH plant with the Tustin controller (which has direct feedthrough).
    let period_s = 1e-3;
    let g = StateSpace::controllable(&plant()).zoh(period_s).unwrap();
    let k = StateSpace::from_controller(&DiscreteController::tustin(&kr(), period_s).unwrap());
    let cl = StateSpace::unity_feedback(&g, &k).unwrap();
    for w in [0.1, 5.0, 50.0] {
        let z = Complex64::from_polar(1.0, w * period_s);
        let (gz, kz) = (g.eval(0, 0, z).unwrap(), k.eval(0, 0, z).unwrap());
        let want = gz * kz / (gz * kz + 1.0);
        assert!(close(cl.eval(0, 0, z).unwrap(), want, 1e-9));
    }
    for p in cl.poles().unwrap() {
        assert!(p.norm() < 1.0, "discrete pole {p}");
    }
    // Unit step: the plant has an integrator, so y → 1.
    let y = cl.step_response(0, 20_000).unwrap();
    let last = y.last().unwrap()[0];
    assert!((last - 1.0).abs() < 2e-2, "y(20 s) = {last}");
}

#[test]
fn rejects_mismatched_systems() {
    let c = StateSpace::controllable(&kr());
    let d = c.zoh(1e-3).unwrap();
    assert_eq!(c.series(&d), Err(SsError::DomainMismatch));
    assert_eq!(c.simulate(&[]), Err(SsError::WrongDomain));
    assert_eq!(c.eval(1, 0, Complex64::new(0.0, 1.0)), Err(SsError::Channel));
    assert!(matches!(
        StateSpace::new(
            DMatrix::zeros(2, 2),
            DMatrix::zeros(1, 1),
            DMatrix::zeros(1, 2),
            DMatrix::zeros(1, 1),
            Domain::Continuous
        ),
        Err(SsError::Dimensions { .. })
    ));
    // 1 + D1 D2 = 0: algebraic loop without a solution.
    let g = StateSpace::gain_matrix(1.0, Domain::Continuous);
    let h = StateSpace::gain_matrix(-1.0, Domain::Continuous);
    assert_eq!(g.feedback(&h), Err(SsError::IllPosed));
}

#[test]
fn transfer_function_of_a_realization_round_trips_k_r() {
    let k = kr();
    let back = StateSpace::controllable(&k).transfer_function().unwrap();
    for s in test_points() {
        assert!(close(back.eval(s), k.eval(s), 1e-10), "{s}");
    }
    // Biproper, from the observable form.
    let biproper = TransferFunction::new(&[2.0, 3.0, 1.0], &[1.0, 0.5, 4.0]).unwrap();
    let back = StateSpace::observable(&biproper).transfer_function().unwrap();
    for s in test_points() {
        assert!(close(back.eval(s), biproper.eval(s), 1e-10), "{s}");
    }
}
