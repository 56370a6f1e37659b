//! What the integration tests of joint-design share: the binary, a scratch directory, whether python
//! has the packages a cross-check needs.

use std::path::PathBuf;
use std::process::Command;

/// The joint-design binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_joint-design"))
}

/// A fresh scratch directory for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("joint-design-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Whether `python3 -c "import <modules>"` succeeds.
pub fn python_imports(modules: &str) -> bool {
    Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// Whether python has `modules` (comma-separated, also the pip names); if not, the test skips (returns
/// false), or fails when `CI` or `require_var` is set (`rtd-test-support`).
pub fn python_or_skip(modules: &str, require_var: &str, test: &str) -> bool {
    if python_imports(modules) {
        return true;
    }
    let pip = modules.replace(',', "");
    rtd_test_support::skip_unless_required(
        &[require_var],
        test,
        &format!("`python3 -c 'import {modules}'` fails: install them with `pip install {pip}`"),
    );
    false
}

/// Runs `cmd --params FILE` with `toml` as the file in `dir`: it must exit 2 with `key` in its message.
pub fn assert_usage_error(dir: &std::path::Path, cmd: &str, toml: &str, key: &str) {
    let file = dir.join(format!("{cmd}-bad.toml"));
    std::fs::write(&file, toml).unwrap();
    let out = bin()
        .args([cmd, "--params", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{cmd} with {toml:?}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains(key),
        "{cmd}: no {key} in the message"
    );
}

/// Runs `crosscheck/<script> <report>`; it must exit 0. Returns its standard output.
pub fn crosscheck(script: &str, report: &std::path::Path) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crosscheck")
        .join(script);
    let check = Command::new("python3").arg(&path).arg(report).output().unwrap();
    let text = String::from_utf8_lossy(&check.stdout).into_owned();
    assert!(
        check.status.success(),
        "{script} disagrees:\n{text}{}",
        String::from_utf8_lossy(&check.stderr)
    );
    text
}
