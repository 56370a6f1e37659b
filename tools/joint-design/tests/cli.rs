//! The binary end to end: every subcommand runs with the paper's defaults and prints valid JSON;
//! parameter files round-trip through `--print-params`; bad files are usage errors (exit 2); and
//! the loop analysis agrees with an independent computation (python-control), when available.

use rtd_test_support::pipe::{self, Closed};

mod common;

use common::{assert_usage_error, bin, crosscheck, python_or_skip, temp_dir};

fn json(args: &[&str]) -> serde_json::Value {
    let out = bin().arg("--json").args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn every_subcommand_prints_json_with_the_papers_numbers() {
    let v = json(&["viscosity"]);
    assert!((v["at_depth"]["viscosity_pa_s"].as_f64().unwrap() - 0.0790).abs() < 5e-4);
    let c = json(&["compensator"]);
    assert!(c["convergence"]["converged"].as_bool().unwrap());
    let s = json(&["seal", "--rule", "weights", "--weights", "1,1,1"]);
    assert!((s["normalization"]["contact_pressure_pa"]["min"].as_f64().unwrap() - 0.809e7).abs() < 0.01e7);
    assert!(s["selected"]["indicators"]["delta_m"].as_f64().unwrap() < 0.21e-3);
    let o = json(&["oil-loss", "--depth-m", "500"]);
    assert_eq!(o["at_depth"]["depth_m"].as_f64().unwrap(), 500.0);
    let d = json(&["discretize", "--period-us", "2000"]);
    assert_eq!(d["params"]["period_us"].as_u64().unwrap(), 2000);
    let dir = temp_dir("short");
    let p = dir.join("a.toml");
    std::fs::write(&p, "horizon_s = 1.0\nrandom_plants = 1\n").unwrap();
    let a = json(&["analyze", "--params", p.to_str().unwrap()]);
    assert_eq!(a["continuous"].as_array().unwrap().len(), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn print_params_round_trips_and_unknown_keys_are_usage_errors() {
    let dir = temp_dir("params");
    for cmd in [
        "viscosity",
        "compensator",
        "seal",
        "oil-loss",
        "analyze",
        "discretize",
        "mu",
    ] {
        let out = bin().args([cmd, "--print-params"]).output().unwrap();
        assert!(out.status.success(), "{cmd}");
        let file = dir.join(format!("{cmd}.toml"));
        std::fs::write(&file, &out.stdout).unwrap();
        let again = bin()
            .args([cmd, "--print-params", "--params", file.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            again.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&again.stderr)
        );
        assert_eq!(out.stdout, again.stdout, "{cmd}");
    }
    assert_usage_error(&dir, "compensator", "no_such_key = 1\n", "no_such_key");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The figures of `analyze` (poles, margins, step metrics of the nominal plant and 20 random
/// plants, continuous and discrete; margins and load-step response with and without the disturbance
/// observer on the nominal and corner plants) against python-control. Skipped without python-control unless
/// `CI` is set or `RTD_REQUIRE_PYCONTROL=1`, which turn a missing install into a failure (`rtd-test-support`).
#[test]
fn analyze_agrees_with_python_control() {
    if !python_or_skip(
        "control, scipy, numpy",
        "RTD_REQUIRE_PYCONTROL",
        "analyze_agrees_with_python_control",
    ) {
        return;
    }
    let dir = temp_dir("crosscheck");
    let params = dir.join("cc.toml");
    // The lag model of the current loop is rational, so python-control rebuilds it exactly.
    std::fs::write(
        &params,
        "horizon_s = 5.0\nrandom_plants = 20\n\n[current_loop]\nkind = \"lag\"\ntime_constant_s = 0.00125\n",
    )
    .unwrap();
    let report = dir.join("report.json");
    let out = bin()
        .args(["--json", "analyze", "--params", params.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::write(&report, &out.stdout).unwrap();
    let text = crosscheck("check_analyze.py", &report);
    assert!(text.contains("checked 42 loops: 0 mismatches"), "{text}");
    // K_r alone and with the observer on the nominal and the 8 corner plants: margins and load step.
    assert!(text.contains("checked 18 observer loops: 0 mismatches"), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `joint-design ARGS` with `stream` a pipe whose read end is already closed (every write to it fails
/// with `EPIPE`): exit code and the other stream.
fn into_closed_pipe(args: &[&str], stream: Closed) -> (Option<i32>, String) {
    pipe::into_closed_pipe(bin().args(args), stream)
}

#[test]
fn a_closed_stdout_ends_quietly_with_status_0() {
    for args in [
        &["viscosity"][..],
        &["--json", "viscosity"],
        &["viscosity", "--print-params"],
        &["--help"],
    ] {
        let (code, stderr) = into_closed_pipe(args, Closed::Stdout);
        assert_eq!(code, Some(0), "joint-design {args:?}: {stderr}");
        assert!(
            stderr.is_empty(),
            "joint-design {args:?}: nothing on stderr, got:\n{stderr}"
        );
    }
}

/// A standard error that fails every write changes no exit code (it panicked with 101 before
/// rtd-cli-support's `errln!`): a missing parameter file, a usage error.
#[test]
fn a_closed_stderr_keeps_every_exit_code() {
    for (args, want) in [
        (&["discretize", "--params", "/nonexistent/p.toml"][..], 2),
        (&["frobnicate"], 2),
    ] {
        let (code, stdout) = into_closed_pipe(args, Closed::Stderr);
        assert_eq!(code, Some(want), "joint-design {args:?}: {stdout}");
    }
}
