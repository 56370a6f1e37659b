//! `joint-design mu` end to end: its upper bounds against an independent LMI (cvxpy), lower ≤ upper at
//! every frequency, and its parameter file round trip.

use std::path::{Path, PathBuf};

mod common;

use common::{assert_usage_error, bin, crosscheck, python_or_skip, temp_dir};

fn mu_json(dir: &Path, toml: &str) -> (PathBuf, serde_json::Value) {
    let params = dir.join("mu.toml");
    std::fs::write(&params, toml).unwrap();
    let out = bin()
        .args(["--json", "mu", "--params", params.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = dir.join("mu.json");
    std::fs::write(&report, &out.stdout).unwrap();
    (report, serde_json::from_slice(&out.stdout).unwrap())
}

/// K_r's μ for robust stability and robust performance, dry and at rated depth (the oil loss), against
/// the LMI upper bound of `crosscheck/check_mu.py` within 5 % at every frequency. Skipped without cvxpy
/// unless `CI` is set or `RTD_REQUIRE_CVXPY=1`, which turn a missing install into a failure.
#[test]
fn mu_upper_bounds_agree_with_an_independent_lmi() {
    if !python_or_skip(
        "cvxpy, scipy, numpy",
        "RTD_REQUIRE_CVXPY",
        "mu_upper_bounds_agree_with_an_independent_lmi",
    ) {
        return;
    }
    let dir = temp_dir("mu-lmi");
    let kd = rtd_model::oil::rated_depth_oil_damping(80.0);
    for (case, extra) in [
        ("dry", String::new()),
        (
            "oil",
            format!(
                "[joint]\ninertia_kgm2 = 9.6e-6\ntorque_constant_nm_per_a = 0.132\n\
                 viscous_damping_nms_per_rad = 2e-5\ngear_ratio = 80.0\noil_damping_nms_per_rad = {kd}\n"
            ),
        ),
    ] {
        let (report, v) = mu_json(
            &dir,
            &format!("points = 13\nreal_grid = 0\nband_rad_s = [1e-3, 1e4]\n{extra}"),
        );
        for p in v["points"].as_array().unwrap() {
            for (lo, up) in [("rs_lower", "rs_upper"), ("rp_lower", "rp_upper")] {
                let (l, u) = (p[lo].as_f64().unwrap(), p[up].as_f64().unwrap());
                assert!(
                    l <= u * (1.0 + 1e-9),
                    "{case}: {lo} {l} > {up} {u} at {}",
                    p["omega_rad_s"]
                );
            }
        }
        let text = crosscheck("check_mu.py", &report);
        println!("{case}:\n{text}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// (`mu --print-params` round-trips in `cli.rs` with the other commands.)
#[test]
fn a_band_that_is_not_increasing_is_a_usage_error_naming_the_key() {
    let dir = temp_dir("mu-params");
    assert_usage_error(&dir, "mu", "band_rad_s = [10.0, 1.0]\n", "band_rad_s");
    std::fs::remove_dir_all(&dir).unwrap();
}
