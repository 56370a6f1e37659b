//! The shipped ACL (config/zenoh/vehicle-bridge.json5, topside-operator.json5, certificates by
//! config/zenoh/make-certs.sh) checked with eclipse-zenoh from PyPI (config/zenoh/check_acl.py), a Zenoh
//! independent of this build: a peer without credentials on the plain TCP listener gets states and the info,
//! and its command query ends at once with no reply and its setpoint is dropped; the operator on the mutual-TLS
//! listener with the CN=rtd-operator certificate commands and streams.
//!
//! Needs openssl and python3 with eclipse-zenoh; without them the test says why and passes, except under CI.
//! Run before the ACL was right (the command rule given to every subject): exit 1, the watcher's command
//! answered.

use std::path::Path;
use std::process::Command;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/zenoh");

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

#[test]
fn an_unauthenticated_peer_watches_and_cannot_command_and_the_operator_commands() {
    let test = "acl_config::an_unauthenticated_peer_watches_and_cannot_command";
    let have = |prog: &str, args: &[&str]| {
        Command::new(prog)
            .args(args)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !have("openssl", &["version"]) {
        rtd_test_support::skip(test, "openssl is needed to make the test's certificates");
        return;
    }
    if !have("python3", &["-c", "import zenoh"]) {
        rtd_test_support::skip(
            test,
            "python3 with eclipse-zenoh is needed (pip install eclipse-zenoh)",
        );
        return;
    }
    let certs = std::env::temp_dir().join(format!("rtd-acl-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&certs);
    let made = Command::new("sh")
        .arg(Path::new(DIR).join("make-certs.sh"))
        .arg(&certs)
        .arg("127.0.0.1")
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "make-certs.sh: {}",
        String::from_utf8_lossy(&made.stderr)
    );
    let out = Command::new("python3")
        .arg(Path::new(DIR).join("check_acl.py"))
        .arg(&certs)
        .arg(free_port().to_string())
        .arg(free_port().to_string())
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&certs);
    let seen = String::from_utf8_lossy(&out.stdout);
    eprintln!("check_acl.py: {seen}");
    assert!(
        out.status.success(),
        "the ACL did not hold: {seen}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
