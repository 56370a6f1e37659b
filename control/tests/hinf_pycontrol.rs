//! H∞ optimum of the joint's mixed-sensitivity problem against SLICOT (slycot, through python-control's
//! interconnect): `control/crosscheck/hinfsyn.py` builds the generalized plant on its own from the transfer
//! functions and bisects on SB10FD's central controller (γ achieved when its closed loop is stable with a
//! norm ≤ γ). python-control's `hinfsyn` (SB10AD) is printed beside it: with the paper's W_y its γ (0.49)
//! is not achieved by its own controller (closed-loop norm 2649), so it is not the reference. Fails (not
//! skips) without python-control or slycot when `CI` is set or `RTD_REQUIRE_PYCONTROL=1`.

use std::path::Path;
use std::process::Command;

use rtd_control::TransferFunction;
use rtd_control::hinf::mixsens::{Weights, generalized_plant};
use rtd_control::hinf::{HinfOptions, synthesize};
use rtd_control::ss::StateSpace;

fn pycontrol_available() -> bool {
    Command::new("python3")
        .args(["-c", "import control, slycot, numpy"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn coeffs(tf: &TransferFunction) -> String {
    let list = |c: &[f64]| c.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(",");
    format!("{}/{}", list(tf.num()), list(tf.den()))
}

/// SLICOT's figures for the joint b/(s(s + a)) and `weights`: (SB10FD optimum, its closed loop's norm,
/// hinfsyn's γ, hinfsyn's closed loop's norm).
fn python_gamma(a: f64, b: f64, w: &Weights) -> [f64; 4] {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("crosscheck/hinfsyn.py");
    let mut cmd = Command::new("python3");
    cmd.arg(script)
        .arg(format!("{a:e}"))
        .arg(format!("{b:e}"))
        .arg(coeffs(&w.w_e))
        .arg(coeffs(&w.w_u));
    if let Some(wy) = &w.w_y {
        cmd.arg(coeffs(wy));
    }
    let out = cmd.output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let field = |name: &str| -> f64 {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .unwrap_or_else(|| panic!("no {name} in {text}"))
            .trim()
            .parse()
            .unwrap()
    };
    [
        field("gamma "),
        field("closed_loop_norm "),
        field("hinfsyn_gamma "),
        field("hinfsyn_closed_loop_norm "),
    ]
}

fn ours(a: f64, b: f64, w: &Weights) -> (f64, f64) {
    let g = StateSpace::controllable(&TransferFunction::new(&[b], &[1.0, a, 0.0]).unwrap());
    let out = synthesize(&generalized_plant(&g, w, true).unwrap(), &HinfOptions::default()).unwrap();
    (out.gamma, out.achieved.value)
}

#[test]
fn hinf_optimum_agrees_with_python_control() {
    if !pycontrol_available() {
        rtd_test_support::skip_unless_required(
            &["RTD_REQUIRE_PYCONTROL"],
            "hinf_optimum_agrees_with_python_control",
            "`python3 -c 'import control, slycot, numpy'` fails: install them with `pip install control slycot numpy`",
        );
        return;
    }
    let k = rtd_model::JointParams::paper_nominal().coefficients();
    let tf = |n: &[f64], d: &[f64]| TransferFunction::new(n, d).unwrap();
    let paper = Weights::paper();
    let variants = [
        ("paper", paper.clone()),
        (
            "no W_y",
            Weights {
                w_y: None,
                ..paper.clone()
            },
        ),
        (
            "W_y static 0.1",
            Weights {
                w_y: Some(tf(&[0.1], &[1.0])),
                ..paper.clone()
            },
        ),
        (
            "W_u pole 7.5e3",
            Weights {
                w_u: tf(&[1e2, 7.538e2], &[1.0, 7.538e3]),
                ..paper.clone()
            },
        ),
    ];
    for (name, w) in &variants {
        let (g, achieved) = ours(k.a_per_s, k.b_rad_s2_per_a, w);
        let [sg, sn, hg, hn] = python_gamma(k.a_per_s, k.b_rad_s2_per_a, w);
        eprintln!(
            "{name}: rtd-control γ {g:.6} (closed loop {achieved:.6}); SLICOT SB10FD γ {sg:.6} (closed loop {sn:.6}); hinfsyn γ {hg:.6} (closed loop {hn:.6})"
        );
        let rel = (g - sg).abs() / sg;
        assert!(
            rel < 0.01,
            "{name}: γ {g} vs SLICOT's {sg} ({:.2} %)",
            rel * 100.0
        );
        assert!(
            achieved <= g * (1.0 + 1e-6) && achieved >= sg * 0.99,
            "{name}: achieved {achieved}"
        );
    }
}
