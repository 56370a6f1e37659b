//! Runs `tests/cantools_check.py`: cantools (an independent DBC implementation) decodes the golden
//! frames with `rtd_joint.dbc` and checks every signal. Skipped with a note when python3 or cantools
//! is missing, unless `CI` is set or `RTD_REQUIRE_CANTOOLS=1`, which turn a missing cantools into a
//! failure (`rtd-test-support`).
use std::path::Path;
use std::process::Command;

fn cantools_available() -> bool {
    Command::new("python3")
        .args(["-c", "import cantools"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn cantools_decodes_the_golden_frames_with_the_dbc() {
    if !cantools_available() {
        rtd_test_support::skip_unless_required(
            &["RTD_REQUIRE_CANTOOLS"],
            "cantools_decodes_the_golden_frames_with_the_dbc",
            "`python3 -c \"import cantools\"` fails: install it with `pip install cantools` \
             (or `python3 -m pip install cantools`)",
        );
        return;
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new("python3")
        .arg(dir.join("tests/cantools_check.py"))
        .arg(dir.join("rtd_joint.dbc"))
        .arg(dir.join("tests/golden_frames.txt"))
        .output()
        .expect("run python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "cantools_check.py failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    assert!(stdout.contains("5 frames, 0 mismatches"), "{stdout}");
}
