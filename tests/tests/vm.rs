//! Runs the SocketCAN VM harness (`tests/vm/run.sh`): a stock Debian kernel under qemu, vcan0, rtd-can's
//! conformance suite, can-utils, `joint-sim` and `rtd --config` on a real kernel CAN stack.
//!
//! It downloads a kernel package, may apt-get install qemu and friends, builds release binaries and
//! boots a VM for minutes, so it runs only with `RTD_TEST_VM=1`; otherwise it says it is skipped.
//! CI calls `bash tests/vm/run.sh` directly (see `.ci/run`); this test is for `cargo test` users.

use std::path::Path;
use std::process::Command;

#[test]
fn socketcan_scenarios_pass_in_a_vm() {
    if std::env::var("RTD_TEST_VM").as_deref() != Ok("1") {
        eprintln!(
            "skipping: set RTD_TEST_VM=1 to boot the SocketCAN VM (tests/vm/run.sh; needs qemu or root)"
        );
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("vm").join("run.sh");
    // A cargo inside `cargo test` must not share the outer target dir: the outer one may hold its lock.
    let target = Path::new(env!("CARGO_TARGET_TMPDIR")).join("vm-target");
    let status = Command::new("bash")
        .arg(&script)
        .env("CARGO_TARGET_DIR", &target)
        .status()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", script.display()));
    assert!(
        status.success(),
        "{} failed ({status}); its summary is above",
        script.display()
    );
}
