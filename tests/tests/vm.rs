//! The SocketCAN VM harness (`tests/vm/run.sh`) from cargo, and the probe it runs inside the guest.
//!
//! [`socketcan_scenarios_pass_in_a_vm`] boots the VM: a stock Debian kernel under qemu, vcan0, rtd-can's
//! conformance suite, can-utils, `joint-sim`, `rtd --config` and `jog` on a real kernel CAN stack. It
//! downloads a kernel package, may apt-get install qemu and friends, builds release binaries and runs for
//! minutes, so it runs only with `RTD_TEST_VM=1`; otherwise it says it is skipped. CI calls
//! `bash tests/vm/run.sh` directly (see `.ci/run`).
//!
//! [`guest_probe_prints_can_counters`] is a tool, not a check on the host: run.sh copies this test
//! binary into the guest, where `RTD_VM_PROBE=can-counters` makes it print the daemon's CAN counters
//! (which `jog status` does not show) as `RTD-VM-STATS` lines for the guest script to compare before and
//! after it injects bad frames. Without that variable it returns at once.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use rtd_ipc::{Client, IpcConfig};

#[test]
fn socketcan_scenarios_pass_in_a_vm() {
    if !rtd_test_support::opt_in(
        "RTD_TEST_VM",
        "socketcan_scenarios_pass_in_a_vm",
        "boots the SocketCAN VM for minutes (needs qemu or root); CI runs `bash tests/vm/run.sh` itself",
    ) {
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

/// Prints one `RTD-VM-STATS` line per bus and per joint of the daemon on `$RTD_INSTANCE`, from the
/// first stats snapshot it publishes (waits up to 20 s: the guest is slow).
#[test]
fn guest_probe_prints_can_counters() {
    if std::env::var("RTD_VM_PROBE").as_deref() != Ok("can-counters") {
        return;
    }
    let config = IpcConfig::from_env().expect("RTD_INSTANCE is a valid instance name");
    let client = Client::connect(&config).expect("connect to the daemon");
    let stats = client
        .subscribe_stats()
        .expect("subscribe to the daemon's stats")
        .recv_timeout(Duration::from_secs(20))
        .expect("a stats snapshot");
    for (i, b) in stats.buses().iter().enumerate() {
        println!(
            "RTD-VM-STATS bus={i} rx_frames={} tx_frames={} error_frames={} tx_full={} rx_unclaimed={}",
            b.rx_frames, b.tx_frames, b.error_frames, b.tx_full, b.rx_unclaimed
        );
    }
    for (i, j) in stats.joints().iter().enumerate() {
        println!(
            "RTD-VM-STATS joint={i} rx_frames={} tx_frames={} missed={} late={} crc_errors={} \
             counter_errors={}",
            j.rx_frames, j.tx_frames, j.missed, j.late, j.crc_errors, j.counter_errors
        );
    }
}

/// The scenarios run.sh expects, as the guest reports them when all pass (its `EXPECTED`).
const SCENARIOS: [&str; 9] = [
    "vcan-up",
    "conformance",
    "candump-cansend",
    "sim-capture",
    "daemon-move",
    "sim-silent",
    "link-down-up",
    "bad-frames",
    "clean-stop",
];

/// run.sh's `check_results` (capture decoding and summary) on a made-up console log: exit status and output.
fn check_results(tag: &str, console: &str) -> (bool, String) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("vm-check-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("console.log"), console).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("vm").join("run.sh");
    let out = Command::new("bash")
        .arg("-c")
        .arg(r#"source "$1"; CONSOLE="$RTD_VM_DIR/console.log"; KERNEL=/boot/vmlinuz-made-up; QEMU_RC=0; check_results"#)
        .arg("check")
        .arg(&script)
        .env("RTD_VM_DIR", &dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    let _ = std::fs::remove_dir_all(&dir);
    (out.status.success(), text)
}

/// A console log in which every scenario passed and the guest finished, with `captures` in between.
fn console(captures: &str) -> String {
    let mut c = String::new();
    for s in SCENARIOS {
        c.push_str(&format!("RTD-VM-RESULT name={s} status=pass detail=ok\n"));
    }
    c.push_str(captures);
    c.push_str("RTD-VM-DONE\n");
    c
}

/// Regression: run.sh ran `decode_captures || true`, and the loop's failure status was set in a pipeline
/// subshell and lost, so a VM run whose captures were missing (or did not decode) passed.
#[test]
fn a_vm_run_without_its_captures_fails() {
    let (ok, out) = check_results("none", &console(""));
    assert!(!ok, "passed without any capture:\n{out}");
    assert!(
        out.contains("name=decode-daemon-and-sim status=fail")
            && out.contains("name=decode-daemon-move status=fail"),
        "{out}"
    );
    assert!(
        out.contains("capture missing") && out.contains("VM: FAILED"),
        "{out}"
    );
}

#[test]
fn a_vm_run_with_an_empty_or_cut_off_capture_fails() {
    let captures = "RTD-VM-CAPTURE-BEGIN name=daemon-and-sim\nRTD-VM-CAPTURE-END name=daemon-and-sim\n\
                    RTD-VM-CAPTURE-BEGIN name=daemon-move\n(1.0) vcan0 080#\n";
    let (ok, out) = check_results("empty", &console(captures));
    assert!(!ok, "passed with an empty and a cut-off capture:\n{out}");
    assert!(
        out.contains("name=decode-daemon-and-sim status=fail detail=the capture holds no frames"),
        "{out}"
    );
    assert!(
        out.contains("name=decode-daemon-move status=fail detail=capture missing or cut off"),
        "{out}"
    );
}

#[test]
fn a_vm_run_with_an_undecodable_capture_fails() {
    // Not candump -L lines: decode_capture.py fails (or, without cantools, cannot run): either way a failure.
    let captures = "RTD-VM-CAPTURE-BEGIN name=daemon-and-sim\nnot a frame\nRTD-VM-CAPTURE-END name=daemon-and-sim\n\
                    RTD-VM-CAPTURE-BEGIN name=daemon-move\n(1.0) vcan0 7FF#00\nRTD-VM-CAPTURE-END name=daemon-move\n";
    let (ok, out) = check_results("bad", &console(captures));
    assert!(!ok, "passed with undecodable captures:\n{out}");
    assert!(
        out.contains("name=decode-daemon-and-sim status=fail detail=decode_capture.py failed")
            && out.contains("name=decode-daemon-move status=fail detail=decode_capture.py failed"),
        "{out}"
    );
}
