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

use rtd::ipc::{Client, IpcConfig};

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
