//! The `rtd` daemon as the tests of other crates (jog, rtd-log) and rtd's own see it: where its binary
//! is, the shipped simulator configuration with its bus moved to CAN over UDP, and how a test's daemon
//! is stopped when the test ends.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The `rtd` binary for a test of another crate: `RTD_BIN` if set, else `rtd` next to `sibling` (that
/// crate's own binary, `env!("CARGO_BIN_EXE_…")`: cargo puts every binary of a build in one directory).
///
/// # Panics
/// If neither exists, saying how to build it.
#[must_use]
pub fn rtd_binary(sibling: &str) -> PathBuf {
    if let Some(p) = std::env::var_os("RTD_BIN") {
        return PathBuf::from(p);
    }
    let rtd = PathBuf::from(sibling).with_file_name("rtd");
    assert!(
        rtd.exists(),
        "{} not found: build the daemon first (`cargo build -p rtd --bin rtd`) or set RTD_BIN",
        rtd.display()
    );
    rtd
}

/// The shipped `config/sim.toml` with its bus moved to CAN over UDP (`bind`, `remote`), without the
/// simulated plant (its `[joint.sim]` table and what follows) and without locking memory.
///
/// # Panics
/// If the shipped file cannot be read or has no `transport = ` line.
#[must_use]
pub fn sim_config_on_udp(bind: SocketAddr, remote: SocketAddr) -> String {
    let sim = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/sim.toml"))
        .expect("config/sim.toml");
    let sim = sim.split("[joint.sim]").next().unwrap_or_default();
    let transport = sim
        .lines()
        .find(|l| l.starts_with("transport = "))
        .expect("config/sim.toml has a transport line");
    sim.replace(
        transport,
        &format!(r#"transport = {{ kind = "udp", bind = "{bind}", remote = "{remote}" }}"#),
    )
    .replace("lock_memory = true", "lock_memory = false")
}

/// Stops a test's daemon `child` (what its `Drop` does): SIGTERM, up to 5 s for a clean stop, then its
/// temp dir `dir` is removed; SIGKILL if it did not stop (the dir is kept for a look at its log).
pub fn stop(child: &mut Child, dir: &Path) {
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            let _ = std::fs::remove_dir_all(dir);
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sim_config_on_udp_names_both_addresses_and_no_plant() {
        let a: SocketAddr = "127.0.0.1:20001".parse().unwrap();
        let b: SocketAddr = "127.0.0.1:20002".parse().unwrap();
        let text = sim_config_on_udp(a, b);
        assert!(
            text.contains(
                r#"transport = { kind = "udp", bind = "127.0.0.1:20001", remote = "127.0.0.1:20002" }"#
            ),
            "{text}"
        );
        assert!(!text.contains("[joint.sim]"), "{text}");
        assert!(!text.contains("lock_memory = true"), "{text}");
    }
}
