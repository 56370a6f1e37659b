//! `joint-design synthesize` end to end: the paper's joint and weights give γ at the H∞ optimum
//! (2.8902, SLICOT's 2.8901: control/tests/hinf_pycontrol.rs), a third-order controller whose
//! `[joint.controller]` snippet `rtd --check-config` accepts in the shipped simulator configuration, and
//! analyze's report of it beside K_r's. A failed assumption is a usage error that names it.

use std::path::Path;
use std::process::Command;

mod common;

use common::{assert_usage_error, bin, temp_dir};

/// config/sim.toml with its `period_us` and `[joint.controller]`'s coefficients replaced by the snippet's.
fn sim_config_with(snippet: &str) -> String {
    let sim =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/sim.toml")).unwrap();
    let take = |key: &str| {
        snippet
            .lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("no {key} in the snippet:\n{snippet}"))
            .to_string()
    };
    // The file has one controller: its `numerator = ` and `denominator = ` lines are the only ones.
    let out: Vec<String> = sim
        .lines()
        .map(|l| {
            ["period_us = ", "numerator = ", "denominator = "]
                .iter()
                .find(|k| l.starts_with(**k))
                .map_or_else(|| l.to_string(), |k| take(k))
        })
        .collect();
    out.join("\n") + "\n"
}

#[test]
fn synthesize_gives_a_third_order_controller_that_rtd_accepts() {
    let dir = temp_dir("ok");
    let params = dir.join("p.toml");
    std::fs::write(&params, "random_plants = 2\nhorizon_s = 2.0\n").unwrap();
    let out = bin()
        .args(["--json", "synthesize", "--params", params.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let gamma = v["gamma"].as_f64().unwrap();
    assert!((gamma - 2.8901).abs() < 0.01 * 2.8901, "γ = {gamma}");
    let full = v["norms"][0]["closed_loop_norm"].as_f64().unwrap();
    assert!(
        full <= gamma * (1.0 + 1e-6) && full > 0.99 * gamma,
        "{full} vs {gamma}"
    );
    let den = v["controller"]["denominator"].as_array().unwrap();
    assert_eq!(den.len(), 4, "third order: {den:?}");
    // The reduced controller stabilizes P (a norm, not null) and K_r's figure is there to compare.
    assert!(v["norms"][1]["closed_loop_norm"].as_f64().is_some());
    assert!(v["norms"][2]["closed_loop_norm"].as_f64().unwrap() > gamma);
    assert_eq!(v["analyze"]["continuous"].as_array().unwrap().len(), 3);
    assert_eq!(v["analyze_kr"]["continuous"].as_array().unwrap().len(), 3);

    assert_rtd_accepts(&dir, v["discretize"]["config_snippet"].as_str().unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_strictly_proper_control_weight_is_refused_naming_d12() {
    let dir = temp_dir("d12");
    let params = dir.join("p.toml");
    std::fs::write(
        &params,
        "random_plants = 0\n[weights.w_e]\nnumerator = [0.1, 0.0995]\ndenominator = [1.0, 0.000995]\n\
         [weights.w_u]\nnumerator = [1.0]\ndenominator = [1.0, 100.0]\n",
    )
    .unwrap();
    let out = bin()
        .args(["synthesize", "--params", params.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("D12 is not of full column rank"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `rtd --check-config` accepts config/sim.toml with `snippet`'s controller and period.
fn assert_rtd_accepts(dir: &Path, snippet: &str) {
    let config = dir.join("rtd.toml");
    let text = sim_config_with(snippet);
    assert!(
        !text
            .lines()
            .filter(|l| !l.trim_start().starts_with('#'))
            .any(|l| l.contains("173.7")),
        "K_r's numerator is still in:\n{text}"
    );
    std::fs::write(&config, &text).unwrap();
    let rtd = rtd_test_support::daemon::rtd_binary(env!("CARGO_BIN_EXE_joint-design"));
    let check = Command::new(rtd)
        .arg("--check-config")
        .arg(&config)
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "rtd --check-config refused the snippet:\n{}{}\n{text}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );
}

/// `synthesize --method dk`: D-K's steps are reported, the best RP μ is below the plain H∞ controller's
/// (iteration 0), the reduced controller's μ is in the report and its snippet passes `rtd
/// --check-config`; and `joint-design mu` of that reduced controller agrees with the independent LMI
/// (`crosscheck/check_mu.py`, within 5 % at every frequency; skipped without cvxpy unless `CI` or
/// `RTD_REQUIRE_CVXPY=1`). A coarse grid (11 ω) and one K step keep it short in a debug build.
#[test]
fn dk_lowers_rp_mu_below_hinf_and_rtd_accepts_its_reduced_controller() {
    let dir = temp_dir("dk");
    let params = dir.join("p.toml");
    std::fs::write(
        &params,
        "random_plants = 0\nhorizon_s = 1.0\n[mu]\npoints = 11\nmax_iterations = 1\n",
    )
    .unwrap();
    let out = bin()
        .args([
            "--json",
            "synthesize",
            "--method",
            "dk",
            "--order",
            "4",
            "--params",
        ])
        .arg(&params)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let steps = v["dk"]["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 2, "K₀ and one K step: {steps:?}");
    let rp = |s: &serde_json::Value| s["rp"][0].as_f64().unwrap();
    let (hinf, dk) = (rp(&steps[0]), rp(&steps[1]));
    println!("RP μ: plain H∞ {hinf:.4}, D-K {dk:.4}");
    assert!(dk < 0.98 * hinf, "D-K {dk} against H∞ {hinf}");
    assert_eq!(v["dk"]["best"].as_u64(), Some(1));
    let mu = v["mu"].as_array().unwrap();
    let reduced_rp = mu[1]["rp"][0].as_f64().expect("the reduced loop is stable");
    let kr_rp = mu[2]["rp"][0].as_f64().unwrap();
    println!("RP μ: D-K reduced to 4 {reduced_rp:.4}, K_r {kr_rp:.4}");
    assert!(
        reduced_rp < kr_rp && reduced_rp < 1.01 * dk,
        "{reduced_rp} vs {dk}, K_r {kr_rp}"
    );
    assert_rtd_accepts(&dir, v["discretize"]["config_snippet"].as_str().unwrap());

    if !common::python_or_skip(
        "cvxpy, scipy, numpy",
        "RTD_REQUIRE_CVXPY",
        "dk_lowers_rp_mu_below_hinf_and_rtd_accepts_its_reduced_controller",
    ) {
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    }
    let c = &v["controller"];
    let mu_params = dir.join("mu.toml");
    std::fs::write(
        &mu_params,
        format!(
            "points = 13\nreal_grid = 0\nband_rad_s = [1e-2, 1e3]\n[controller]\nnumerator = {}\ndenominator = {}\n",
            c["numerator"], c["denominator"]
        ),
    )
    .unwrap();
    let out = bin()
        .args(["--json", "mu", "--params"])
        .arg(&mu_params)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = dir.join("mu.json");
    std::fs::write(&report, &out.stdout).unwrap();
    println!("{}", common::crosscheck("check_mu.py", &report));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_mu_band_that_is_not_increasing_is_a_usage_error_naming_the_key() {
    let dir = temp_dir("synth-mu-band");
    assert_usage_error(
        &dir,
        "synthesize",
        "[mu]\nband_rad_s = [10.0, 1.0]\n",
        "mu.band_rad_s",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
