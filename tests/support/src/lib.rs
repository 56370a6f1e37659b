//! Test-only: the one rule for a test that cannot run on this machine (no root, a tool or module missing),
//! and the helpers the tests of several crates share ([`pipe`]: a binary run into a closed pipe; [`daemon`]:
//! the `rtd` binary and its simulator configuration on UDP; [`python`]: whether python3 has a peer's modules).
//!
//! Outside CI such a test says why on stderr (`SKIPPED <test>: <reason>`) and passes. Inside CI (the `CI`
//! environment variable set to anything but empty, `0` or `false`, as `.ci/run`'s caller sets `CI=true`)
//! the same call panics with the reason, because CI installs everything the tests need and runs as root:
//! a skip there means a check that silently did not run. The older per-tool switches
//! (`RTD_REQUIRE_CANTOOLS`, `RTD_REQUIRE_PYCONTROL`, `RTD_REQUIRE_SETPRIV`) still work outside CI: set to
//! `1` (any value for `RTD_REQUIRE_SETPRIV`, as before), they require that one tool; CI requires them all.
//!
//! What it does not do: decide whether a test can run (each test checks its own prerequisites), or
//! cover opt-in tests that CI runs by other means (`RTD_TEST_VM`, `RTD_TEST_VCAN`: see [`opt_in`]).

pub mod daemon;
pub mod pipe;
pub mod python;

/// True when running under CI: `CI` is set and is not empty, `0` or `false`.
#[must_use]
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !matches!(v.trim(), "" | "0" | "false" | "FALSE" | "False"))
}

/// True if the per-tool switch `var` asks for the tool: `1`, or for `RTD_REQUIRE_SETPRIV` any value
/// (that variable was checked for presence only).
fn switch_on(var: &str) -> bool {
    match std::env::var_os(var) {
        None => false,
        Some(_) if var == "RTD_REQUIRE_SETPRIV" => true,
        Some(v) => v == "1",
    }
}

/// `test` cannot run here because of `reason`: prints `SKIPPED <test>: <reason>` and returns, so the
/// caller returns too; under CI it panics with the reason instead.
///
/// # Panics
/// Under CI ([`in_ci`]).
#[track_caller]
pub fn skip(test: &str, reason: &str) {
    skip_unless_required(&[], test, reason);
}

/// As [`skip`], and also panics when one of the per-tool switches in `required` (e.g.
/// `RTD_REQUIRE_CANTOOLS`) asks for it.
///
/// # Panics
/// Under CI, or when a switch in `required` is on.
#[track_caller]
pub fn skip_unless_required(required: &[&str], test: &str, reason: &str) {
    if in_ci() {
        panic!("{test} cannot run, and CI is set (a skip in CI is a check that did not run): {reason}");
    }
    if let Some(var) = required.iter().find(|v| switch_on(v)) {
        panic!("{test} cannot run, and {var} is set: {reason}");
    }
    eprintln!("SKIPPED {test}: {reason}");
}

/// An opt-in test that is off unless `var=1`: true if it should run. When off it prints why and where
/// CI runs it instead (`ci_runs_it`); this never fails, because CI runs these checks another way (the
/// VM boots from `.ci/run` directly, the vcan suite runs inside that VM) and they cannot run on the
/// host at all (no SocketCAN in its kernel).
#[must_use]
pub fn opt_in(var: &str, test: &str, ci_runs_it: &str) -> bool {
    if std::env::var(var).as_deref() == Ok("1") {
        return true;
    }
    eprintln!("NOT RUN {test}: opt-in, set {var}=1 to run it here; {ci_runs_it}");
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    // Environment variables are process-wide: these run in child processes of this test binary.
    const CHILD: &str = "RTD_TEST_SUPPORT_CHILD";

    fn run_child(case: &str, env: &[(&str, &str)]) -> std::process::Output {
        let mut c = std::process::Command::new(std::env::current_exe().unwrap());
        c.args(["--exact", "tests::child", "--nocapture"])
            .env(CHILD, case)
            .env_remove("CI")
            .env_remove("RTD_REQUIRE_CANTOOLS")
            .env_remove("RTD_REQUIRE_SETPRIV");
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().unwrap()
    }

    #[test]
    fn child() {
        match std::env::var(CHILD).as_deref() {
            Ok("skip") => skip("child", "no frobnicator"),
            Ok("required") => skip_unless_required(
                &["RTD_REQUIRE_CANTOOLS", "RTD_REQUIRE_SETPRIV"],
                "child",
                "no tool",
            ),
            _ => {}
        }
    }

    #[test]
    fn a_skip_passes_outside_ci_and_fails_inside_it() {
        let o = run_child("skip", &[]);
        assert!(o.status.success(), "{o:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("SKIPPED child: no frobnicator"),
            "{o:?}"
        );
        for ci in ["true", "1", "yes"] {
            let o = run_child("skip", &[("CI", ci)]);
            assert!(!o.status.success(), "CI={ci}: {o:?}");
            let out = String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
            assert!(
                out.contains("CI is set") && out.contains("no frobnicator"),
                "{out}"
            );
        }
        for not_ci in ["", "0", "false"] {
            assert!(
                run_child("skip", &[("CI", not_ci)]).status.success(),
                "CI={not_ci:?}"
            );
        }
    }

    #[test]
    fn the_per_tool_switches_still_require_their_tool() {
        assert!(run_child("required", &[]).status.success());
        assert!(
            run_child("required", &[("RTD_REQUIRE_CANTOOLS", "0")])
                .status
                .success()
        );
        assert!(
            !run_child("required", &[("RTD_REQUIRE_CANTOOLS", "1")])
                .status
                .success()
        );
        // RTD_REQUIRE_SETPRIV was always checked for presence only.
        assert!(
            !run_child("required", &[("RTD_REQUIRE_SETPRIV", "")])
                .status
                .success()
        );
        assert!(!run_child("required", &[("CI", "true")]).status.success());
    }
}
